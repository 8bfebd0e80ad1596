"""Bad input at the CLI and API, interruption, determinism across thread counts, a Dask worker killed mid-drop."""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from processes import HAVE_PROC, descendants, wait_gone
from solvers import METHODS, Scene, Tolerance, integrate
from solvers.__main__ import main
from solvers.ensemble import make_specs, run_drop

BASE = ["tables", "--n-particles", "30", "--h-over-d", "inf", "--seeds", "1", "--t-max", "10", "--no-progress"]


def cli_fails(capsys, argv, match):
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("python -m solvers: error:"), err
    assert match in err[0], err[0]


def with_option(opt, value):
    argv = list(BASE)
    if opt in argv:
        i = argv.index(opt)
        argv[i + 1] = value
    else:
        argv += [opt, value]
    return argv


not_positive = st.one_of(st.floats(max_value=0.0, allow_nan=False), st.just(float("nan")), st.just(float("inf")),
                         st.just(-float("inf")))
junk = st.text(alphabet="abcxyz!@#%-_ ", min_size=1, max_size=8).filter(lambda s: s.strip() and not s.startswith("-"))


@settings(max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(opt=st.sampled_from(["--rtol", "--atol", "--t-max"]), value=not_positive)
def test_cli_non_positive_numbers(capsys, opt, value):
    cli_fails(capsys, with_option(opt, repr(value)), opt)


@settings(max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(opt=st.sampled_from(["--rtol", "--atol", "--t-max", "--n-particles", "--seeds", "--workers"]), value=junk)
def test_cli_non_numbers(capsys, opt, value):
    cli_fails(capsys, with_option(opt, value), opt.lstrip("-").split("-")[0])


@settings(max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(value=st.one_of(st.floats(max_value=0.5, allow_nan=False).map(repr), junk, st.just("nan"), st.just("1,0.5")))
def test_cli_bad_h_over_d(capsys, value):
    cli_fails(capsys, with_option("--h-over-d", value), "--h-over-d")


@settings(max_examples=15, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(value=junk.filter(lambda s: s not in METHODS))
def test_cli_unknown_method_lists_valid_ones(capsys, value):
    cli_fails(capsys, with_option("--method", value), ", ".join(METHODS))


@pytest.mark.parametrize("argv, match", [
    (["--n-particles", "0"], "--n-particles must be a positive integer"),
    (["--seeds", "-3"], "--seeds must be a positive integer"),
    (["--workers", "0"], "--workers must be a positive integer"),
    (["--method", "abm4"], "needs --dt"),
    (["--method", "abm4", "--dt", "0.1", "--rtol", "1e-3"], "takes --dt, not --rtol"),
    (["--method", "abm4", "--dt", "0.1", "--max-nfev", "100"], "takes --dt, not --max-nfev"),
    (["--dt", "0.1"], "adaptive: it takes --rtol/--atol, not --dt"),
    (["--rtol", "-1"], "--rtol must be a positive finite number"),
    (["--preset", "huge"], "invalid choice"),
    (["--precision", "half"], "invalid choice"),
])
def test_cli_bad_combinations(capsys, argv, match):
    cli_fails(capsys, BASE + argv, match)


def test_cli_unknown_command_and_missing_store(capsys, tmp_path):
    cli_fails(capsys, ["simulate"], "invalid choice")
    cli_fails(capsys, ["report", "--out", str(tmp_path / "nowhere")], "not a results store")


@pytest.mark.parametrize("bad, exc, match", [
    ({"t_span": (1.0, 0.0)}, ValueError, "t1 > t0"),
    ({"t_span": "ab"}, TypeError, "t_span must be a pair"),
    ({"y0": [np.nan]}, ValueError, "y0 must be a finite"),
    ({"t_eval": [0.5, 0.1]}, ValueError, "t_eval must be a sorted"),
    ({"max_steps": 0}, ValueError, "max_steps must be a positive integer"),
    ({"max_steps": 2.5}, TypeError, "max_steps must be a positive integer"),
])
def test_api_bad_integrate_input(bad, exc, match):
    kw = {"y0": [1.0], "t_span": (0.0, 1.0)}
    kw.update(bad)
    with pytest.raises(exc, match=match):
        integrate(lambda t, y: -y, kw.pop("y0"), kw.pop("t_span"), "ode113", **kw)


@pytest.mark.parametrize("kw, match", [({"n_particles": 2.5}, "n_particles must be a positive integer"),
                                       ({"h_over_d": "far"}, "h_over_d must be a number"),
                                       ({"h_over_d": float("nan")}, "h_over_d must be > 0.5")])
def test_api_bad_scene(kw, match):
    with pytest.raises((TypeError, ValueError), match=match):
        Scene(**kw)


@pytest.mark.skipif(not HAVE_PROC, reason="needs Linux /proc to find the workers")
@pytest.mark.parametrize("sig, code, entry", [(signal.SIGINT, 130, "module"), (signal.SIGTERM, 143, "module"),
                                             (signal.SIGTERM, 143, "console-script")],
                         ids=["ctrl-c", "sigterm", "sigterm-console-script"])
@pytest.mark.slow
def test_interrupt_stops_cleanly_keeps_finished_drops_and_leaves_no_worker(tmp_path, sig, code, entry):
    out = tmp_path / "run"
    if entry == "module":
        head = [sys.executable, "-m", "solvers"]
    else:  # issue 15.10: the installed `suspension-drops` script handles SIGTERM too
        script = Path(sys.executable).parent / "suspension-drops"
        if not script.exists():
            pytest.skip("the console script is not installed (pip install -e .)")
        head = [str(script)]
    # drops long enough (~seconds each), and enough of them, that the run cannot finish before the signal
    # arrives even on a loaded machine (12 drops once finished first there; all 40 of a 40-drop plan once
    # did beside a 2-worker ensemble).  The plan's length costs nothing: the run is stopped early.
    seeds = 150
    argv = [*head, "tables", "--n-particles", "150", "--h-over-d", "inf,1",
            "--seeds", str(seeds), "--t-max", "1500", "--workers", "1", "--no-progress", "--out", str(out)]
    # SIGINT as at a terminal: a shell starting a job in the background (`pytest &`, `nohup ... &`) has it
    # ignored, the child inherits the ignoring, and Python then rightly installs no Ctrl-C handler: the run
    # went on, which is what a background job should do, and made this test fail under such a shell.
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    drops = out / "drops"
    deadline = time.time() + 120
    while time.time() < deadline and not (drops.exists() and any(drops.glob("*.json"))):
        time.sleep(0.02)
    workers = descendants(proc.pid)
    assert workers, "no worker process found"
    started = time.time()
    proc.send_signal(sig)  # to the driving process only, as `kill` or a batch system would
    _, err = proc.communicate(timeout=60)
    kept = list(drops.glob("*.json"))
    assert proc.returncode == code, err
    assert time.time() - started < 20, "waited for the drops in flight instead of stopping them"
    assert "interrupted" in err and "Traceback" not in err
    assert not wait_gone(workers), "worker processes outlived the run"
    assert 1 <= len(kept) < 2 * seeds
    for path in kept:
        assert json.loads(path.read_text())["key"] == path.stem


def _drop_in_subprocess(threads: int) -> dict:
    code = ("import json,sys; from solvers.ensemble import make_specs, run_drop; from solvers import Tolerance; "
            "s = make_specs(80, [1.5], 1, 'ode113', Tolerance(1e-3, 1e-6), 60.0, snapshot_dt=4.0)[0]; "
            "r = run_drop(s).to_json(); print(json.dumps({k: r[k] for k in ('t_final', 'nfev', 'nsteps', 'broke', 'time')}));"
            "from solvers import Scene, integrate; sc = s.scene; "
            "res = integrate(sc.rhs(), sc.y0(), (0.0, 20.0), 'ode113'); print(json.dumps(res.y_final.tolist()))")
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    first, second = out.stdout.strip().splitlines()[-2:]
    return {"record": json.loads(first), "y": json.loads(second)}


def test_bit_identical_across_thread_counts():
    one, two = _drop_in_subprocess(1), _drop_in_subprocess(2)
    assert one == two


@pytest.mark.slow
def test_dask_worker_killed_mid_drop_is_retried_not_lost_or_doubled(tmp_path):
    distributed = pytest.importorskip("distributed")
    from solvers.ensemble import DaskExecutor, run_ensemble
    from solvers.ensemble.store import Store

    specs = make_specs(100, [math.inf, 1.0], 3, "ode113", Tolerance(1e-3, 1e-6), 300.0, snapshot_dt=4.0)
    ref = {s.key: run_drop(s).to_json() for s in specs}
    killed = []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        store = Store(tmp_path)
        client = distributed.Client(cluster)

        def killer():
            deadline = time.time() + 120
            while time.time() < deadline and not killed:
                busy = {w: keys for w, keys in client.processing().items() if keys}
                if busy:
                    worker = sorted(busy)[0]
                    pid = client.run(os.getpid, workers=[worker])[worker]
                    os.kill(pid, signal.SIGKILL)  # the nanny restarts it; its drop goes elsewhere
                    killed.append((worker, list(busy[worker])))
                time.sleep(0.05)

        import threading

        th = threading.Thread(target=killer)
        th.start()
        run_ensemble(specs, store, DaskExecutor(cluster.scheduler_address, retries=3), progress=False)
        th.join()
        client.close()
    assert killed, "no worker was busy to be killed"
    recs = {r.key: r.to_json() for r in store.records()}
    assert sorted(recs) == sorted(ref)
    assert len(list(store.drops.glob("*.json"))) == len(specs)
    for k, r in recs.items():
        assert r["t_final"] == ref[k]["t_final"] and r["nfev"] == ref[k]["nfev"] and r["time"] == ref[k]["time"]

"""The ensemble runner: drops (scene x method x settings) run by local processes or Dask.

Each drop is a pure function of its DropSpec: the same spec gives the same
record, bit for bit, on any executor and any thread count (the kernels sum
each particle's row in a fixed order).  Finished drops are written at once to
the store by the one process that drives the run; workers only compute.
"""
from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field

import numpy as np

from .breakup import SNAPSHOT_DT, BreakupDetector, DetectorBank, DetectorParameters
from .integrators import Control, Tolerance, get_method, integrate
from .protocol import PAPER_T_MAX
from .scene import Scene
from .store import RERUN_REASON
from .validation import InputError, positive_finite, positive_int


@dataclass(frozen=True)
class DropSpec:
    scene: Scene
    method: str = "ode113"
    control: Control = field(default_factory=Tolerance)  # the paper's rtol/atol unless told otherwise
    snapshot_dt: float = SNAPSHOT_DT
    detector: DetectorParameters = field(default_factory=DetectorParameters)
    sensitivity: bool = False  # also run the one-parameter detector variants (DetectorBank)
    precision: str = "float64"  # kernel arithmetic: "float64" or "mixed"
    # store the positions at T - 100 tau, T, split and confirmation beside the record; not a setting of
    # the drop (the outcome is the same either way), so not in its key
    keep_snapshots: bool = field(default=False, compare=False)
    backend: str = "cpu"  # where the velocity sums run: "cpu" or "cuda" (another rounding: another drop)

    def __post_init__(self):
        get_method(self.method).check(self.control)

    def settings(self) -> dict:
        c = self.control.settings()
        d = {"n_particles": self.scene.n_particles, "h_over_d": self.scene.h_over_d, "seed": self.scene.seed,
             "t_max": self.scene.t_max, "method": self.method, "rtol": c["rtol"], "atol": c["atol"],
             "dt": c["dt"], "snapshot_dt": self.snapshot_dt, "sensitivity": self.sensitivity}
        d.update({f"detector_{k}": v for k, v in asdict(self.detector).items()})
        if self.detector.max_gap == 0:  # the rule before the gap: absent, so earlier stores keep their keys
            del d["detector_max_gap"]
        if self.precision != "float64":  # absent for float64, so earlier stores keep their keys
            d["precision"] = self.precision
        if "max_nfev" in c:  # likewise absent when there is no budget
            d["max_nfev"] = c["max_nfev"]
        if self.backend != "cpu":  # and absent for the CPU
            d["backend"] = self.backend
        return d

    @classmethod
    def from_record(cls, rec: dict) -> "DropSpec":
        """The spec a store record was made from (the inverse of settings())."""
        det = DetectorParameters(rec["detector_link"], rec["detector_min_fragment"], rec["detector_bend"],
                                 rec["detector_confirm_time"], _number(rec, "detector_max_gap", 0.0))
        scene = Scene(rec["n_particles"], float(rec["h_over_d"]), rec["seed"], rec["t_max"])
        control = get_method(rec["method"]).control_from(rtol=_number(rec, "rtol", None),
                                                         atol=_number(rec, "atol", None),
                                                         dt=_number(rec, "dt", None), max_nfev=_budget(rec))
        spec = cls(scene, rec["method"], control, rec["snapshot_dt"], det, bool(rec.get("sensitivity", False)),
                   _number(rec, "precision", "float64"), backend=_number(rec, "backend", "cpu"))
        if spec.key != rec["key"]:
            raise InputError(f"record {rec['key']} does not rebuild its own spec (got {spec.key})")
        return spec

    @property
    def key(self) -> str:
        blob = json.dumps(self.settings(), sort_keys=True, default=str).encode()
        digest = hashlib.sha1(blob).hexdigest()[:10]
        return f"{self.scene.label()}_{self.method}_{digest}"


def _budget(rec: dict) -> int | None:
    v = _number(rec, "max_nfev", None)
    return None if v is None else int(v)


def _number(rec: dict, name: str, absent):
    """rec[name], or `absent` where the record lacks it (a missing key, or NaN in a pooled frame)."""
    v = rec.get(name)
    return absent if v is None or (isinstance(v, float) and math.isnan(v)) else v


SNAPSHOT_SEEDS = 30  # by default, drops with seeds below this store their positions around the event


def make_specs(n_particles, h_values, n_seeds, method="ode113", control: Control | None = None,
               t_max=PAPER_T_MAX, *, snapshot_dt=SNAPSHOT_DT, detector=None, first_seed=0, sensitivity=False,
               precision="float64", snapshot_seeds=SNAPSHOT_SEEDS, backend="cpu") -> list[DropSpec]:
    """Seeds first_seed.. x h_values drops of one setting; control None: the method's default (the paper's
    tolerance for an adaptive method; a fixed-step one has no default and needs a FixedStep)."""
    m = get_method(method)
    control = m.control_from() if control is None else m.check(control)
    n_seeds = positive_int(n_seeds, "seeds")
    from .kernels import PRECISIONS

    if precision not in PRECISIONS:
        raise InputError(f"precision must be one of {', '.join(PRECISIONS)}; got {precision!r}")
    positive_finite(snapshot_dt, "snapshot_dt")
    detector = detector or DetectorParameters()
    from .kernels import BACKENDS

    if backend not in BACKENDS:
        raise InputError(f"backend must be one of {', '.join(BACKENDS)}; got {backend!r}")
    if backend == "cuda":
        from .cuda_kernels import cuda_module

        cuda_module()  # no GPU: say so now, in one line, not once per drop
    snapshot_seeds = int(snapshot_seeds)
    if snapshot_seeds < 0:
        raise InputError(f"snapshot_seeds must be >= 0, got {snapshot_seeds}")
    return [DropSpec(Scene(n_particles, h, seed, t_max), method, control, snapshot_dt, detector, bool(sensitivity),
                     precision, keep_snapshots=seed < snapshot_seeds, backend=backend)
            # seed-major: a run cut short leaves whole blocks of seeds over every h/D, not whole h/D rows
            for seed in range(first_seed, first_seed + n_seeds) for h in h_values]


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    from .provenance import _git_commit

    return _git_commit()


def run_drop(spec: DropSpec, keep_history: bool = False) -> dict:
    """Integrate one drop until confirmed break-up or t_max; never raises, always a record.

    With spec.keep_snapshots the record carries "_snapshots" (the store writes
    them beside it); with keep_history, "_history" (the detector's per-snapshot
    measurements, for analysis in memory; never stored).
    """
    started = time.perf_counter()
    scene = spec.scene
    record = {"key": spec.key, **spec.settings(), "code": code_version()}
    try:
        y0 = scene.y0()
        make = DetectorBank if spec.sensitivity else BreakupDetector
        detector = make(scene.n_particles, x0=float(scene.centre[0]), params=spec.detector,
                        keep_snapshots=spec.keep_snapshots)
        samples = np.arange(0.0, scene.t_max + 0.5 * spec.snapshot_dt, spec.snapshot_dt)
        samples = samples[samples <= scene.t_max]
        res = integrate(scene.rhs(spec.precision, spec.backend), y0, (0.0, scene.t_max), spec.method,
                        spec.control, t_eval=samples, observer=detector, keep_samples=False)
        record.update(status=res.status, reason=res.reason, message=res.message, t_final=res.t_final,
                      nfev=res.nfev, nsteps=res.nsteps, nfailed=res.nfailed, integrate_seconds=res.wall_time,
                      failure_time=res.failure_time, failure_particle=res.failure_particle,
                      **detector.outcome.as_dict(), z_path=detector.path())
        if spec.sensitivity:
            record["variants"] = detector.variant_outcomes()
        if detector.snapshots:
            record["_snapshots"] = detector.snapshots
        if keep_history:
            record["_history"] = detector.history
    except Exception as exc:  # a failure is a result: record it, let the ensemble go on
        record.update(status=-1, reason=RERUN_REASON, message=f"{exc.__class__.__name__}: {exc}",
                      traceback=traceback.format_exc(limit=5), broke=False)
    record["wall_seconds"] = time.perf_counter() - started
    record["finished_unix"] = time.time()
    return record


def _init_worker(threads: int, parent: int) -> None:
    import threading

    import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    # A worker must not outlive the process that drives the run: killed with SIGKILL (or any death
    # that runs no cleanup) the parent leaves its workers computing drops nobody will record, and then
    # waiting forever on the task queue.  Nothing is lost by exiting: only the parent writes records.
    threading.Thread(target=_exit_with_parent, args=(parent,), daemon=True, name="exit-with-parent").start()


def _exit_with_parent(parent: int, poll: float = 0.5) -> None:
    while os.getppid() == parent:
        time.sleep(poll)
    os._exit(1)


def _terminate_workers(pool) -> None:
    """Stop the pool's processes now, running drops included (Python 3.14: pool.terminate_workers())."""
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:
        terminate()
        return
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        proc.terminate()


class LocalExecutor:
    """Local processes; each uses cores // workers Numba threads."""

    def __init__(self, workers: int | None = None):
        cores = os.cpu_count() or 1
        self.workers = positive_int(workers, "workers") if workers is not None else cores
        self.threads = max(1, cores // self.workers)

    def run(self, specs, on_done):
        import multiprocessing as mp

        ctx = mp.get_context("spawn")  # no fork after Numba's threading layer has started
        pool = ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=_init_worker,
                                   initargs=(self.threads, os.getpid()))
        specs = iter(specs)  # drawn one at a time: run_ensemble claims each drop only when it starts
        pending: set = set()

        def fill():
            while len(pending) < self.workers:
                spec = next(specs, None)
                if spec is None:
                    return
                pending.add(pool.submit(run_drop, spec))

        try:
            fill()
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    on_done(fut.result())
                fill()
        except BaseException:
            # interrupted: the drops in flight are not recorded and are rerun on resume, so stop them
            # now rather than wait minutes for them to finish
            _terminate_workers(pool)  # first: shutdown() forgets the processes
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)


class DaskExecutor:
    """The same drops on a dask.distributed cluster at `address` (retried if a worker dies).

    A scheduler with no worker would leave the run waiting in silence: after NO_WORKER_NOTICE seconds
    it says so on stderr once, and goes on waiting (Ctrl-C stops it, keeping every finished drop).
    """

    NO_WORKER_NOTICE = 60.0

    def __init__(self, address: str, retries: int = 2):
        self.address = address
        self.retries = retries

    def _wait_for_a_worker(self, client) -> None:
        import sys

        try:
            client.wait_for_workers(1, timeout=self.NO_WORKER_NOTICE)
        except Exception:  # dask raises its own TimeoutError
            print(f"note: no worker has joined the scheduler at {self.address} after {self.NO_WORKER_NOTICE:g} s; "
                  "still waiting (start one with: dask worker " + self.address + "; Ctrl-C stops)", file=sys.stderr)
            client.wait_for_workers(1)

    def run(self, specs, on_done):
        try:
            from distributed import Client, as_completed
        except ImportError:
            raise InputError("--scheduler needs dask.distributed: pip install -e '.[dask]'") from None

        with Client(self.address, timeout="30s") as client:
            self._wait_for_a_worker(client)
            futures = [client.submit(run_drop, s, key=f"drop-{s.key}", pure=True, retries=self.retries)
                       for s in specs]
            try:
                for fut in as_completed(futures):
                    on_done(fut.result())
            except BaseException:
                client.cancel(futures)
                raise


def run_ensemble(specs, store, executor=None, progress: bool = True) -> dict:
    """Run every spec not yet in the store; returns counts.  Interrupt-safe: finished drops are kept."""
    from tqdm.auto import tqdm

    done_keys = store.finished_keys()
    todo = [s for s in specs if s.key not in done_keys]
    counts = {"total": len(specs), "already": len(specs) - len(todo), "ran": 0, "broke": 0, "failed": 0,
              "elsewhere": 0}
    if not todo:
        return counts
    held: set[str] = set()

    def claimed():
        """The drops this process takes, claimed as they start: a concurrent run takes the others."""
        for s in todo:
            if store.claim(s.key):
                held.add(s.key)
                yield s
            else:
                counts["elsewhere"] += 1
                bar.update(1)
    executor = executor or LocalExecutor()
    bar = tqdm(total=len(specs), initial=counts["already"], unit="drop", disable=not progress,
               dynamic_ncols=True, desc="drops")

    def on_done(rec):
        store.write(rec)
        store.release(rec["key"])
        held.discard(rec["key"])
        counts["ran"] += 1
        counts["broke"] += bool(rec.get("broke"))
        counts["failed"] += rec.get("status", -1) < 0
        bar.set_postfix(breakups=counts["broke"], failed=counts["failed"], refresh=False)
        bar.update(1)

    try:
        executor.run(claimed(), on_done)
    finally:
        for key in held:  # interrupted: the drops in flight are free for the next run
            store.release(key)
        bar.close()
    return counts

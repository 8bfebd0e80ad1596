"""Where drops run: local processes or a Dask cluster; run_ensemble claims, runs and stores them.

Finished drops are written at once to the store by the one process that
drives the run; workers only compute.
"""
from __future__ import annotations

import contextlib
import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from ..validation import InputError, positive_int
from .run import run_drop
from .._jit import TARGET_ENV
from .store import Store
from .store_settings import refuse_new_settings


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


# OpenBLAS threads per worker.  A drop's BLAS work is small (the detector's 7-column least-squares fits,
# the integrators' history products over at most 13 rows) and gains nothing from threads, while OpenBLAS's
# default, one thread per core in every worker, oversubscribes the cores the kernels already fill: a fit on
# a 2800-particle body took 2.0 ms on two threads beside a running ensemble and 0.26 ms on one.  The thread
# count does not change a bit of what these products return (results/evidence/blas_threads_identity.md).
WORKER_BLAS_THREADS = 1
_BLAS_THREADS_ENV = "OPENBLAS_NUM_THREADS"


@contextlib.contextmanager
def _worker_environment(target: str | None):
    """The environment the spawned workers inherit while the pool lives (the pool may spawn a worker at
    any submit), then as it was: TARGET_ENV set to `target` (None: this process's own choice) and
    WORKER_BLAS_THREADS."""
    wanted = {_BLAS_THREADS_ENV: str(WORKER_BLAS_THREADS)}
    if target is not None:
        wanted[TARGET_ENV] = target
    before = {name: os.environ.get(name) for name in wanted}
    os.environ.update(wanted)
    try:
        yield
    finally:
        for name, value in before.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


DRAIN_SIGNAL = "SIGUSR1"  # kill -USR1 <pid>: finish the drops in flight, start no more (nothing is lost)


class _Drain:
    """While active, DRAIN_SIGNAL asks the run to start no new drop.  A drop at large N runs for many
    minutes and is recorded only when it ends, so stopping a run before a deadline should wait for the
    drops in flight rather than throw their work away."""

    def __init__(self):
        self.requested = False
        self._old = None

    def __enter__(self):
        import signal
        import threading

        sig = getattr(signal, DRAIN_SIGNAL, None)
        if sig is not None and threading.current_thread() is threading.main_thread():
            self._old = (sig, signal.signal(sig, self._on_signal))
        return self

    def _on_signal(self, signum, frame):
        import sys

        self.requested = True
        print(f"note: {DRAIN_SIGNAL}: no new drops; finishing the ones in flight", file=sys.stderr, flush=True)

    def __exit__(self, *exc):
        import signal

        if self._old is not None:
            signal.signal(*self._old)


class LocalExecutor:
    """Local processes; each uses cores // workers Numba threads and WORKER_BLAS_THREADS OpenBLAS threads.
    DRAIN_SIGNAL drains the run.

    `target` (_jit.STORE_TARGET, say) is the arithmetic the workers compute in; None: this process's own
    choice, inherited.  The workers are spawned, fresh interpreters, so they can take a target this
    process, its NumPy already loaded, could not."""

    def __init__(self, workers: int | None = None, target: str | None = None):
        cores = os.cpu_count() or 1
        self.workers = positive_int(workers, "workers") if workers is not None else cores
        self.threads = max(1, cores // self.workers)
        self.target = target

    def run(self, specs, on_done):
        with _worker_environment(self.target):
            self._run(specs, on_done)

    def _run(self, specs, on_done):
        import multiprocessing as mp

        ctx = mp.get_context("spawn")  # no fork after Numba's threading layer has started
        pool = ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=_init_worker,
                                   initargs=(self.threads, os.getpid()))
        specs = iter(specs)  # drawn one at a time: run_ensemble claims each drop only when it starts
        pending: set = set()
        drain = _Drain()

        def fill():
            while len(pending) < self.workers and not drain.requested:
                spec = next(specs, None)
                if spec is None:
                    return
                pending.add(pool.submit(run_drop, spec))

        try:
            with drain:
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


DASK_NUMBA_THREADS = 1  # per Dask task: Dask's own threads and processes are the parallelism, as the local
# executor's workers are (with Numba's default, every task would start a thread per core, and two tasks
# on a 2-core worker would run at 4x the CPU time of a local run)


def run_drop_on_dask(spec):
    """run_drop on a Dask worker, on DASK_NUMBA_THREADS Numba threads."""
    import numba

    numba.set_num_threads(DASK_NUMBA_THREADS)
    return run_drop(spec)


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

        try:
            client = Client(self.address, timeout="30s")
        except (OSError, TimeoutError, ValueError, TypeError) as exc:  # a bad address, or nobody there
            raise InputError(f"--scheduler {self.address}: cannot connect ({exc.__class__.__name__}: "
                             f"{str(exc).splitlines()[0] if str(exc) else 'no answer'})") from None
        with client, _Drain() as drain:
            self._wait_for_a_worker(client)
            # a window of drops in flight, as the local executor keeps: DRAIN_SIGNAL then stops the
            # submitting and the drops in flight finish and are recorded
            window = max(1, 2 * sum(client.nthreads().values()))
            specs = iter(specs)
            pending = as_completed()

            def submit(k):
                for _ in range(k):
                    spec = None if drain.requested else next(specs, None)
                    if spec is None:
                        return
                    pending.add(client.submit(run_drop_on_dask, spec, key=f"drop-{spec.key}", pure=True,
                                              retries=self.retries))
            try:
                submit(window)
                for fut in pending:
                    on_done(fut.result())
                    submit(1)
            except BaseException:
                client.cancel(list(pending.futures))  # the drops not yet back
                raise


def run_into(root, specs, executor=None, progress: bool = True) -> dict:
    """Run specs into the store at root, refusing settings other than those it holds; returns counts."""
    store = Store(root)
    refuse_new_settings(store, specs)
    return run_ensemble(specs, store, executor, progress)


def run_plan(plan, executor=None, progress: bool = True) -> dict:
    """Run (store root, spec) pairs as one stream of drops in the order given, each into its own store
    (refusing settings other than those it holds); returns counts per root, as str.  One pool for the
    whole plan: many stores neither pay a pool start each nor idle a worker at each store's last drop,
    and the caller's order decides what a run cut short leaves behind (the study interleaves its cells
    by rounds of seeds)."""
    plan = [(str(root), spec) for root, spec in plan]
    stores = {root: Store(root) for root, _ in plan}
    for root, store in stores.items():
        refuse_new_settings(store, [s for r, s in plan if r == root])
    return _run_stores(stores, plan, executor, progress)


def run_ensemble(specs, store, executor=None, progress: bool = True) -> dict:
    """Run every spec not yet in the store; returns counts.  Interrupt-safe: finished drops are kept."""
    return _run_stores({"": store}, [("", s) for s in specs], executor, progress)[""]


def _run_stores(stores: dict, plan: list, executor, progress: bool) -> dict:
    from tqdm.auto import tqdm

    done_keys = {root: store.finished_keys() for root, store in stores.items()}
    counts = {root: {"total": 0, "already": 0, "ran": 0, "broke": 0, "failed": 0, "elsewhere": 0, "left": 0}
              for root in stores}
    todo = []
    for root, s in plan:
        counts[root]["total"] += 1
        if s.key in done_keys[root]:
            counts[root]["already"] += 1
        else:
            todo.append((root, s))
    if not todo:
        return counts
    held: dict[str, str] = {}  # key -> root of each drop this process holds

    def claimed():
        """The drops this process takes, claimed as they start: a concurrent run takes the others."""
        for root, s in todo:
            if stores[root].claim(s.key):
                held[s.key] = root
                yield s
            else:
                counts[root]["elsewhere"] += 1
                bar.update(1)
    executor = executor or LocalExecutor()
    bar = tqdm(total=len(plan), initial=len(plan) - len(todo), unit="drop", disable=not progress,
               dynamic_ncols=True, desc="drops")
    seen = {"broke": 0, "failed": 0}

    def on_done(rec):
        root = held[rec.key]
        try:
            stores[root].write(rec)
        finally:  # written or not (a full disk), the claim goes: a rerun takes the drop
            stores[root].release(rec.key)
            held.pop(rec.key)
        for c in (counts[root], seen):
            c["broke"] += rec.broke
            c["failed"] += rec.failed
        counts[root]["ran"] += 1
        bar.set_postfix(breakups=seen["broke"], failed=seen["failed"], refresh=False)
        bar.update(1)

    try:
        executor.run(claimed(), on_done)
    finally:
        for key, root in held.items():  # interrupted: the drops in flight are free for the next run
            stores[root].release(key)
        bar.close()
    for c in counts.values():  # not started: the run was drained
        c["left"] = c["total"] - c["already"] - c["ran"] - c["elsewhere"]
    return counts


def counts_line(counts: dict) -> str:
    """What a run did, in one line: the one wording of the counts for every command."""
    extra = ""
    if counts.get("elsewhere"):
        extra += f", {counts['elsewhere']} run by another process on this store"
    if counts.get("left"):
        extra += f", {counts['left']} not started ({DRAIN_SIGNAL}: resume with the same command)"
    return (f"ran {counts['ran']} drops ({counts['already']} already in the store{extra}); "
            f"{counts['broke']} broke, {counts['failed']} failed")

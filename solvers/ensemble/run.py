"""One drop run: integrate until confirmed break-up or T_k, and return its record; never raises."""
from __future__ import annotations

import time
import traceback

import numba
import numpy as np

from ..breakup import BreakupDetector, DetectorBank
from ..integrators import integrate
from .._jit import TARGET
from ..provenance import cpu_model, git_commit as code_version  # asked once per process
from .record import RERUN_REASON, DropRecord
from .spec import DropSpec


class Trajectory:
    """An observer in front of the detector: keeps the positions (float32) at every `every`-th sample."""

    def __init__(self, detector, every: int):
        self.detector, self.every = detector, int(every)
        self.times: list[float] = []
        self.positions: list[np.ndarray] = []
        self._seen = 0

    def __call__(self, t, y, *args):
        if self._seen % self.every == 0:
            self.times.append(float(t))
            self.positions.append(np.asarray(y, dtype=np.float32).reshape(-1, 3).copy())
        self._seen += 1
        return self.detector(t, y, *args)

    def frames(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array(self.times), np.stack(self.positions) if self.positions else np.empty((0, 0, 3), np.float32)


def run_drop(spec: DropSpec, keep_history: bool = False) -> DropRecord:
    """Integrate one drop until confirmed break-up or t_max; never raises, always a record.

    With spec.keep_snapshots the record carries `snapshots` (the store writes them
    beside it); with keep_history, `history` (the detector's per-snapshot
    measurements, for analysis in memory; never stored).
    """
    started, cpu_started = time.perf_counter(), time.process_time()
    scene = spec.scene
    head = {"key": spec.key, "settings": spec.settings(), "code": code_version()}
    try:
        y0 = scene.y0()
        make = DetectorBank if spec.sensitivity else BreakupDetector
        detector = make(scene.n_particles, x0=float(scene.centre[0]), params=spec.detector,
                        keep_snapshots=spec.keep_snapshots)
        samples = np.arange(0.0, scene.t_max + 0.5 * spec.snapshot_dt, spec.snapshot_dt)
        samples = samples[samples <= scene.t_max]
        observer = Trajectory(detector, spec.trajectory_every) if spec.trajectory_every else detector
        res = integrate(scene.rhs(spec.precision, spec.backend, spec.model, spec.sums), y0, (0.0, scene.t_max), spec.method,
                        spec.control, t_eval=samples, observer=observer, keep_samples=False)
        record = DropRecord(
            **head, status=res.status, reason=res.reason, message=res.message,
            run={"t_final": res.t_final, "nfev": res.nfev, "nsteps": res.nsteps, "nfailed": res.nfailed,
                 "integrate_seconds": res.wall_time, "failure_time": res.failure_time,
                 "failure_particle": res.failure_particle},
            outcome=detector.outcome, z_path=detector.path(),
            variants=detector.variant_outcomes() if spec.sensitivity else None,
            snapshots=detector.snapshots or None, history=detector.history if keep_history else None)
        if spec.trajectory_every:
            record.trajectory = observer.frames()
    except Exception as exc:  # a failure is a result: record it, let the ensemble go on
        record = DropRecord(**head, status=-1, reason=RERUN_REASON, message=f"{exc.__class__.__name__}: {exc}",
                            traceback=traceback.format_exc(limit=5))
    record.wall_seconds = time.perf_counter() - started
    record.cpu_seconds = time.process_time() - cpu_started
    record.threads = numba.get_num_threads()
    record.cpu, record.target = cpu_model(), TARGET
    record.finished_unix = time.time()
    return record

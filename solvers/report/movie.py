"""A drop breaking up, as a movie: the stored trajectory frames of one drop (python -m solvers movie).

What is drawn is what the store holds: the positions the drop kept every few tau (`--trajectory-seeds` on
the run that made it), never a re-run (chaos would make a re-run a different drop).  Two side views, in the
frame moving with V0 and centred on the body: x (gravity down) against y (along the wall) and against z
(from the wall, the wall drawn where it is).  Colours: each fragment (clusters of at least MIN_FRAGMENT of
N at the detector's link length) its own, the tail grey; the frame's time and the detector's T, split and
confirmation in the title.  GIF by Pillow (no other tool needed); MP4 where ffmpeg is installed.
"""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np

from ..breakup import fragments
from ..validation import InputError

FORMATS = (".gif", ".mp4")
SPAN = 4.0  # D either side of the body centre


def pick_drop(records, key: str | None = None, seed: int | None = None, h_over_d: float | None = None):
    """The drop to draw: by key, or by seed and h/D, among the records that kept a trajectory."""
    kept = [r for r in records if r.trajectory_file is not None]
    if key is not None:
        if seed is not None or h_over_d is not None:
            raise InputError("--key names one drop: leave out --seed and --h-over-d, or give them without --key")
        chosen = [r for r in records if r.key == key]
        if not chosen:
            raise InputError(f"--key: {key} is not in the store")
    else:
        wanted = [r for r in records if (seed is None or r.seed == seed) and (h_over_d is None or r.h_over_d == h_over_d)]
        chosen = [r for r in wanted if r.trajectory_file is not None]
        if not chosen:
            have = sorted({r.seed for r in kept})
            what = " at ".join(w for w in (f"seed {seed}" if seed is not None else "",
                                           f"h/D {h_over_d:g}" if h_over_d is not None else "") if w)
            raise InputError(f"no drop{' of ' + what if what else ''} kept a trajectory"
                             + (f" (drops of seeds {', '.join(map(str, have))} did: give --seed)" if have else "")
                             + "; " + RERUN_ADVICE)
    rec = sorted(chosen, key=lambda r: (-r.h_over_d, r.seed))[0]
    if rec.trajectory_file is None:
        raise InputError(f"drop {rec.key} kept no trajectory; " + RERUN_ADVICE)
    return rec


# a finished drop is never rerun for its trajectory (the trajectory is not part of its key), so say how to get one
RERUN_ADVICE = ("a finished drop is not rerun to keep one: run the same tables command with --trajectory-seeds S into "
                "a new --out, or delete the drop's record (drops/<key>.json) and run the same command with "
                "--trajectory-seeds S")


def draw_movie(store, rec, path: Path, fps: int = 12, dpi: int = 80) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation

    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise InputError(f"--name must end in {' or '.join(FORMATS)}, got {path.name!r}")
    if path.suffix.lower() == ".mp4" and shutil.which("ffmpeg") is None:
        raise InputError("an MP4 needs ffmpeg on the PATH; write a .gif instead")
    times, frames = store.trajectory(rec)
    params = rec.detector_parameters()
    min_size = params.min_size(rec.n_particles)
    wall = math.isfinite(rec.h_over_d)
    events = {k: v for k, v in (("T", rec.outcome.time), ("split", rec.outcome.split_time),
                                ("confirmed", rec.outcome.confirm_time)) if v is not None}
    fig, axes = plt.subplots(1, 2, figsize=(8, 4.4))
    views = ((1, "y (along the wall) / D"), (2, "z (from the wall) / D"))

    def frame(i):
        pos = frames[i]
        frags = fragments(pos, params.link, min_size)
        body = np.concatenate(frags) if frags else np.arange(len(pos))
        centre = np.median(pos[body], axis=0)
        colour = np.full(len(pos), -1)
        for k, f in enumerate(frags):
            colour[f] = k
        for ax, (c, label) in zip(axes, views):
            ax.clear()
            tail = colour < 0
            ax.scatter(pos[tail, c], pos[tail, 0], s=1, c="0.65")
            for k in range(len(frags)):
                m = colour == k
                ax.scatter(pos[m, c], pos[m, 0], s=3, c=f"C{k}")
            ax.set_xlim(centre[c] - SPAN, centre[c] + SPAN)
            ax.set_ylim(centre[0] - SPAN, centre[0] + SPAN)
            if c == 2 and wall:
                ax.axvspan(centre[c] - SPAN - 1, 0.0, color="0.3")  # the wall, z <= 0
            ax.set_aspect("equal")
            ax.set_xlabel(label, fontsize=8)
            ax.set_ylabel("x (gravity down) / D", fontsize=8)
            ax.tick_params(labelsize=7)
        passed = [f"{k} {v:.0f}" for k, v in events.items() if v <= times[i]]
        fig.suptitle(f"N = {rec.n_particles}, h/D = {rec.h_over_d:g}, seed {rec.seed}: t = {times[i]:.0f} tau"
                     + (f"  ({', '.join(passed)})" if passed else "")
                     + f"\nfragments {'/'.join(str(len(f)) for f in frags) or 'none'}; grey: tail", fontsize=9)
        return []

    anim = animation.FuncAnimation(fig, frame, frames=len(times), blit=False)
    writer = animation.PillowWriter(fps=fps) if path.suffix.lower() == ".gif" else animation.FFMpegWriter(fps=fps)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    try:
        anim.save(tmp, writer=writer, dpi=dpi)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
        plt.close(fig)
    return path

"""The CUDA kernels compiled for a GPU without one: Numba's real CUDA path (NVVM to PTX, then ptxas to the
GPU's machine code), which the simulator never takes.

The simulator runs a kernel's Python source thread by thread, so it checks the arithmetic and the barriers but
not that the kernel compiles: a type that NVVM refuses, or a kernel that spills, shows only here (or on a GPU).
NVVM needs no driver; Numba asks the current device only for its compute capability, which `compiled` gives it.

    python bench/cuda_static.py      # every kernel's PTX counts and ptxas resources -> results/cuda_static.md
"""
from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
import types
from contextlib import contextmanager
from pathlib import Path

from . import cuda as ck
from .pairs import rpy_constants

H100 = (9, 0)  # the compute capability of the GPU this project is lent (nvidia-h100-x1)
# name -> (builder's arguments); each compiles to one or two kernels
KERNELS = {"free": ("ordered", False, False), "wall": ("ordered", True, False),
           "wall reciprocal": ("reciprocal", True, False), "free spheres": ("ordered", False, True),
           "wall spheres": ("ordered", True, True)}
# static counts in the PTX, by instruction: the pair loop's special functions, barriers and atomics
PTX_OPS = {"sqrt": r"\bsqrt\.rn\.f(?:32|64)\b", "div": r"\bdiv\.rn\.f(?:32|64)\b", "rcp": r"\brcp\.\w+",
           "fma": r"\bfma\.rn\.f(?:32|64)\b", "barrier": r"\bbar\.sync\b", "atomic": r"\b(?:atom|red)\.",
           "shared_load": r"\bld\.shared\.", "shared_store": r"\bst\.shared\."}


def unavailable() -> str | None:
    """Why the kernels cannot be compiled here (no Numba CUDA target, no NVVM), or None."""
    if ck.cuda is None:
        return "Numba's CUDA target is not installed"
    try:
        from numba.cuda.cudadrv import nvvm

        if not nvvm.is_available():
            return "NVVM (the CUDA toolkit's libnvvm) is not found"
    except Exception as exc:  # pragma: no cover - a broken toolkit install
        return f"NVVM cannot be loaded: {exc}"
    return None


@contextmanager
def _device_of(cc: tuple[int, int]):
    """Numba's device functions ask the current device for its compute capability; without a driver, answer
    for the GPU compiled for."""
    import numba.cuda.dispatcher as dispatcher

    real = dispatcher.get_current_device
    dispatcher.get_current_device = lambda: types.SimpleNamespace(compute_capability=cc)
    try:
        yield
    finally:
        dispatcher.get_current_device = real


def compiled(name: str, mixed: bool, cc: tuple[int, int] = H100) -> dict[str, str]:
    """The PTX of one of KERNELS in one precision: {kernel name: PTX}."""
    from numba import cuda, float32, float64, int32, types as nt

    sums, wall, spheres = KERNELS[name]
    pair_t = float32 if mixed else float64
    coords, out = pair_t[:, :], float64[:, :]
    with _device_of(cc):
        if sums == "reciprocal":
            pair, total = ck._build_reciprocal(mixed)
            sigs = {"tile_pair": (pair, (coords, pair_t, int32[:, :], float64[:, :, :])),
                    "tile_total": (total, (coords, float64[:, :, :], float64, out))}
        else:
            c = nt.UniTuple(pair_t, len(rpy_constants(0.1)))
            sigs = {"velocity_sum": (ck._build(wall, mixed, spheres), (coords, pair_t, c, float64, out))}
        return {k: cuda.compile_ptx(fn.py_func, sig, cc=cc)[0] for k, (fn, sig) in sigs.items()}


def ptx_counts(ptx: str) -> dict[str, int]:
    """PTX_OPS counted in one kernel's PTX (static: instructions written, not executed)."""
    return {k: len(re.findall(pat, ptx)) for k, pat in PTX_OPS.items()}


def _ptxas() -> str | None:
    """The CUDA toolkit's assembler, on PATH or under /usr/local/cuda*/bin; None without one."""
    return shutil.which("ptxas") or next((str(p) for p in sorted(Path("/usr/local").glob("cuda*/bin/ptxas"))), None)


def toolchain() -> dict:
    """The versions the compiled kernels come from: NVVM's, and ptxas's release line (or None)."""
    from numba.cuda.cudadrv import nvvm

    ptxas = _ptxas()
    release = None
    if ptxas:
        out = subprocess.run([ptxas, "--version"], capture_output=True, text=True).stdout
        release = next((ln.strip() for ln in out.splitlines() if "release" in ln), None)
    return {"nvvm": ".".join(map(str, nvvm.NVVM().get_version())), "ptxas": release}


def ptxas_resources(ptx: str, cc: tuple[int, int] = H100) -> dict | None:
    """Registers per thread, spill bytes and shared memory of the kernel as ptxas assembles it for `cc`;
    None without ptxas."""
    ptxas = _ptxas()
    if ptxas is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "k.ptx"
        src.write_text(ptx)
        res = subprocess.run([ptxas, f"-arch=sm_{cc[0]}{cc[1]}", "-v", str(src), "-o", str(Path(tmp) / "k.cubin")],
                             capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"ptxas failed: {res.stderr.strip()[-2000:]}")
    info = res.stderr
    grab = (lambda pat: int(m.group(1)) if (m := re.search(pat, info)) else 0)
    return {"registers": grab(r"Used (\d+) registers"), "spill_stores": grab(r"(\d+) bytes spill stores"),
            "spill_loads": grab(r"(\d+) bytes spill loads"), "shared_bytes": grab(r"(\d+) bytes smem"),
            "stack_bytes": grab(r"(\d+) bytes stack frame")}


def table(cc: tuple[int, int] = H100) -> list[dict]:
    """Every kernel of KERNELS in both precisions: its PTX counts and ptxas resources, a row each."""
    rows = []
    for name in KERNELS:
        for mixed in (False, True):
            for kernel, ptx in compiled(name, mixed, cc).items():
                rows.append({"sum": name, "precision": "mixed" if mixed else "float64", "kernel": kernel,
                             **ptx_counts(ptx), **(ptxas_resources(ptx, cc) or {})})
    return rows


__all__ = ["H100", "KERNELS", "unavailable", "compiled", "ptx_counts", "ptxas_resources", "table", "toolchain"]

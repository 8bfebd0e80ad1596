"""The finite-size study's report (solvers/finite_size.py): filled in as the cells complete."""
from __future__ import annotations

from pathlib import Path


def report(root: Path, command: str, readme: Path | None = None) -> None:
    """Counts per phase so far (the comparison with point forces follows once model I is complete)."""
    from ..ensemble.store import Store
    from .. import finite_size

    lines = ["# Finite size: RPY spheres against point forces", "", f"Command: `{command}`", ""]
    for ph in finite_size.PHASES:
        path = ph.store(root)
        n = len(Store(path).records()) if path.exists() else 0
        lines.append(f"- {ph.name}: {n} drops stored")
    Path(root).mkdir(parents=True, exist_ok=True)
    (Path(root) / "README.md").write_text("\n".join(lines) + "\n")

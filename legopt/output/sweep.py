"""A sweep's files: a CSV of the worst-case σ_max against one parameter and its PNG, written
together through the staged door of ``legopt.output.files``."""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from legopt.output.files import commit_files
from legopt.problem.problem import Problem


def sweep_csv(key: str, unit: str, xs: np.ndarray, sigma: np.ndarray) -> str:
    rows = [f"{key} [{unit}],sigma_max"] + [f"{x:.10g},{s:.12e}" for x, s in zip(xs, sigma)]
    return "\n".join(rows) + "\n"


def write_sweep(problem: Problem, key: str, xs: np.ndarray, sigma: np.ndarray, out: Path, *,
                settings: Mapping[str, object] | None = None) -> list[Path]:
    """``NAME-sweep-KEY.csv`` and ``.png`` into folder ``out``; ``settings`` (the parameters fixed for
    this sweep) go into the figure's title.  Returns the two paths."""
    from legopt.output.figures import sigma_curves
    unit = problem.unit(key)
    stem = f"{problem.name}-sweep-{key}"
    fixed = ", ".join(f"{k}={v}" for k, v in (settings or {}).items())

    def write(folder: Path) -> None:
        (folder / f"{stem}.csv").write_text(sweep_csv(key, unit, xs, sigma), encoding="utf-8")
        sigma_curves(folder / f"{stem}.png", xs, [(problem.name, sigma)], xlabel=f"{key} [{unit}]",
                     title=f"{problem.name}: σ_max against {key}" + (f" ({fixed})" if fixed else ""),
                     flexion_axis=(key == "ankle_angle"))
    return commit_files(Path(out), (f"{stem}.csv", f"{stem}.png"), write)

"""Plots.  matplotlib is imported inside each function, so nothing on the evaluate/solve path pays for it."""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def sigma_curves(path: Path, x: np.ndarray, curves: Sequence[tuple[str, np.ndarray]], *,
                 xlabel: str, title: str, flexion_axis: bool = False) -> None:
    """σ_max against one parameter, one line per labelled curve, written as a PNG.
    ``flexion_axis`` adds a top axis in ankle flexion = 180° − the interior angle."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    for label, y in curves:
        ax.plot(x, y, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("worst-case shock σ_max (velocity ratio)")
    ax.set_title(title, fontsize=10)
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    if len(curves) > 1:
        ax.legend(fontsize=8)
    if flexion_axis:
        top = ax.secondary_xaxis("top", functions=(lambda a: 180.0 - a, lambda f: 180.0 - f))
        top.set_xlabel("ankle flexion = 180° − interior angle [deg]", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)

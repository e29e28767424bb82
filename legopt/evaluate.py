"""Evaluate a problem's shock matrix: one design numerically, many through one compiled function.

``shock_function`` builds R symbolically (CasADi SX) from the template once per process and returns a
``casadi.Function`` of the chosen parameters (SI units); ``sweep`` maps it over a batch in one call.
Both run the same ``legopt.shock`` code as the numeric path.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from legopt import shock
from legopt.problem import NO_VALUE, Problem, ProblemError
from legopt.templates import Template


@dataclass(frozen=True)
class Evaluation:
    R: np.ndarray            # the reported block: 2×2 in-plane for a planar leg, else 3×3
    sigma_max: float
    singular_values: np.ndarray
    planar: bool
    parameters: dict[str, float]   # user units (degrees for angles)

    def as_json(self) -> dict:
        return {"R": self.R.tolist(), "sigma_max": self.sigma_max,
                "singular_values": self.singular_values.tolist(), "planar": self.planar,
                "parameters": dict(self.parameters)}


def evaluate(problem: Problem) -> Evaluation:
    """R and its singular values at the problem's current values, on the numeric (numpy) path."""
    leg = problem.template.build(problem.si_values())
    R = np.asarray(shock.transmission(leg), dtype=float)
    sv = np.linalg.svd(R, compute_uv=False)
    return Evaluation(R=R, sigma_max=float(sv[0]), singular_values=sv, planar=leg.planar,
                      parameters=dict(problem.values))


@lru_cache(maxsize=None)
def shock_function(template: Template, names: tuple[str, ...] | None = None) -> ca.Function:
    """R (the reported block) as a ``casadi.Function`` of the parameters ``names`` (SI units, in that
    order; default all), the others left as inputs too: ``f(p_named, p_rest)``.  Built once."""
    names = template.names if names is None else names
    rest = tuple(n for n in template.names if n not in names)
    p = ca.SX.sym("p", len(names))
    q = ca.SX.sym("q", len(rest))
    values = {n: p[i] for i, n in enumerate(names)} | {n: q[i] for i, n in enumerate(rest)}
    leg = template.build(values)
    R = shock.transmission(leg)
    return ca.Function("R", [p, q], [R], ["p", "rest"], ["R"])


def sweep(problem: Problem, key: str, values: np.ndarray) -> np.ndarray:
    """σ_max at each value of parameter ``key`` (user units), others at the problem's values.
    One mapped call of the compiled function; numpy SVD of every R."""
    template = problem.template
    if key not in template.names:
        raise ProblemError("--over", key, NO_VALUE, f"unknown parameter; known: {', '.join(template.names)}")
    spec = template.spec(key)
    for v in values:
        why = spec.violation(float(v))
        if why:
            raise ProblemError("--over", key, float(v), f"{spec.doc} {why}")
    f = shock_function(template, (key,))
    si = problem.si_values()
    rest = np.array([si[n] for n in template.names if n != key])
    batch = f.map(len(values))
    Rs = np.asarray(batch(np.asarray(values, float)[None, :] * spec.to_si, np.tile(rest[:, None], len(values))))
    k = Rs.shape[0]
    Rs = Rs.reshape(k, len(values), k).transpose(1, 0, 2)   # casadi stacks the batch column-wise
    return np.linalg.svd(Rs, compute_uv=False)[:, 0]

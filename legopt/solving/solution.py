"""Solving a problem and what a solve reports: IPOPT's own status, an independent verification of the
optimum, and a JSON-ready summary.  Reports and exports build on ``Solution``; nothing here plots.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from legopt.core import shock
from legopt.checks.jointspace import joint_space_transmission
from legopt.solving.nlp import Start, Transcription, run_start, start_points, transcribe
from legopt.problem.problem import Problem

CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
FEAS_TOL = 1e-7          # constraint violation accepted at a verified optimum (user units)


@dataclass(frozen=True)
class ConstraintValue:
    label: str
    lhs: float
    rhs: float
    equality: bool

    @property
    def g(self) -> float:
        return self.lhs - self.rhs

    @property
    def satisfied(self) -> bool:
        scale = max(1.0, abs(self.rhs))
        return abs(self.g) <= FEAS_TOL * scale if self.equality else self.g <= FEAS_TOL * scale

    @property
    def active(self) -> bool:
        return abs(self.g) <= 1e-6 * max(1.0, abs(self.rhs))

    def as_json(self) -> dict:
        return {"constraint": self.label, "value": self.lhs, "limit": self.rhs, "kind": "==" if self.equality else "<=",
                "satisfied": self.satisfied, "active": self.active}


@dataclass(frozen=True)
class Verification:
    """The optimum re-checked on the independent joint-space route with a numpy SVD."""

    sigma: tuple[float, ...]             # σ_max per scenario (joint-space R)
    R: tuple[np.ndarray, ...]            # reported block per scenario (joint-space R)
    route_gap: float                     # max |R_recursion − R_joint-space| over scenarios
    constraints: tuple[ConstraintValue, ...]
    at_bounds: tuple[str, ...]           # free parameters on a bound

    @property
    def sigma_max(self) -> float:
        return max(self.sigma)

    @property
    def feasible(self) -> bool:
        return all(c.satisfied for c in self.constraints)


def verify(problem: Problem, values: dict[str, float]) -> Verification:
    """σ_max of every scenario at ``values`` from the joint-space route (not the compiled recursion),
    the recursion's agreement with it, and every constraint's value."""
    sig, Rs, gap, cons = [], [], 0.0, []
    for k in range(len(problem.scenarios)):
        env = problem.environment(values, k)
        leg = problem.leg(env)
        Rj = joint_space_transmission(leg)
        Rr = np.asarray(shock.transmission(leg), dtype=float)
        gap = max(gap, float(np.abs(Rr - Rj).max()))
        Rs.append(Rj)
        sig.append(shock.sigma_max(Rj))
        full = env | Problem.leg_quantities(leg)
        for c in problem.constraints:
            if k in problem.constraint_scenarios(c):
                cons.append(ConstraintValue(problem.constraint_label(c, k), float(c.lhs(full)), float(c.rhs(full)), c.equality))
    bounds = tuple(p.name for p in problem.free if p.high > p.low and
                   min(values[p.name] - p.low, p.high - values[p.name]) <= 1e-7 * (p.high - p.low))
    return Verification(tuple(sig), tuple(Rs), gap, tuple(cons), bounds)


@dataclass(frozen=True)
class Solution:
    """The outcome of ``solve``: the best start, every start, and the verification of the best."""

    problem: Problem
    status: str                      # 'solved' | 'failed' | 'infeasible'
    best: Start
    starts: tuple[Start, ...]
    converged: tuple[bool, ...]
    values: dict[str, float]         # the free parameters at the optimum (user units)
    verification: Verification
    build_seconds: float

    @property
    def sigma_max(self) -> float:
        return self.verification.sigma_max

    @property
    def bound_gap(self) -> float:
        """IPOPT's bound t minus the verified σ_max²: ≥ 0 (up to rounding) since t ≥ λmax, and ≈ 0
        when the bound is tight; at a zero optimum it is IPOPT's tolerance on t."""
        return self.best.t - self.sigma_max ** 2

    @cached_property
    def baseline(self) -> Verification:
        """The same verification at the problem's own starting values, for comparison."""
        return verify(self.problem, {f.name: f.init for f in self.problem.free})

    @property
    def planar(self) -> bool:
        """True if R is reported as its in-plane 2×2 block."""
        return self.verification.R[0].shape == (2, 2)

    @property
    def solver_bound(self) -> float:
        """√t: the solver's own bound on the worst σ_max."""
        return float(np.sqrt(max(self.best.t, 0.0)))

    @property
    def converged_count(self) -> int:
        return int(sum(self.converged))

    def parameters(self) -> dict[str, float]:
        """Every parameter and derived quantity at the optimum (user units; the first scenario's
        value of a scenario parameter)."""
        env = self.problem.environment(self.values, 0)
        return {n: float(env[n]) for n in self.problem.units if n in env}

    def as_json(self) -> dict:
        p, v = self.problem, self.verification
        return {
            "problem": p.name, "status": self.status, "ipopt_status": self.best.ipopt_status,
            "iterations": self.best.iterations, "solve_seconds": self.best.seconds,
            "build_seconds": self.build_seconds, "sigma_max": self.sigma_max,
            "solver_t": self.best.t, "solver_bound": self.solver_bound,
            "bound_gap": self.bound_gap,
            "route_gap": v.route_gap, "planar": self.planar,
            "scenarios": [{"settings": dict(s), "sigma_max": sig, "R": R.tolist()}
                          for s, sig, R in zip(p.scenarios, v.sigma, v.R)],
            "parameters": self.parameters(), "free": [f.name for f in p.free],
            "units": {n: p.unit(n) for n in p.units},
            "constraints": [c.as_json() for c in v.constraints], "at_bounds": list(v.at_bounds),
            "starts": {"requested": len(self.starts), "converged": self.converged_count,
                       "runs": [{"ipopt_status": s.ipopt_status, "iterations": s.iterations,
                                 "seconds": s.seconds, "sigma_bound": float(np.sqrt(max(s.t, 0.0)))}
                                for s in self.starts]},
            "history": self.best.history,
        }


def _accepted(start: Start, tr: Transcription) -> tuple[bool, Verification]:
    v = verify(tr.problem, start.values(tr))
    bounded = v.sigma_max <= np.sqrt(max(start.t, 0.0)) * (1 + 1e-6) + 1e-10   # the bound holds on the independent route
    return start.ipopt_status in CONVERGED and v.feasible and bounded, v


def solve(problem: Problem, *, starts: int = 1, seed: int = 0, ipopt: dict | None = None,
          transcription: Transcription | None = None) -> Solution:
    """Solve from ``starts`` seeded starting points (the problem's own first) and keep the best
    verified one.  Status 'solved' needs IPOPT's success, feasibility and a tight bound on the
    independent route; 'infeasible' when IPOPT declared every start infeasible and each returned
    point does violate a constraint; otherwise 'failed'."""
    if starts < 1:
        raise ValueError(f"solve: starts must be at least 1, not {starts}")
    t0 = time.perf_counter()
    tr = transcription or transcribe(problem, ipopt=ipopt)
    build = time.perf_counter() - t0
    runs = [run_start(tr, z0, i) for i, z0 in enumerate(start_points(tr, starts, seed))]
    checked = [_accepted(r, tr) for r in runs]
    ok = tuple(c[0] for c in checked)
    if any(ok):
        i = min((i for i in range(len(runs)) if ok[i]), key=lambda i: checked[i][1].sigma_max)
        status = "solved"
    else:
        i = min(range(len(runs)), key=lambda i: (not checked[i][1].feasible, checked[i][1].sigma_max))
        # IPOPT's word alone is not enough: with no constraint violated at its point the claim is a
        # solver failure (seen at degenerate starts), not a property of the problem
        infeasible = all(r.ipopt_status == "Infeasible_Problem_Detected" and not c[1].feasible
                         for r, c in zip(runs, checked))
        status = "infeasible" if infeasible else "failed"
    return Solution(problem, status, runs[i], tuple(runs), ok, runs[i].values(tr), checked[i][1], build)

"""Transcription of a design problem into one NLP, and its solution by IPOPT.

    minimise τ   over  z ∈ [0, 1]ⁿ (the free parameters, x = low + (high − low) z) and τ = t / t_s
    subject to  every principal minor of  τ·1 − R_kᵀ R_k / t_s  is ≥ 0, for every scenario k,
                the problem's constraints, and the physical limits of any template parameter
                that an expression defines.

Why this form of the eigenvalue bound: a symmetric matrix is positive semidefinite exactly when all
of its 2ᵐ − 1 principal minors are non-negative (Sylvester's criterion, semidefinite form), so the
feasible t for a design are exactly t ≥ λmax(R_kᵀR_k) = σ_max(R_k)², and at the optimum
t* = max_k σ_max(R_k)²: the bound is exact.  The minors are polynomials in t and R, so IPOPT sees
smooth functions.  A slack factorisation t·1 − RᵀR = L Lᵀ is equivalent on paper, but its Jacobian
vanishes with L at the ideal leg's optimum R = 0; measured on `ideal-leg` from 5 starts it reached
σ_max of 1e-7 to 1e-10, the minors 3e-12 to 5e-12, every start converging (see the closing note).
The scale t_s (an NLP parameter, set per start to just above the start's worst λmax) makes every
minor O(1) at the start: IPOPT pushes inequality slacks ≥ 1e-2 into the interior, which at a start
near R = 0 (minors ~1e-8) made the start look infeasible to it and ended in a false
'Infeasible_Problem_Detected' (measured: `ideal-leg` started from its own optimum).
Built once per problem (``transcribe``) and reused for every start.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from legopt import shock
from legopt.problem import Problem

# IPOPT's defaults relax every constraint limit by 1e-8 and accept violations of 1e-4, which lets t sit
# below λmax by ~1 % when the 2×2 minor is ~1e-6 (measured on knee-extension); the bound must hold.
# A monotone barrier from μ = 1e-3 keeps IPOPT near its start: with the adaptive default it jumped
# between the two local optima of geared-knee and converged from 21 of 29 ideal-leg starts (25 now).
IPOPT_DEFAULTS = {"tol": 1e-12, "acceptable_tol": 1e-9, "max_iter": 500, "print_level": 0, "sb": "yes",
                  "mu_strategy": "monotone", "mu_init": 1e-3, "constr_viol_tol": 1e-14, "bound_relax_factor": 0.0}


@dataclass(frozen=True)
class ConstraintRow:
    """One row block of g: its label, its lower and upper limits, and the scenario it belongs to."""

    label: str
    lbg: float
    ubg: float
    kind: str            # 'bound' | 'constraint' | 'physical'


@dataclass
class Transcription:
    """The NLP of one problem, with the index bookkeeping to go between parameters and w."""

    problem: Problem
    solver: ca.Function
    n_free: int
    m: int                                   # size of each R block (2 planar, 3 spatial)
    lbw: np.ndarray
    ubw: np.ndarray
    rows: list[ConstraintRow]
    functions: dict[str, ca.Function] = field(default_factory=dict)

    def z_of(self, values: dict[str, float]) -> np.ndarray:
        out = []
        for p in self.problem.free:
            span = p.high - p.low
            out.append(0.0 if span == 0 else (values[p.name] - p.low) / span)
        return np.array(out)

    def values_of(self, z: np.ndarray) -> dict[str, float]:
        return {p.name: float(p.low + (p.high - p.low) * z[i]) for i, p in enumerate(self.problem.free)}

    def t_scale(self, z: np.ndarray) -> float:
        """t_s for a start: strictly above its worst λmax, so τ = 1 is an interior point of the bound."""
        Rs = [np.asarray(f(z)) for f in self.functions["R"]]
        return 1.2 * max(float(np.linalg.eigvalsh(R.T @ R)[-1]) for R in Rs) + 1e-4


def principal_minors(S: ca.SX) -> list[ca.SX]:
    """All 2ᵐ − 1 principal minors of a symmetric m×m matrix (m = 2 or 3), in closed form."""
    m = S.shape[0]
    out = [S[i, i] for i in range(m)]
    pairs = [(i, j) for i in range(m) for j in range(i + 1, m)]
    out += [S[i, i] * S[j, j] - S[i, j] * S[j, i] for i, j in pairs]
    if m == 3:
        out.append(ca.det(S))
    elif m != 2:
        raise ValueError(f"principal_minors: R must be 2×2 or 3×3, not {m}×{m}")
    return out


def transcribe(problem: Problem, *, ipopt: dict | None = None) -> Transcription:
    """Build the NLP and its IPOPT solver once."""
    free = problem.free
    n = len(free)
    z = ca.SX.sym("z", n)
    x = {p.name: p.low + (p.high - p.low) * z[i] for i, p in enumerate(free)}
    legs = [problem.leg(problem.environment(x, k)) for k in range(len(problem.scenarios))]
    Rs = [shock.transmission(leg) for leg in legs]
    m = Rs[0].shape[0]
    tau, ts = ca.SX.sym("tau"), ca.SX.sym("t_s")
    g, rows = [], []
    for k, R in enumerate(Rs):
        minors = principal_minors(tau * ca.SX.eye(m) - (R.T @ R) / ts)
        g += minors
        rows += [ConstraintRow(f"eigenvalue bound, scenario {k + 1}", 0.0, np.inf, "bound")] * len(minors)
    scen_names = set(problem.scenario_names())
    for c in problem.constraints:
        per = range(len(legs)) if c.names & (scen_names | {"leg_mass"}) else range(1)
        for k in per:
            env = problem.environment(x, k) | Problem.leg_quantities(legs[k])
            g.append(c.g(env))
            label = c.text if len(per) == 1 else f"{c.text} (scenario {k + 1})"
            rows.append(ConstraintRow(label, 0.0 if c.equality else -np.inf, 0.0, "constraint"))
    exprs = {name for name, _ in problem.expressions}
    for spec in problem.template.params:
        if spec.name not in exprs:
            continue
        for k in range(len(legs)):
            val = problem.environment(x, k)[spec.name]
            lo = -np.inf if spec.low is None else spec.low + (1e-9 if spec.open_low else 0.0)
            hi = np.inf if spec.high is None else spec.high - (1e-9 if spec.open_high else 0.0)
            g.append(val)
            rows.append(ConstraintRow(f"{spec.name} ({spec.doc}) within its physical range", lo, hi, "physical"))
    if problem.parts and problem.template.extents:
        env = problem.environment(x, 0)
        lengths = problem.template.extents({q.name: env[q.name] * q.to_si for q in problem.template.params})
        for ps in problem.parts:
            if ps.link in lengths:
                g.append(ps.at[0](env))
                rows.append(ConstraintRow(f"part on {ps.link} within the link (0 to {lengths[ps.link]:.4g} m)",
                                          0.0, lengths[ps.link], "physical"))
    w = ca.vertcat(z, tau)
    G = ca.vertcat(*g)
    nlp = {"x": w, "p": ts, "f": tau, "g": G}
    opts = {"ipopt": IPOPT_DEFAULTS | (ipopt or {}), "print_time": False, "record_time": True}
    solver = ca.nlpsol("legopt", "ipopt", nlp, opts)
    lbw = np.concatenate([np.zeros(n), [-np.inf]])     # τ ≥ λmax / t_s ≥ 0 follows from the minors
    ubw = np.concatenate([np.ones(n), [np.inf]])
    tr = Transcription(problem, solver, n, m, lbw, ubw, rows)
    tr.functions["R"] = [ca.Function(f"R{k}", [z], [R]) for k, R in enumerate(Rs)]
    tr.functions["nlp"] = ca.Function("nlp", [w, ts], [tau, G], ["w", "t_s"], ["f", "g"])
    return tr


@dataclass(frozen=True)
class Start:
    """One IPOPT run from one starting point."""

    index: int
    z0: np.ndarray
    w: np.ndarray
    ipopt_status: str
    success: bool
    iterations: int
    seconds: float
    t: float             # the solver's bound on the worst σ_max², τ t_s
    t_scale: float
    history: dict        # per iteration: obj (t, unscaled), inf_pr, inf_du

    def values(self, tr: Transcription) -> dict[str, float]:
        return tr.values_of(np.clip(self.w[: tr.n_free], 0.0, 1.0))


def run_start(tr: Transcription, z0: np.ndarray, index: int = 0) -> Start:
    t_s = tr.t_scale(z0)
    w0 = np.concatenate([z0, [1.0]])
    lbg = np.array([r.lbg for r in tr.rows])
    ubg = np.array([r.ubg for r in tr.rows])
    t0 = time.perf_counter()
    sol = tr.solver(x0=w0, p=t_s, lbx=tr.lbw, ubx=tr.ubw, lbg=lbg, ubg=ubg)
    seconds = time.perf_counter() - t0
    st = tr.solver.stats()
    it = st.get("iterations", {})
    history = {k: list(map(float, it.get(k, []))) for k in ("obj", "inf_pr", "inf_du")}
    history["obj"] = [t_s * v for v in history["obj"]]
    w = np.asarray(sol["x"]).ravel()
    return Start(index=index, z0=z0, w=w, ipopt_status=str(st.get("return_status", "unknown")),
                 success=bool(st.get("success", False)), iterations=int(st.get("iter_count", -1)),
                 seconds=seconds, t=float(w[tr.n_free]) * t_s, t_scale=t_s, history=history)


def start_points(tr: Transcription, starts: int, seed: int) -> list[np.ndarray]:
    """The problem's own start first, then seeded uniform draws in the box."""
    rng = np.random.default_rng(seed)
    first = tr.z_of({p.name: p.init for p in tr.problem.free})
    return [first] + [rng.uniform(0.0, 1.0, tr.n_free) for _ in range(starts - 1)]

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
σ_max of 1e-7 to 1e-10, the minors 3e-12 to 5e-12, every start converging.
The scale t_s (an NLP parameter, set per start to just above the start's worst λmax) makes every
minor O(1) at the start: IPOPT pushes inequality slacks ≥ 1e-2 into the interior, which at a start
near R = 0 (minors ~1e-8) made the start look infeasible to it and ended in a false
'Infeasible_Problem_Detected' (measured: `ideal-leg` started from its own optimum).
Built once per structure (``transcribe``: every number of the problem is a parameter of the NLP,
``legopt.problem.structure``) and reused for every start and every problem of that structure.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from legopt.core import shock
from legopt.problem.problem import Problem
from legopt.problem.state import ScenarioState
from legopt.problem.structure import Symbolic, numbers, structure, symbolic
from legopt.solving import builds

# IPOPT's defaults relax every constraint limit by 1e-8 and accept violations of 1e-4, which lets t sit
# below λmax by ~1 % when the 2×2 minor is ~1e-6 (measured on knee-extension); the bound must hold.
# A monotone barrier from μ = 1e-3 keeps IPOPT near its start: with the adaptive default it jumped
# between the two local optima of geared-knee and converged from 21 of 29 ideal-leg starts (25 now).
TAU_FLOOR = -1e-4           # the lower bound on τ (see transcribe)
IPOPT_DEFAULTS = {"tol": 1e-12, "acceptable_tol": 1e-9, "max_iter": 500, "print_level": 0, "sb": "yes",
                  "mu_strategy": "monotone", "mu_init": 1e-3, "constr_viol_tol": 1e-14, "bound_relax_factor": 0.0}


@dataclass(frozen=True)
class ConstraintRow:
    """One row of g: its label for reports, its lower and upper limits, and its kind."""

    label: str
    lbg: float
    ubg: float
    kind: str            # 'bound' | 'constraint' | 'physical' | 'closure'


@dataclass(frozen=True)
class ScenarioContext:
    """What a row of g may depend on in one scenario: its state (every parameter, the leg, its
    quantities and the constraints' values: ``Problem.state``), the reported R, and the NLP's τ
    and t_s."""

    state: ScenarioState
    R: ca.SX
    tau: ca.SX
    ts: ca.SX

    @property
    def env(self) -> dict:
        return self.state.env


@dataclass(frozen=True)
class RowGroup:
    """One kind of row of g, declared once: its value in a scenario (one or more rows), the scenarios
    whose value enters g, its label in scenario k, its limits and its kind."""

    value: Callable[[ScenarioContext], list]
    scenarios: tuple[int, ...]
    label: Callable[[int], str]
    lbg: float
    ubg: float
    kind: str


def row_groups(problem: Problem) -> list[RowGroup]:
    """Every row of g, in the order they are emitted: the eigenvalue bound, the problem's constraints,
    the physical limits of expression-defined template parameters, and parts within their links."""
    K = tuple(range(len(problem.scenarios)))
    groups = [RowGroup(lambda c: principal_minors(c.tau * ca.SX.eye(min(c.R.shape)) - shock.gram(c.R) / c.ts), K,
                       lambda k: f"eigenvalue bound, scenario {k + 1}", 0.0, np.inf, "bound")]
    for con in problem.constraints:
        groups.append(RowGroup(lambda c, con=con: [c.state.constraint_value(con).g], tuple(problem.constraint_scenarios(con)),
                               lambda k, con=con: problem.constraint_label(con, k),
                               0.0 if con.equality else -np.inf, 0.0, "constraint"))
    exprs = {name for name, _ in problem.expressions}
    for spec in (sp for sp in problem.template.params if sp.name in exprs):
        lo, hi = spec.nlp_interval()
        groups.append(RowGroup(lambda c, spec=spec: [c.env[spec.name]], K,
                               lambda k, spec=spec: f"{spec.name} ({spec.doc}) within its physical range", lo, hi, "physical"))
    lengths = problem.template.extents
    for ps in (ps for ps in problem.parts if ps.link in lengths):
        L = lengths[ps.link]
        groups.append(RowGroup(lambda c, ps=ps: [ps.at[0](c.env)], (0,),
                               lambda k, ps=ps, L=L: f"part on {ps.link} within the link (0 to {L:.4g} m)", 0.0, L, "physical"))
    return groups + loop_row_groups(problem, K)


def loop_row_groups(problem: Problem, K: tuple[int, ...]) -> list[RowGroup]:
    """A closed-chain leg's rows (issue 23): each reach margin of the template ≥ 0, and the closure
    rows of every loop whose posture is free, = 0 (held to IPOPT's constr_viol_tol; ``verify`` checks
    them to ``CLOSURE_TOL``)."""
    groups = [RowGroup(lambda c, label=label: [problem.reach_margins(c.env)[label]], K,
                       lambda k, label=label: f"{label} (scenario {k + 1})", 0.0, np.inf, "physical")
              for label in problem.reach_margins(problem.environment())]
    groups += [RowGroup(lambda c, loop=loop: problem.loop_gaps(c.env)[loop], K,
                        lambda k, loop=loop: f"loop {loop} closes (scenario {k + 1})", 0.0, 0.0, "closure")
               for loop in problem.free_loops]
    return groups


@dataclass(frozen=True)
class ScenarioJacobian:
    """R_k and ∂vec(R_k)/∂z at z for one scenario k: one function shared by every scenario or, where
    scenarios are separate functions, one per scenario; each called with scenario k's values and the
    problem's shared numbers."""

    functions: tuple[ca.Function, ...]
    values: np.ndarray                       # scenario values, a column per scenario
    shared: np.ndarray

    def __call__(self, z: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        f = self.functions[k if len(self.functions) > 1 else 0]
        return tuple(np.asarray(v, float) for v in f(z, self.values[:, k], self.shared))


@dataclass(frozen=True)
class Built:
    """The NLP of one structure (``legopt.problem.structure``), built once and shared by every problem
    of it: IPOPT's solver and the functions the certificate needs, each taking the problem's numbers
    p = [shared numbers; every scenario's values] (and the solver's p = [t_s; p])."""

    solver: ca.Function
    n_free: int
    m: int
    c: int
    lbw: np.ndarray
    ubw: np.ndarray
    sizes: tuple[int, ...]             # rows of each row group in one scenario
    R_all: ca.Function                 # (z, p) → every scenario's R side by side
    nlp: ca.Function                   # (w, [t_s; p]) → (f, g)
    dR: tuple[ca.Function, ...]        # (z, s_k, shared) → (R_k, ∂vec(R_k)/∂z): one for every scenario, or one each
    dg: ca.Function                    # (w, [t_s; p]) → (g, ∂g/∂w) over the rows that are not the bound


@dataclass(frozen=True)
class Transcription:
    """The NLP of one problem: its structure's ``Built`` NLP with the problem's numbers, the rows of g
    with their labels, and the index bookkeeping to go between parameters and w.

    ``R_all`` maps z to every scenario's reported R side by side (m × K·m); ``nlp`` maps (w, t_s) to
    the objective and g as IPOPT sees them; ``dR`` (per scenario) and ``dg`` add the derivatives that
    ``legopt.solving.certificate`` needs; ``parameters(t_s)`` is the solver's p."""

    problem: Problem
    built: Built
    numbers: np.ndarray                      # p: the shared numbers, then every scenario's values
    rows: tuple[ConstraintRow, ...]
    dR: ScenarioJacobian                     # (z, k) → (R_k, ∂vec(R_k)/∂z), for the certificate

    @property
    def solver(self) -> ca.Function:
        return self.built.solver

    @property
    def n_free(self) -> int:
        return self.built.n_free

    @property
    def m(self) -> int:
        """Rows of each R block (2 planar, 3 spatial)."""
        return self.built.m

    @property
    def cols(self) -> int:
        """Columns of each R block: m, or m × the landing feet."""
        return self.built.c

    @property
    def lbw(self) -> np.ndarray:
        return self.built.lbw

    @property
    def ubw(self) -> np.ndarray:
        return self.built.ubw

    def parameters(self, t_s):
        """The solver's p = [t_s; the problem's numbers] (symbolic where t_s is)."""
        if isinstance(t_s, (ca.MX, ca.SX)):
            return ca.vertcat(t_s, self.numbers)
        return np.concatenate([[t_s], self.numbers])

    def R_all(self, z: np.ndarray):
        return self.built.R_all(z, self.numbers)

    def nlp(self, w: np.ndarray, t_s: float):
        return self.built.nlp(w, self.parameters(t_s))

    def dg(self, w: np.ndarray, t_s: float):
        return self.built.dg(w, self.parameters(t_s))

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
        Rs = np.asarray(self.R_all(z))
        Rs = [Rs[:, k * self.cols:(k + 1) * self.cols] for k in range(Rs.shape[1] // self.cols)]
        return 1.2 * max(float(np.linalg.eigvalsh(shock.gram(R))[-1]) for R in Rs) + 1e-4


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


def scenario_rows(problem: Problem, groups: list[RowGroup], z: ca.SX, tau: ca.SX, ts: ca.SX, overrides: dict, k: int):
    """Scenario k's rows of g in SX at the scaled free parameters z (and ``overrides``), group by
    group (with each group's row count), and its R."""
    x = {p.name: p.low + (p.high - p.low) * z[i] for i, p in enumerate(problem.free)}
    state = problem.state(x | overrides, k)
    R = shock.transmission(state.leg)
    ctx = ScenarioContext(state, R, tau, ts)
    values = [grp.value(ctx) for grp in groups]
    return ca.vertcat(*[v for vs in values for v in vs]), [len(vs) for vs in values], R


def _scenario_matrix(sym: Symbolic, groups: list[RowGroup], z, tau, ts, Z, TAU, TS, C, S):
    """Every scenario's rows of g as the columns of one MX matrix, the row count of each group, the
    function (z, shared numbers, scenario values) → every scenario's R, its block size, and the
    per-scenario Jacobians of R.

    One SX function of (z, τ, t_s, a scenario's values, the shared numbers) is mapped over the
    scenarios in an MX graph, so K scenarios cost one symbolic build and one derivative generation,
    not K of each as K inlined SX copies would.  Scenarios that set parameters the leg needs as
    numbers (a URDF leg's joint angles off the leg) get one SX function each instead."""
    problem, c, s = sym.problem, sym.shared, sym.scenario
    K = len(problem.scenarios)
    if K == 1 or not problem.needs_numbers(problem.scenario_names()):
        rows_k, sizes, R = scenario_rows(problem, groups, z, tau, ts, {}, 0)
        Gmat = ca.Function("scenario_rows", [z, tau, ts, s, c], [rows_k]).map(K)(Z, TAU, TS, S, C)
        FR = ca.Function("scenario_R", [z, s, c], [R]).map(K)
        dR = (ca.Function("dR", [z, s, c], [R, ca.jacobian(ca.vec(R), z)]),)
        return Gmat, sizes, FR(Z, S, C), R.shape, dR
    cols, Rcols, dR = [], [], []
    for k in range(K):
        rows_k, sizes, R = scenario_rows(problem, groups, z, tau, ts, {}, k)
        f = ca.Function(f"scenario_rows_{k}", [z, tau, ts, s, c], [rows_k])
        cols.append(f(Z, TAU, TS, S[:, k], C))
        Fk = ca.Function(f"scenario_R_{k}", [z, s, c], [R])
        Rcols.append(Fk(Z, S[:, k], C))
        dR.append(ca.Function(f"dR_{k}", [z, s, c], [R, ca.jacobian(ca.vec(R), z)]))
    return ca.horzcat(*cols), sizes, ca.horzcat(*Rcols), R.shape, tuple(dR)


def build(problem: Problem, ipopt: dict | None = None) -> Built:
    """Build the NLP of ``problem``'s structure and its IPOPT solver (see the module's docstring for
    the formulation), every number of the problem a parameter."""
    sym = symbolic(problem)
    twin = sym.problem
    n, K = len(problem.free), len(problem.scenarios)
    n_shared, n_s = sym.shared.numel(), sym.scenario.numel()
    z, tau, ts = ca.SX.sym("z", n), ca.SX.sym("tau"), ca.SX.sym("t_s")
    Z, TAU, TS = ca.MX.sym("z", n), ca.MX.sym("tau"), ca.MX.sym("t_s")
    P = ca.MX.sym("p", n_shared + K * n_s)
    C, S = P[:n_shared], ca.reshape(P[n_shared:], n_s, K)       # scenario k's values: column k
    groups = row_groups(twin)
    Gmat, sizes, R_all, (m, c), dR = _scenario_matrix(sym, groups, z, tau, ts, Z, TAU, TS, C, S)
    g = []
    offset = 0
    for grp, size in zip(groups, sizes):
        for k in grp.scenarios:
            g.append(Gmat[offset:offset + size, k])
        offset += size
    w = ca.vertcat(Z, TAU)
    G = ca.vertcat(*g)
    p = ca.vertcat(TS, P)
    # a function with no value at an iterate (pareto's sqrt(dead_mass - 0.05) below 0.05) makes IPOPT step back; CasADi
    # printed a warning line for each (330 for two points); the status says what came of it
    opts = {"ipopt": IPOPT_DEFAULTS | (ipopt or {}), "print_time": False, "record_time": True, "show_eval_warnings": False}
    solver = ca.nlpsol("legopt", "ipopt", {"x": w, "p": p, "f": TAU, "g": G}, opts)
    # τ ≥ λmax / t_s ≥ 0 follows from the minors; a bound just below zero (τ = 1 at the start) keeps
    # IPOPT's iterates from diving far below it, where a 2×2 minor is positive on its wrong branch
    # (ideal-leg: 353 iterations to 42).  A bound at exactly 0 puts a barrier on τ at R = 0 and left
    # a bounds-only two-link problem uncertified (tests/test_certificate.py)
    lbw = np.concatenate([np.zeros(n), [TAU_FLOOR]])
    ubw = np.concatenate([np.ones(n), [np.inf]])
    bound_rows = sum(sizes[0] for _ in groups[0].scenarios)        # the eigenvalue bound's rows come first
    Gc = G[bound_rows:] if G.numel() > bound_rows else ca.MX(0, 1)   # the certificate needs only the others
    return Built(solver, n, m, c, lbw, ubw, tuple(sizes), ca.Function("R_all", [Z, P], [R_all]),
                 ca.Function("nlp", [w, p], [TAU, G], ["w", "p"], ["f", "g"]), dR,
                 ca.Function("dg", [w, p], [Gc, ca.jacobian(Gc, w)]))


def transcribe(problem: Problem, *, ipopt: dict | None = None) -> Transcription:
    """The NLP of ``problem``: its structure's, built on the first call in the process
    (``legopt.solving.builds``) and reused for every problem of that structure, with this
    problem's numbers."""
    st = structure(problem)
    key = (st, tuple(sorted((ipopt or {}).items())))
    built = builds.once("nlp", key, lambda: build(problem, ipopt), lambda: st.digest)
    nums = numbers(problem)
    p = np.concatenate([nums.shared, nums.scenarios.ravel()])      # each scenario's values in turn: S column by column
    rows = []
    for grp, size in zip(row_groups(problem), built.sizes):
        for k in grp.scenarios:
            rows += [ConstraintRow(grp.label(k), grp.lbg, grp.ubg, grp.kind)] * size
    dR = ScenarioJacobian(built.dR, nums.scenarios.T, nums.shared)
    return Transcription(problem, built, p, tuple(rows), dR)


@dataclass(frozen=True)
class Start:
    """One run of a solver from one starting point: IPOPT's (``run_start``), the Gauss–Newton
    search for R = 0 (``legopt.solving.zero``), which does not run IPOPT, or IPOPT on the bound over
    sampled directions (``legopt.solving.coalesced``), continuing from ``after``."""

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
    solver: str = "IPOPT"          # or "Gauss-Newton", "IPOPT-directions"
    after: str = ""                # what an IPOPT-directions run continued from, in words

    def values(self, tr: Transcription) -> dict[str, float]:
        return tr.values_of(np.clip(self.w[: tr.n_free], 0.0, 1.0))

    @property
    def said(self) -> str:
        """What the solver said, in words: IPOPT's return status and iterations, the direction
        bound's outcome, or the Gauss–Newton steps to R = 0."""
        if self.solver == "IPOPT":
            return f"IPOPT: {self.ipopt_status}, {self.iterations} iterations"
        if self.solver == "IPOPT-directions":
            how = "stopped where the certificate holds" if self.success else f"{self.ipopt_status}, not certified"
            return (f"IPOPT on the bound over sampled directions (coalesced singular values): {how}, "
                    f"{self.iterations} iterations, after {self.after}")
        return f"Gauss–Newton reached R = 0 in {self.iterations} steps (IPOPT not run)"


def run_start(tr: Transcription, z0: np.ndarray, index: int = 0) -> Start:
    t_s = tr.t_scale(z0)
    w0 = np.concatenate([z0, [1.0]])
    lbg = np.array([r.lbg for r in tr.rows])
    ubg = np.array([r.ubg for r in tr.rows])
    t0 = time.perf_counter()
    sol = tr.solver(x0=w0, p=tr.parameters(t_s), lbx=tr.lbw, ubx=tr.ubw, lbg=lbg, ubg=ubg)
    seconds = time.perf_counter() - t0
    st = tr.solver.stats()
    it = st.get("iterations", {})
    history = {k: list(map(float, it.get(k, []))) for k in ("obj", "inf_pr", "inf_du")}
    history["obj"] = [t_s * v for v in history["obj"]]
    w = np.asarray(sol["x"]).ravel()
    return Start(index=index, z0=z0, w=w, ipopt_status=str(st.get("return_status", "unknown")),
                 success=bool(st.get("success", False)), iterations=int(st.get("iter_count", -1)),
                 seconds=seconds, t=float(w[tr.n_free]) * t_s, t_scale=t_s, history=history)

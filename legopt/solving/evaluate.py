"""Evaluate a problem's shock: one design numerically, many through one compiled function.

``shock_graph`` builds R symbolically (CasADi SX) once per structure, scenario and choice of inputs
(``legopt.problem.structure``): a ``casadi.Function`` of those parameters (user units) and of the
problem's other numbers; ``shock_function`` is the same with the numbers folded in, and ``batch_R``
evaluates the graph over a batch through its compiled kernel (``kernel.py``); the sweeps
(``legopt.solving.sweeps``) run on top of it.  All run the same ``legopt.core.shock`` code as the
numeric path of ``evaluate``.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from legopt.core import shock
from legopt.core.impact import Impact, directional_imf, foot_impulses, ground_normal, imf, impact, landing_direction
from legopt.problem.problem import Problem
from legopt.problem.state import ConstraintValue, ScenarioState

FOOT_NAMES = ("leg_mass", "foot_x", "foot_y", "foot_z")     # the built-in quantities evaluate reports besides the impact's


@dataclass(frozen=True)
class ImpactSummary:
    """A landing's costs besides the shock at Q (``legopt.core.impact``), numeric, with the worst
    case of each map over landing directions (its largest singular value, per m/s of Δv_P)."""

    impact: Impact
    worst_direction: np.ndarray    # unit Δv_P along which R passes on σ_max
    feet: tuple[str, ...] = ()     # the landing feet, in the order of R's column blocks
    foot_impulses: tuple[np.ndarray, ...] = ()   # each foot's impulse per m/s landing along worst_direction
    normal: np.ndarray | None = None             # the ground's normal (up)
    landing: np.ndarray | None = None            # the feet's stacked velocity steps of that landing

    @property
    def pulling(self) -> tuple[str, ...]:
        """The feet whose impulse along the worst landing direction would pull on the ground (its
        normal component negative): a rigid simultaneous impact of all of them is then not consistent."""
        if self.normal is None:
            return ()
        return tuple(name for name, f in zip(self.feet, self.foot_impulses) if float(f @ self.normal) < 0)

    @property
    def foot_inertia_max(self) -> float:
        return float(np.linalg.eigvalsh(np.asarray(self.impact.foot_inertia, float))[-1])

    @property
    def imf(self) -> float:
        return float(imf(self.impact.foot_inertia, self.impact.locked_mobility))

    @property
    def imf_worst_direction(self) -> float:
        u = self.worst_direction if self.landing is None else self.landing / np.linalg.norm(self.landing)
        return directional_imf(self.impact.foot_inertia, self.impact.locked_mobility, u)

    def gear_worst(self) -> dict[str, float]:
        return {n: float(np.linalg.norm(np.asarray(g, float))) for n, g in zip(self.impact.gear_names, self.impact.gear_impulses)}

    @property
    def torso_force_worst(self) -> float:
        return shock.sigma_max(np.asarray(self.impact.torso_force, float))

    @property
    def torso_moment_worst(self) -> float:
        return shock.sigma_max(np.asarray(self.impact.torso_moment, float))

    def as_json(self) -> dict:
        im = self.impact
        arr = lambda x: np.asarray(x, float).tolist()
        return {"foot_inertia": arr(im.foot_inertia), "foot_inertia_max": self.foot_inertia_max,
                "locked_foot_mobility": arr(im.locked_mobility), "imf": self.imf,
                "worst_direction": self.worst_direction.tolist(), "imf_worst_direction": self.imf_worst_direction,
                "joint_rates": {n: arr(q)[0] for n, q in zip(im.joint_names, im.joint_rates)},
                "gear_impulse": {n: {"map": arr(g)[0], "worst": self.gear_worst()[n]} for n, g in zip(im.gear_names, im.gear_impulses)},
                "torso_impulse": {"force": arr(im.torso_force), "moment_about_Q": arr(im.torso_moment),
                                  "force_worst": self.torso_force_worst, "moment_worst": self.torso_moment_worst},
                "feet": [{"foot": n, "impulse": f.tolist(), "pushes": bool(f @ self.normal >= 0)}
                         for n, f in zip(self.feet, self.foot_impulses)] if self.normal is not None else [],
                "feet_pulling": list(self.pulling)}


@dataclass(frozen=True)
class ScenarioResult:
    settings: dict[str, float]     # the scenario's own parameter values (user units)
    R: np.ndarray                  # the reported block: 2×2 in-plane for a planar leg, else 3×3
    singular_values: np.ndarray
    impact: ImpactSummary | None = None
    quantities: dict[str, float] | None = None                 # leg_mass, foot_x/y/z and the derived quantities that name them
    constraints: tuple[ConstraintValue, ...] = ()              # the constraints imposed in this scenario, at these values

    @property
    def sigma_max(self) -> float:
        return float(self.singular_values[0])

    def as_json(self) -> dict:
        out = {"settings": self.settings, "sigma_max": self.sigma_max, "R": self.R.tolist(),
               "singular_values": self.singular_values.tolist()}
        out |= {"quantities": dict(self.quantities)} if self.quantities is not None else {}
        return out | ({"impact": self.impact.as_json()} if self.impact is not None else {})


@dataclass(frozen=True)
class Evaluation:
    """R and what goes with it in every scenario; for a problem over landing ranges also the worst
    over the whole box (``over_box``, a ``legopt.solving.exchange.BoxWorst``) and the landing there
    (``box_landing``), which are then the evaluation's worst case."""

    scenarios: tuple[ScenarioResult, ...]
    planar: bool
    parameters: dict               # every parameter and derived quantity, user units (degrees for angles); a list per scenario where they vary
    over_box: object | None = None
    box_landing: ScenarioResult | None = None

    @property
    def worst(self) -> ScenarioResult:
        """The worst landing: over the box where there are ranges, else over the scenarios."""
        top = max(self.scenarios, key=lambda s: s.sigma_max)
        return self.box_landing if self.box_landing is not None and self.box_landing.sigma_max > top.sigma_max else top

    @property
    def sigma_max(self) -> float:
        return self.worst.sigma_max

    @property
    def constraints(self) -> tuple[ConstraintValue, ...]:
        """Every constraint in every scenario it is imposed in, at the evaluated values."""
        return tuple(c for s in self.scenarios for c in s.constraints)

    def as_json(self) -> dict:
        return {"R": self.worst.R.tolist(), "sigma_max": self.sigma_max,
                "singular_values": self.worst.singular_values.tolist(), "planar": self.planar,
                "parameters": dict(self.parameters), "constraints": [c.as_json() for c in self.constraints],
                "scenarios": [s.as_json() for s in self.scenarios]} \
            | ({"range": self.over_box.as_json()} if self.over_box is not None else {})


def scenario_result(problem: Problem, R: np.ndarray, k: int, impact: Impact | None = None, leg=None,
                    state: ScenarioState | None = None) -> ScenarioResult:
    """One scenario's R and what goes with it: the impact's summary (with ``impact``), and with
    ``state`` the leg's quantities and the constraints' values there."""
    summary = None
    if impact is not None:
        v = np.linalg.svd(R)[2][0]
        if leg is None:
            summary = ImpactSummary(impact, v)
        else:
            dv = landing_direction(leg, v)
            names = tuple(f.name or f"foot {i + 1}" for i, f in enumerate(leg.landing))
            summary = ImpactSummary(impact, v, names, tuple(foot_impulses(leg, impact.foot_inertia, dv)), ground_normal(leg), dv)
    quantities = constraints = None
    if state is not None:
        full = state.quantities
        quantities = {n: float(full[n]) for n in FOOT_NAMES + tuple(n for n, _ in problem.leg_derived)}
        constraints = state.constraint_values()
    return ScenarioResult(dict(problem.scenarios[k]), R, shock.singular_values(R), summary, quantities, constraints or ())


def evaluate(problem: Problem, values: dict[str, float] | None = None) -> Evaluation:
    """R and its singular values for every scenario, on the numeric (numpy) path, at the problem's
    values or at ``values`` (user units, e.g. an optimum)."""
    results, planar = [], False
    for k in range(len(problem.scenarios)):
        state = problem.state(values, k)
        leg = state.leg
        planar = leg.planar
        results.append(scenario_result(problem, np.asarray(shock.transmission(leg), dtype=float), k, impact(leg), leg, state))
    return Evaluation(tuple(results), planar, problem.parameter_values(values))


def shock_graph(problem: Problem, names: tuple[str, ...], scenario: int = 0) -> ca.Function:
    """R (the reported block) for one scenario as a ``casadi.Function`` of ``(x, p)``: x the
    parameters ``names`` (user units, in that order), p every other number of the problem
    (``graph_inputs``), so that one graph, and one kernel of it, serves every problem of the same
    structure (``legopt.problem.structure``).  Built once per structure and process."""
    from legopt.problem.structure import structure, symbolic
    from legopt.solving import builds
    key = (structure(problem).scenario(scenario), tuple(names))

    def make() -> ca.Function:
        sym = symbolic(problem)
        x = ca.SX.sym("x", len(names))
        leg = sym.problem.state({n: x[i] for i, n in enumerate(names)}, scenario).leg
        return ca.Function("R", [x, sym.inputs], [shock.transmission(leg)], ["x", "p"], ["R"])
    return builds.once("shock graph", key, make, lambda: structure(problem).digest)


def graph_inputs(problem: Problem, scenario: int = 0) -> np.ndarray:
    """The p of scenario ``scenario``'s graphs (``shock_graph``): the problem's numbers."""
    from legopt.problem.structure import numbers
    return numbers(problem).of(scenario)


@lru_cache(maxsize=256)
def shock_function(problem: Problem, names: tuple[str, ...], scenario: int = 0, *, jit: bool = False) -> ca.Function:
    """R (the reported block) for one scenario as a ``casadi.Function`` of the parameters ``names``
    (user units, in that order); every other parameter at the problem's value, folded into the
    graph as a constant.  ``jit`` compiles it to machine code with the system C compiler (a compile
    of its own, once).  Made from ``shock_graph`` without building the leg again."""
    x = ca.SX.sym("x", len(names))
    R = shock_graph(problem, names, scenario)(x, ca.DM(graph_inputs(problem, scenario)))
    opts = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O3"], "verbose": False}} if jit else {}
    return ca.Function("R", [x], [R], ["x"], ["R"], opts)


@lru_cache(maxsize=256)
def _mapped(f: ca.Function, N: int) -> ca.Function:
    return f.map(N)


BATCH_METHODS = ("auto", "kernel", "casadi", "casadi-jit")


def batch_R(problem: Problem, names: tuple[str, ...], X: np.ndarray, scenario: int = 0, *,
            method: str = "auto", threads: int | None = None) -> np.ndarray:
    """R at each row of X (N × len(names), user units): an (N, k, k) array.

    ``method``: "kernel" is the compiled batch kernel of ``shock_graph`` (``kernel.py``: SIMD across
    designs, on ``threads`` threads, reading X in place; the problem's other numbers are its shared
    inputs); "casadi" one call of the mapped CasADi function; "casadi-jit" the same compiled by
    CasADi's JIT, numbers folded in; "auto" the kernel where a C compiler is there, else "casadi"
    (with a warning, once)."""
    if method not in BATCH_METHODS:
        raise ValueError(f"batch_R: method {method!r}; expected one of {', '.join(BATCH_METHODS)}")
    X = np.asarray(X, dtype=float)
    if method == "casadi-jit":
        return rows_of(shock_function(problem, names, scenario, jit=True), X, method=method)
    return rows_of(shock_graph(problem, names, scenario), X, graph_inputs(problem, scenario), method=method, threads=threads)


def rows_of(f: ca.Function, X: np.ndarray, params: np.ndarray | None = None, *, method: str = "auto",
            threads: int | None = None, wait: bool = True) -> np.ndarray:
    """``f`` (one dense input per row and, if it takes a second, ``params`` shared by every row; one
    output) at each row of X: N × f's output shape (N × r, or N × r × c for a matrix), by the batch
    kernel or CasADi's mapped function, as ``batch_R``'s ``method`` says.  Every batch evaluation
    in legopt goes through here.  ``wait`` False (with "auto"): a kernel that is not ready within
    ``compiling.WAIT`` is built in the background and this call maps (``legopt.solving.compiling``)."""
    if method in ("auto", "kernel"):
        from legopt.solving import kernel       # here, not at import: one-shot commands never build a batch
        try:
            if method == "auto" and not wait:
                from legopt.solving import compiling
                ready = compiling.kernel_if_ready(f)
            else:
                ready = kernel.compile_function(f)
            if ready is not None:
                return ready(X, params, threads=threads)
        except kernel.KernelError as err:
            if method == "kernel":
                raise
            _warn_fallback(str(err))
    N, r, c = X.shape[0], f.size1_out(0), f.size2_out(0)
    args = [X.T] + ([np.asarray(params, float).reshape(-1, 1)] if f.n_in() > 1 else [])     # a shared input is repeated
    Y = np.asarray(_mapped(f, N)(*args)).reshape(r, N, c).transpose(1, 0, 2)   # casadi stacks the batch column-wise
    return Y if c > 1 else Y[:, :, 0]


@lru_cache(maxsize=1)
def _warn_fallback(why: str) -> None:
    warnings.warn(f"legopt: batch evaluation falls back to CasADi's mapped function ({why})", RuntimeWarning, stacklevel=3)

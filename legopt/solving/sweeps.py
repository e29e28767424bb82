"""Sweeps: the worst-case σ_max over a problem's scenarios, and whether its constraints hold, at many
points that set a few parameters (a path, or a grid), every point through one batch kernel per
scenario.

``sweep_graph`` is, for one scenario, a function of the swept values x and of the problem's other
numbers p (``legopt.problem.structure``): vec R, each constraint's two sides, and what each point's
checks look at (the expressions that depend on x, and the template parameters and parts among
them).  It is built once per structure.  The points are checked all at once, as
``Problem.point_checker`` checks one: the first point that fails is given to the point checker
itself, which raises its error, so a sweep names the first bad point with the same message as
before.  Parameters the leg needs as numbers (a URDF joint off the leg) cannot be symbols: a sweep
over one builds each point's leg numerically.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from legopt.core import shock
from legopt.errors import NO_VALUE, LegError, ProblemError, did_you_mean
from legopt.problem.problem import Problem
from legopt.problem.state import holds
from legopt.problem.structure import structure, symbolic
from legopt.solving import builds
from legopt.solving.evaluate import graph_inputs, rows_of


@dataclass(frozen=True)
class SweepGraph:
    """One scenario's sweep function and the layout of its output column: vec R (m × c, column-major),
    then the ``constraints`` imposed in the scenario (left side minus right, and the right side, for
    each), then one value per check (``checks``: its kind, "finite", "mass", "physical" or "within",
    and its limit, a ``ParamSpec`` or a link's extent)."""

    f: ca.Function
    m: int
    c: int
    constraints: int
    checks: tuple[tuple[str, object], ...]


def sweep_graph(problem: Problem, keys: tuple[str, ...], scenario: int) -> SweepGraph:
    """Scenario ``scenario``'s sweep function of (x, p) (see the module's docstring), once per structure."""
    key = (structure(problem).scenario(scenario), tuple(keys))
    return builds.once("sweep graph", key, lambda: _sweep_graph(problem, keys, scenario), lambda: structure(problem).digest)


def _sweep_graph(problem: Problem, keys: tuple[str, ...], scenario: int) -> SweepGraph:
    sym = symbolic(problem)
    twin = sym.problem
    x = ca.SX.sym("x", len(keys))
    state = twin.state({n: x[i] for i, n in enumerate(keys)}, scenario)
    R = shock.transmission(state.leg)
    out = [ca.vec(R)]
    cons = state.constraint_values()
    for cv in cons:
        out += [cv.g, cv.rhs]
    exprs, specs, parts = twin.dependents(keys)
    env, checks = state.env, []
    for name, _ in exprs:
        out.append(env[name])
        checks.append(("finite", None))
    for spec in specs:
        out.append(env[spec.name])
        checks.append(("physical", spec))
    extents = twin.template.extents
    for ps in parts:
        values = [ex(env) for ex in (ps.mass, *ps.at, *(ps.to or ()), *((ps.radius,) if ps.radius else ()))]
        out += values
        checks += [("mass", None)] + [("finite", None)] * (len(values) - 1)
        if ps.link in extents:
            out.append(values[1])
            checks.append(("within", extents[ps.link]))
    f = ca.Function("sweep", [x, sym.inputs], [ca.vertcat(*out)], ["x", "p"], ["y"])
    return SweepGraph(f, int(R.shape[0]), int(R.shape[1]), len(cons), tuple(checks))


def _check_values(problem: Problem, keys: tuple[str, ...], X: np.ndarray, source: str) -> None:
    """Every key a parameter of the problem, every value physical where the template defines it."""
    for i, key in enumerate(keys):
        if key not in problem.parameter_names:
            raise ProblemError(source, key, NO_VALUE, f"unknown parameter{did_you_mean(key, problem.parameter_names)}; "
                                                      f"known: {', '.join(problem.parameter_names)}")
        if key in problem.template.names:
            bad = np.flatnonzero(~problem.template.spec(key).physical(X[i]))
            if bad.size:
                problem.check_value(key, float(X[i, bad[0]]), source)


def _passed(checks: tuple, V: np.ndarray) -> np.ndarray:
    """Per point (rows of V, one column per check): whether every check passes."""
    ok = np.ones(V.shape[0], bool)
    for (kind, limit), v in zip(checks, V.T):
        if kind == "finite":
            ok &= np.isfinite(v)
        elif kind == "mass":
            ok &= v >= 0
        elif kind == "physical":
            ok &= limit.physical(v)
        else:
            ok &= (v >= 0) & (v <= limit)
    return ok


def _refuse_first_failing(problem: Problem, keys: tuple[str, ...], X: np.ndarray, k: int, failing: np.ndarray,
                          source: str) -> None:
    """The point checker on the points the batch found failing, in order: the first it refuses is the
    sweep's error (it has the last word: the batch only finds the candidates)."""
    check = problem.point_checker(tuple(keys), k)
    for j in np.flatnonzero(failing):
        try:
            check(dict(zip(keys, map(float, X[:, j]))))
        except LegError as err:
            raise ProblemError(source, ", ".join(f"{n}={float(v):g}" for n, v in zip(keys, X[:, j])), NO_VALUE, str(err)) from None


@dataclass(frozen=True)
class Sweep:
    """At each point: the worst σ_max over the scenarios, whether every constraint holds in every
    scenario it is imposed in (``legopt.problem.state.holds``), and the first that does not ("" where
    all hold)."""

    sigma: np.ndarray
    feasible: np.ndarray
    violated: list[str]


def sweep_points(problem: Problem, keys: tuple[str, ...], X: np.ndarray, *, source: str = "sweep",
                 constraints: bool = True) -> Sweep:
    """The sweep at each column of X, the values of ``keys`` (user units); ``source`` names where it was
    asked for, in error messages.  ``constraints`` False leaves them unjudged (all feasible)."""
    keys, X = tuple(keys), np.atleast_2d(np.asarray(X, float))
    _check_values(problem, keys, X, source)
    if problem.needs_numbers(keys):
        return _numeric_points(problem, keys, X, source, constraints)
    N = X.shape[1]
    worst, ok, why = np.zeros(N), np.ones(N, bool), [""] * N
    for k in range(len(problem.scenarios)):
        g = sweep_graph(problem, keys, k)
        Y = rows_of(g.f, np.ascontiguousarray(X.T), graph_inputs(problem, k))
        mc, nc = g.m * g.c, 2 * g.constraints
        failing = ~_passed(g.checks, Y[:, mc + nc:])
        if failing.any():
            _refuse_first_failing(problem, keys, X, k, failing, source)
        R = Y[:, :mc].reshape(N, g.c, g.m).transpose(0, 2, 1)           # vec is column-major
        worst = np.maximum(worst, shock.sigma_maxes(R))
        if constraints and g.constraints:
            _judge(problem, keys, X, k, Y[:, mc:mc + nc], ok, why)
    return Sweep(worst, ok, why)


def _judge(problem: Problem, keys: tuple[str, ...], X: np.ndarray, k: int, G: np.ndarray, ok: np.ndarray,
           why: list[str]) -> None:
    """Scenario k's constraints at each point not yet found infeasible (G: each constraint's left minus
    right side and its right side): ``ok`` and ``why`` updated with the first that fails.  A side
    that is not a finite number is judged by the scenario's own state, which names the constraint
    whose expression fails there."""
    cons = [c for c in problem.constraints if k in problem.constraint_scenarios(c)]
    gv, rhs = G[:, 0::2], G[:, 1::2]
    for j in np.flatnonzero(ok & ~np.isfinite(G).all(axis=1)):
        problem.state(dict(zip(keys, map(float, X[:, j]))), k).constraint_values()     # raises where an expression fails
    excess = np.where([c.equality for c in cons], np.abs(gv), gv)
    bad = ~holds(excess, rhs)
    for j in np.flatnonzero(ok & bad.any(axis=1)):
        ok[j], why[j] = False, problem.constraint_label(cons[int(np.argmax(bad[j]))], k)


def _numeric_points(problem: Problem, keys: tuple[str, ...], X: np.ndarray, source: str, constraints: bool) -> Sweep:
    """The sweep point by point on the numeric path, for keys the leg must be built with as numbers."""
    N = X.shape[1]
    worst, ok, why = np.zeros(N), np.ones(N, bool), [""] * N
    for k in range(len(problem.scenarios)):
        check = problem.point_checker(keys, k)
        for j in range(N):
            try:
                check(dict(zip(keys, map(float, X[:, j]))))
            except LegError as err:
                raise ProblemError(source, ", ".join(f"{n}={float(v):g}" for n, v in zip(keys, X[:, j])), NO_VALUE, str(err)) from None
    for k in range(len(problem.scenarios)):
        imposed = any(k in problem.constraint_scenarios(c) for c in problem.constraints)
        for j in range(N):
            state = problem.state(dict(zip(keys, map(float, X[:, j]))), k)
            worst[j] = max(worst[j], shock.sigma_max(np.asarray(shock.transmission(state.leg), float)))
            if constraints and imposed and ok[j]:
                bad = next((c for c in state.constraint_values() if not c.satisfied), None)
                if bad is not None:
                    ok[j], why[j] = False, bad.label
    return Sweep(worst, ok, why)


def path_sweep(problem: Problem, keys: tuple[str, ...], X: np.ndarray, *, source: str = "sweep") -> np.ndarray:
    """The worst-case σ_max over the scenarios at each column of X, the values of ``keys`` (user
    units) along a path; one batch call per scenario."""
    return sweep_points(problem, keys, X, source=source, constraints=False).sigma


def sweep(problem: Problem, key: str, values: np.ndarray, *, source: str = "sweep") -> np.ndarray:
    """The worst-case σ_max over the problem's scenarios at each value of ``key`` (user units);
    ``source`` names where the sweep was asked for, in error messages."""
    return path_sweep(problem, (key,), np.asarray(values, float)[None, :], source=source)


def constraints_hold(problem: Problem, keys: tuple[str, ...], X: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Per column of X (the values of ``keys``, user units): whether every constraint of the problem
    holds in every scenario it is imposed in (``legopt.problem.state.holds``), and the first one that
    does not ("" where all hold)."""
    s = sweep_points(problem, keys, X)
    return s.feasible, s.violated

"""How a problem is solved: where the starts come from, what is run from each (Gauss–Newton on R = 0
where a zero is generic, then IPOPT with restarts, then, where none of those points is accepted, IPOPT
on the bound over sampled directions from the best verified one), whether the starts run in forked
workers, and which start's point is reported with which status.  'solved' rests on the independent
verification and the first-order certificate, never on IPOPT's word alone.
"""
from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from legopt.errors import ProblemError
from legopt.problem.problem import Problem
from legopt.solving import coalesced
from legopt.solving import pool
from legopt.solving.certificate import Certificate, certify
from legopt.solving.nlp import Start, Transcription, run_start, transcribe
from legopt.solving.seeding import MAX_SEED, seeded_points
from legopt.solving.sensitivity import sensitivities
from legopt.solving.solution import Solution, Verification, verify
from legopt.solving.zero import zero_possible, zero_start

RESTARTS = 2             # IPOPT runs after the first from a start whose point is not yet accepted
START_METHODS = ("seeded", "uniform")
# fork the starts only when they would take this long serially: forking, and the collector's
# freeze, cost more than a quick problem's whole solve
FORK_WORTH_S = 0.2
ESTIMATE_TRIES = 3        # evaluations timed for start_estimate: the fastest counts
# an IPOPT start costs about this many evaluations of the Lagrangian's Hessian and the constraints'
# Jacobian: the ratio measured over the bundled problems spans 20 to 55 (IPOPT's own per-iteration
# work is in it), and this one number only has to tell a quick problem from a slow one
CALLS_PER_START = 40


@dataclass(frozen=True)
class Attempt:
    """One starting point's outcome: its runs (the first, then restarts from where the previous
    one stopped), the verification and the certificate of the last."""

    runs: tuple[Start, ...]
    verification: Verification
    certificate: Certificate

    @property
    def start(self) -> Start:
        return self.runs[-1]

    @property
    def accepted(self) -> bool:
        """Verified feasible on the independent route and certified first-order stationary."""
        return self.verification.feasible and self.certificate.certified

    @property
    def restarts(self) -> int:
        """IPOPT runs on the minors after the first."""
        return max(0, sum(r.solver == "IPOPT" for r in self.runs) - 1)


def attempt(tr: Transcription, z0: np.ndarray, index: int, cancelled: Callable[[], bool],
            zero_first: bool = True, directions: Callable[[], coalesced.DirectionNLP] | None = None) -> Attempt:
    """First, where zeros are generic (``zero.zero_possible``), Gauss–Newton from z0 on R = 0, kept
    when its point is verified feasible at σ_max ≈ 0.  Otherwise IPOPT from z0; while the point it
    returns is not verified feasible and certified, up to ``RESTARTS`` more runs from that point,
    each with its own t_s.  A fresh t_s restores the bound's precision near σ = 0, where the first
    t_s (scaled to the start) leaves t too coarse, and a fresh barrier moves IPOPT off plateaus
    where it stalled.  Where none of those runs is accepted, ``directions`` (the direction NLP, built
    on first use) continues from the least σ_max among their verified feasible points, or from z0
    where none is and z0 is (``coalesced.continue_from``)."""
    if zero_first and zero_possible(tr):
        if cancelled():
            raise KeyboardInterrupt
        run = zero_start(tr, z0, index)
        if run is not None:
            values = run.values(tr)
            att = Attempt((run,), verify(tr.problem, values), certify(tr, values))
            if att.accepted:
                return att
    runs: list[Start] = []
    z = z0
    best: Attempt | None = None                 # the least σ_max among the verified feasible points
    for _ in range(1 + RESTARTS):
        if cancelled():
            raise KeyboardInterrupt
        run = run_start(tr, z, index)
        runs.append(run)
        values = run.values(tr)
        att = Attempt(tuple(runs), verify(tr.problem, values), certify(tr, values))
        if att.accepted:
            return att
        if att.verification.feasible and (best is None or att.verification.sigma_max < best.verification.sigma_max):
            best = att
        z = np.clip(run.w[: tr.n_free], 0.0, 1.0)
    if directions is None:
        return att
    if best is not None:
        origin, after = np.clip(best.start.w[: tr.n_free], 0.0, 1.0), f"IPOPT on the minors said {best.start.ipopt_status}"
    else:                   # no point of IPOPT's holds the constraints: from the start, where it does
        origin = np.clip(z0, 0.0, 1.0)
        if not verify(tr.problem, tr.values_of(origin)).feasible:
            return att
        after = f"IPOPT on the minors said {att.start.ipopt_status} at points that break a constraint; from the start"
    if cancelled():
        raise KeyboardInterrupt
    run = coalesced.continue_from(directions(), origin, index, after=after, cancelled=cancelled)
    values = run.values(tr)
    return Attempt((*runs, run), verify(tr.problem, values), certify(tr, values))


def start_points(tr: Transcription, starts: int, seed: int, method: str = "seeded") -> list[np.ndarray]:
    """The problem's own start first, then ``starts − 1`` more: "seeded", the best separated points
    of a low-discrepancy sample screened in one batch (``seeding.py``); "uniform", seeded uniform
    draws in the box."""
    if method not in START_METHODS:
        raise ValueError(f"start method {method!r}; expected one of {', '.join(START_METHODS)}")
    first = tr.z_of({p.name: p.init for p in tr.problem.free})
    if starts <= 1:
        return [first]
    if method == "seeded":
        return [first] + seeded_points(tr.problem, starts - 1, seed, exclude=first)
    rng = np.random.default_rng(seed)
    return [first] + [rng.uniform(0.0, 1.0, tr.n_free) for _ in range(starts - 1)]


def start_estimate(tr: Transcription, z0: np.ndarray) -> float:
    """An IPOPT start's wall time, guessed before running one: CALLS_PER_START times one evaluation
    of the Lagrangian's Hessian and the constraints' Jacobian at z0, the fastest of ESTIMATE_TRIES
    (one evaluation descheduled by a busy machine took several times as long, and forked a 10 ms
    problem)."""
    w = np.concatenate([z0, [1.0]])
    t_s = tr.t_scale(z0)
    hess, jac = tr.solver.get_function("nlp_hess_l"), tr.solver.get_function("nlp_jac_g")
    p, lam = tr.parameters(t_s), np.ones(len(tr.rows))
    best = np.inf
    for _ in range(ESTIMATE_TRIES):
        t0 = time.perf_counter()
        hess(w, p, 1.0, lam)
        jac(w, p)
        best = min(best, time.perf_counter() - t0)
    return CALLS_PER_START * best


def worth_forking(tr: Transcription, points: list[np.ndarray], workers: int) -> bool:
    """Fork every start to workers, decided before any runs (so that all of them run in parallel),
    when they would take FORK_WORTH_S or more serially by ``start_estimate``."""
    return (workers > 1 and len(points) > 1 and pool.can_fork()
            and start_estimate(tr, points[0]) * len(points) >= FORK_WORTH_S)


def run_attempts(tr: Transcription, points: list[np.ndarray], workers: int, cancelled: Callable[[], bool],
                 progress: Callable[[int, int, bool], None] | None, zero_first: bool,
                 directions: Callable[[], coalesced.DirectionNLP] | None = None) -> list[Attempt]:
    """An attempt from each point: in turn, or in forked workers that inherit the built solver (the
    same attempts either way; a worker builds the direction NLP itself if it needs it)."""
    total = len(points)
    if worth_forking(tr, points, workers):
        arrived: list[bool] = []

        def done(_: int, att: Attempt) -> None:
            arrived.append(att.accepted)
            if progress is not None:
                progress(len(arrived), total, att.accepted)
        never = lambda: False            # a worker is stopped by the parent, which asks ``cancelled``
        return pool.forked_map(lambda i: attempt(tr, points[i], i, never, zero_first, directions), total, workers,
                               cancelled=cancelled, done=done)
    out = []
    for i, z0 in enumerate(points):
        out.append(attempt(tr, z0, i, cancelled, zero_first, directions))
        if progress is not None:
            progress(i + 1, total, out[-1].accepted)
    return out


def choose(attempts: list[Attempt]) -> tuple[int, str]:
    """The attempt to report and the status: the least σ_max among the accepted ('solved'); else the
    least σ_max among the feasible, then among the rest, 'infeasible' when IPOPT declared every
    start infeasible and each returned point does violate a constraint, otherwise 'failed'."""
    ok = [a.accepted for a in attempts]
    if any(ok):
        return min((i for i in range(len(attempts)) if ok[i]), key=lambda i: attempts[i].verification.sigma_max), "solved"
    i = min(range(len(attempts)), key=lambda i: (not attempts[i].verification.feasible, attempts[i].verification.sigma_max))
    # IPOPT's word alone is not enough: with no constraint violated at its point the claim is a
    # solver failure (seen at degenerate starts), not a property of the problem
    infeasible = all(a.start.ipopt_status == "Infeasible_Problem_Detected" and not a.verification.feasible
                     for a in attempts)
    return i, "infeasible" if infeasible else "failed"


def solve(problem: Problem, *, starts: int = 1, seed: int = 0, ipopt: dict | None = None,
          transcription: Transcription | None = None, cancelled: Callable[[], bool] | None = None,
          progress: Callable[[int, int, bool], None] | None = None, workers: int = 1,
          start_method: str = "seeded", zero_first: bool = True, directions: bool = True) -> Solution:
    """Solve from ``starts`` starting points (the problem's own first, the rest from
    ``start_points``: by default the best of a low-discrepancy sample) and keep the best accepted
    one (``choose``).  'solved' means verified feasible on the independent route and certified
    first-order stationary (``legopt.solving.certificate``), whatever IPOPT's status, which is
    reported beside it.  ``workers`` > 1 runs the starts in that many forked processes (where the
    platform forks and the starts are slow enough to gain; the result is the same as a serial
    solve's).  ``zero_first`` False skips the Gauss–Newton search for R = 0
    (``legopt.solving.zero``) and runs IPOPT from every start.  ``directions`` False leaves out the
    continuation on the bound over sampled directions (``legopt.solving.coalesced``) where IPOPT on
    the minors ends uncertified.  ``cancelled`` is asked before every
    IPOPT run; when it says so the solve stops with ``KeyboardInterrupt``.
    ``progress(done, total, accepted)`` is called after each start."""
    if starts < 1:
        raise ValueError(f"solve: starts must be at least 1, not {starts}")
    if workers < 1:
        raise ValueError(f"solve: workers must be at least 1, not {workers}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed <= MAX_SEED:
        raise ProblemError("solve", "seed", seed, f"must be a whole number from 0 to {MAX_SEED}", argument="seed")
    t0 = time.perf_counter()
    tr = transcription or transcribe(problem, ipopt=ipopt)
    build = time.perf_counter() - t0
    points = start_points(tr, starts, seed, start_method)
    continuation = functools.cache(functools.partial(coalesced.build, tr, ipopt=ipopt)) if directions else None
    attempts = run_attempts(tr, points, min(workers, starts), cancelled or (lambda: False), progress, zero_first,
                            continuation)
    i, status = choose(attempts)
    best = attempts[i]
    values = best.start.values(tr)
    sens = tuple(sensitivities(tr, values)) if status == "solved" and not best.certificate.global_zero else ()
    return Solution(problem=problem, status=status, best=best.start, starts=tuple(a.start for a in attempts),
                    converged=tuple(a.accepted for a in attempts), restarts=tuple(a.restarts for a in attempts),
                    values=values, verification=best.verification, certificate=best.certificate,
                    build_seconds=build, sensitivities=sens)

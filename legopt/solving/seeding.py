"""Starting points for multi-start: the best of a large low-discrepancy sample, evaluated in one batch.

The sample is Roberts' R_n sequence (the generalised golden ratio; a Kronecker sequence with low
discrepancy in any dimension) shifted by a seeded random offset, in the NLP's unit box z ∈ [0, 1]ⁿ.
One SX function of z (and of the problem's numbers: one per structure) gives every scenario's R and
every constraint row; it runs through the batch kernel (``kernel.py``) on the whole sample, or through
CasADi's mapped function while that kernel is still compiling (``legopt.solving.compiling``).  Points are ranked feasible first by their worst σ_max,
the rest by their largest violation, and picked greedily so that no two starts lie closer than
``SEPARATION`` (in z, scaled by √n): the best point of each basin rather than many points of one.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from legopt.core import shock
from legopt.problem.problem import Problem
from legopt.problem.state import HOLDS_TOL
from legopt.problem.structure import numbers, structure, symbolic
from legopt.solving import builds
from legopt.solving.evaluate import rows_of
from legopt.solving.nlp import row_groups, scenario_rows

MAX_SEED = 2**63 - 1    # seeds are whole numbers from 0 (numpy's generators take no negative ones)
SAMPLE = 2048           # points evaluated per seeding: one batch call, cheap beside one IPOPT start
SEPARATION = 0.1        # the least distance between two starts, × √n in the unit box
MAX_SCENARIOS = 32      # beyond this the screening function is not built: uniform draws instead


def sample(n: int, count: int, seed: int) -> np.ndarray:
    """``count`` points of the R_n sequence in [0, 1]ⁿ, shifted by a random offset from ``seed``."""
    phi = 2.0
    for _ in range(60):                        # the unique positive root of x^(n+1) = x + 1
        phi = (1.0 + phi) ** (1.0 / (n + 1))
    alpha = (1.0 / phi) ** np.arange(1, n + 1)
    shift = np.random.default_rng(seed).uniform(size=n)
    return (shift + np.outer(np.arange(1, count + 1), alpha)) % 1.0


def screening_function(problem: Problem) -> tuple[ca.Function, tuple[int, int], int, np.ndarray, np.ndarray]:
    """(z, p) → [vec R of every scenario; every constraint row of every scenario] as one SX function
    of the unit-box point z and the problem's numbers p (``screening_inputs``), with R's size m, the
    scenario count, and the rows' lower and upper limits; built once per structure."""
    st = structure(problem)
    return builds.once("screening", st, lambda: _screening_function(problem), lambda: st.digest)


def screening_inputs(problem: Problem) -> np.ndarray:
    """The p of ``screening_function``: the shared numbers, then every scenario's values in turn."""
    nums = numbers(problem)
    return np.concatenate([nums.shared, nums.scenarios.ravel()])


def _screening_function(problem: Problem):
    sym = symbolic(problem)
    twin = sym.problem
    K, n_s = len(problem.scenarios), sym.scenario.numel()
    n = len(problem.free)
    z, tau, ts = ca.SX.sym("z", n), ca.SX.sym("tau"), ca.SX.sym("t_s")
    S = ca.SX.sym("S", n_s * K)                    # scenario k's values: entries k·n_s … (k+1)·n_s − 1
    groups = row_groups(twin)
    Rs, rows, lo, hi = [], [], [], []
    for k in range(K):
        g, sizes, R = scenario_rows(twin, groups, z, tau, ts, {}, k)
        g, R = (ca.substitute(e, sym.scenario, S[k * n_s:(k + 1) * n_s]) for e in (g, R))
        Rs.append(ca.vec(R))
        off = 0
        for grp, size in zip(groups, sizes):
            if grp.kind != "bound" and k in grp.scenarios:
                rows.append(g[off:off + size])
                lo += [grp.lbg] * size
                hi += [grp.ubg] * size
            off += size
    out = ca.vertcat(*Rs, *rows)
    out = ca.substitute(out, ca.vertcat(tau, ts), ca.DM([1.0, 1.0]))      # constraint rows do not use them
    return (ca.Function("screen", [z, ca.vertcat(sym.shared, S)], [out]), (int(R.shape[0]), int(R.shape[1])), K,
            np.array(lo, float), np.array(hi, float))


def screen(problem: Problem, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each row of Z (unit-box points): the worst σ_max over the scenarios (inf where R is not
    finite) and the largest violation of a row of g, each relative to max(1, |its limit|) as
    ``legopt.problem.state.holds`` measures it (0 where every row holds).  A problem's constraint is
    the NLP's row lhs − rhs ≤ 0 here, whose limit is 0: a screen of starting points, not a verdict."""
    f, (m, c), K, lo, hi = screening_function(problem)
    # one thread: a study's workers call this side by side; a kernel still compiling is not waited for
    Y = rows_of(f, Z, screening_inputs(problem), threads=1, wait=False)
    N = Z.shape[0]
    R = Y[:, : K * m * c].reshape(N, K, c, m).transpose(0, 1, 3, 2)      # vec is column-major
    ok = np.isfinite(R).all(axis=(1, 2, 3))          # numpy's SVD refuses a stack with one NaN in it
    worst = np.full(N, np.inf)
    if ok.any():
        worst[ok] = shock.singular_values(R[ok].reshape(-1, m, c))[:, 0].reshape(-1, K).max(axis=1)
    g = Y[:, K * m * c:]
    scale = np.maximum(1.0, np.abs(np.where(np.isfinite(lo), lo, np.where(np.isfinite(hi), hi, 0.0))))
    viol = np.maximum(np.nan_to_num(lo - g, nan=np.inf, posinf=np.inf, neginf=0.0),
                      np.nan_to_num(g - hi, nan=np.inf, posinf=np.inf, neginf=0.0)) / scale
    viol = viol.max(axis=1) if g.shape[1] else np.zeros(N)
    viol = np.where(viol > HOLDS_TOL, viol, 0.0)
    return worst, viol


def seeded_points(problem: Problem, count: int, seed: int, *, exclude: np.ndarray | None = None,
                  size: int = SAMPLE) -> list[np.ndarray]:
    """``count`` starting points: the best of ``size`` sample points by (violation, σ_max), each at
    least SEPARATION·√n from the others and from ``exclude`` (the problem's own start)."""
    n = len(problem.free)
    if count <= 0:
        return []
    if len(problem.scenarios) > MAX_SCENARIOS:
        rng = np.random.default_rng(seed)
        return [rng.uniform(0.0, 1.0, n) for _ in range(count)]
    Z = sample(n, max(size, 4 * count), seed)
    worst, viol = screen(problem, Z)
    order = np.lexsort((worst, viol))
    d_min = SEPARATION * np.sqrt(n)
    chosen: list[np.ndarray] = [] if exclude is None else [np.asarray(exclude, float)]
    picked: list[np.ndarray] = []
    for i in order:
        if all(np.linalg.norm(Z[i] - c) >= d_min for c in chosen):
            chosen.append(Z[i])
            picked.append(Z[i])
            if len(picked) == count:
                break
    for i in order:                           # too few far apart: fill up with the next best
        if len(picked) == count:
            break
        if not any(np.array_equal(Z[i], p) for p in picked):
            picked.append(Z[i])
    return picked

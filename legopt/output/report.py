"""The design report: one model of sections, tables and figures, rendered as Markdown and as a
self-contained HTML file (figures embedded).  Every number comes from the ``Solution`` and from
``verify`` on the independent route; nothing here solves or evaluates R by the recursion.
"""
from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from legopt.solve.evaluate import path_sweep
from legopt.solve.solution import Solution, Verification, verify

FIGURES = {"shock": "fig-shock-vs-angle.png", "leg": "fig-leg.png",
           "sv": "fig-singular-values.png", "solver": "fig-solver.png"}


def fmt(x: float) -> str:
    """The one number format of reports (6 significant digits, exponent when small or large)."""
    return f"{x:.6g}"


def fmt_sigma(x: float) -> str:
    return f"{x:.6e}"


@dataclass
class Table:
    header: list[str]
    rows: list[list[str]]


@dataclass
class Figure:
    file: str
    caption: str


@dataclass
class Section:
    title: str
    blocks: list = field(default_factory=list)   # str (a paragraph) | Table | Figure


@dataclass
class Report:
    title: str
    sections: list[Section]


# -- the model ----------------------------------------------------------------------------------------

def _scenario_label(problem, k: int) -> str:
    s = problem.scenarios[k]
    return ", ".join(f"{n} = {fmt(v)} {problem.unit(n)}".rstrip() for n, v in s.items()) or "the landing"


def sweep_key(problem) -> str:
    """The angle a report plots σ_max against: a scenario angle if there is one, else the template's."""
    for n in problem.scenario_names():
        if problem.unit(n) == "deg":
            return n
    return problem.template.angle


def sweep_range(problem, key: str, values: dict[str, float]) -> np.ndarray:
    spec = problem.template.spec(key)
    pts = [float(values.get(key, problem.values.get(key, spec.default)))]
    pts += [s[key] for s in problem.scenarios if key in s]
    pts += [v for f in problem.free if f.name == key for v in (f.low, f.high)]
    lo, hi = min(pts) - 20.0, max(pts) + 20.0
    if spec.low is not None:
        lo = max(lo, spec.low + 1.0)
    if spec.high is not None:
        hi = min(hi, spec.high - 1.0)
    return np.linspace(lo, hi, 161)


def path(problem, key: str, xs: np.ndarray) -> tuple[tuple[str, ...], np.ndarray, list[str]]:
    """The sweep's path: ``key`` over xs and, when the scenarios vary other parameters with it, those
    interpolated (and extrapolated) linearly through the scenarios ordered by ``key``."""
    rows = sorted((s for s in problem.scenarios if key in s), key=lambda s: s[key])
    others = [n for n in problem.scenario_names() if n != key and all(n in s for s in rows)] if len(rows) > 1 else []
    X = [xs]
    for n in others:
        kx, ky = np.array([s[key] for s in rows]), np.array([s[n] for s in rows])
        y = np.interp(xs, kx, ky)
        lo, hi = xs < kx[0], xs > kx[-1]
        y[lo] = ky[0] + (xs[lo] - kx[0]) * (ky[1] - ky[0]) / (kx[1] - kx[0])
        y[hi] = ky[-1] + (xs[hi] - kx[-1]) * (ky[-1] - ky[-2]) / (kx[-1] - kx[-2])
        X.append(y)
    return (key, *others), np.vstack(X), others


def draw_figures(sol: Solution, base: Verification, folder: Path) -> dict[str, str]:
    """Write the report's figures into ``folder``; returns their captions by file name."""
    from legopt.output import figures
    p = sol.problem
    start = {f.name: f.init for f in p.free}
    captions = {}
    key = sweep_key(p)
    xs = sweep_range(p, key, sol.values)
    keys, X, along = path(p, key, xs)
    base_curve = path_sweep(p, keys, X)
    opt_curve = path_sweep(p.with_values(sol.values), keys, X)
    free = next(((f.low, f.high) for f in p.free if f.name == key), None)
    figures.shock_vs_angle(folder / FIGURES["shock"], xs, base_curve, opt_curve,
                           xlabel=f"{key} [{p.unit(key)}]", scenario_values=[s[key] for s in p.scenarios if key in s],
                           free_range=free, optimum_at=sol.values.get(key),
                           title=f"{p.name}: worst-case shock against {key}")
    captions[FIGURES["shock"]] = (f"Worst-case σ_max over the scenarios against {key}, baseline and optimum"
                                  + (" (the scenario range shaded)" if p.scenario_names() else "")
                                  + (f"; {', '.join(along)} follow{'s' if len(along) == 1 else ''} the scenarios, "
                                     "interpolated linearly between them" if along else "") + ".")
    worst = int(np.argmax(sol.verification.sigma))
    leg = p.leg(p.environment(sol.values, worst))
    baseline_leg = p.leg(p.environment(start, worst))
    figures.leg_drawing(folder / FIGURES["leg"], leg, baseline=baseline_leg,
                        title=f"{p.name}: the optimum at impact ({_scenario_label(p, worst)}), to scale")
    captions[FIGURES["leg"]] = ("The optimum at impact in its worst scenario, to scale, over the baseline (grey): "
                                "joints, centres of mass, P, Q, and each link's centre of percussion about its joint "
                                "(an impulse through it passes nothing through that joint).")
    labels = [_scenario_label(p, k) for k in range(len(p.scenarios))]
    figures.singular_value_bars(folder / FIGURES["sv"], labels,
                                [np.linalg.svd(R, compute_uv=False) for R in base.R],
                                [np.linalg.svd(R, compute_uv=False) for R in sol.verification.R])
    captions[FIGURES["sv"]] = "Every singular value of R per scenario, baseline and optimum (log scale)."
    figures.solver_history(folder / FIGURES["solver"], sol.best.history)
    captions[FIGURES["solver"]] = "IPOPT's objective t (a bound on σ_max²) and its constraint violation per iteration."
    return captions


def build(sol: Solution, base: Verification, captions: dict[str, str]) -> Report:
    p, v, j = sol.problem, sol.verification, sol.as_json()
    start = {f.name: f.init for f in p.free}
    env0, env1 = p.environment(start, 0), p.environment(sol.values, 0)
    free = {f.name: f for f in p.free}
    exprs = {n for n, _ in p.expressions}
    scen = set(p.scenario_names())

    summary = (f"{p.description} Template `{p.template.name}`; {len(p.free)} free parameters, "
               f"{len(p.scenarios)} landing scenario{'s' if len(p.scenarios) > 1 else ''}, "
               f"{len(p.constraints)} constraint{'s' if len(p.constraints) != 1 else ''}. The objective is the worst "
               f"case over the scenarios of σ_max, the largest singular value of R "
               f"({'its in-plane 2×2 block' if j['planar'] else 'the full 3×3 R'}), v_Q = R v_P.")
    verdict = (f"**Status: {sol.status}.** Worst-case shock {fmt_sigma(base.sigma_max)} at the baseline, "
               f"{fmt_sigma(v.sigma_max)} at the optimum"
               + (f" ({fmt(100 * (1 - v.sigma_max / base.sigma_max))} % less)." if base.sigma_max > 0 else "."))

    rows = []
    for n in p.parameter_names + tuple(sorted(p.derived)):
        if n not in env1:
            continue
        a, b = float(env0[n]), float(env1[n])
        role = (f"free in [{fmt(free[n].low)}, {fmt(free[n].high)}]" if n in free else
                "scenario" if n in scen else "expression" if n in exprs else "derived" if n in p.derived else "fixed")
        change = "" if a == b else f"{b - a:+.6g}" + (f" ({100 * (b - a) / a:+.3g} %)" if a != 0 else "")
        rows.append([n, p.unit(n), fmt(a), fmt(b), change, role])
    params = Table(["parameter", "unit", "baseline", "optimum", "change", "role"], rows)

    shock = Table(["scenario", "baseline σ_max", "optimum σ_max"],
                  [[_scenario_label(p, k), fmt_sigma(base.sigma[k]), fmt_sigma(v.sigma[k])] for k in range(len(p.scenarios))]
                  + [["worst case", fmt_sigma(base.sigma_max), fmt_sigma(v.sigma_max)]])
    verification = Table(["check", "value"], [
        ["σ_max, independent joint-space route + numpy SVD", fmt_sigma(v.sigma_max)],
        ["solver bound √t", fmt_sigma(j["solver_bound"])],
        ["t − σ_max² (gap to the solver's bound)", f"{sol.bound_gap:.2e}"],
        ["recursion vs joint-space route, max |ΔR|", f"{v.route_gap:.2e}"],
        ["IPOPT return status", sol.best.ipopt_status],
        ["IPOPT iterations", str(sol.best.iterations)],
        ["solve wall time", f"{sol.best.seconds * 1000:.1f} ms (NLP built in {sol.build_seconds * 1000:.1f} ms)"],
        ["starts converged", f"{j['starts']['converged']} of {j['starts']['requested']}"],
    ])
    cons_rows = []
    bcons = {c.label: c for c in base.constraints}
    for c in v.constraints:
        state = "active" if c.active else ("satisfied" if c.satisfied else "VIOLATED")
        b = bcons.get(c.label)
        cons_rows.append([c.label, fmt(b.lhs) if b else "", fmt(c.lhs), ("= " if c.equality else "≤ ") + fmt(c.rhs), state])
    for f in p.free:
        x = sol.values[f.name]
        state = "active (at a bound)" if f.name in v.at_bounds else "inside"
        cons_rows.append([f"{fmt(f.low)} ≤ {f.name} ≤ {fmt(f.high)}", fmt(f.init), fmt(x), f"[{fmt(f.low)}, {fmt(f.high)}]", state])
    constraints = Table(["constraint", "baseline", "optimum", "limit", "at the optimum"], cons_rows)

    figs = [Figure(name, captions[name]) for name in FIGURES.values() if name in captions]
    return Report(f"legopt design report: {p.name}", [
        Section("The problem", [summary, verdict]),
        Section("Baseline and optimum", [params]),
        Section("Worst-case shock", [shock]),
        Section("Verification", [verification]),
        Section("Constraints", [constraints]),
        Section("Figures", figs),
        Section("Provenance", [f"Problem file `{p.source}`, solved by legopt with IPOPT (CasADi). "
                               f"`params.yaml` beside this report reloads the optimum: "
                               f"`legopt evaluate {p.name} --params params.yaml`."]),
    ])


# -- rendering ----------------------------------------------------------------------------------------

def to_markdown(r: Report) -> str:
    out = [f"# {r.title}", ""]
    for s in r.sections:
        out += [f"## {s.title}", ""]
        for b in s.blocks:
            if isinstance(b, str):
                out += [b, ""]
            elif isinstance(b, Table):
                out.append("| " + " | ".join(b.header) + " |")
                out.append("|" + "|".join("---" for _ in b.header) + "|")
                out += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in b.rows]
                out.append("")
            elif isinstance(b, Figure):
                out += [f"![{b.caption}]({b.file})", "", f"*{b.caption}*", ""]
    return "\n".join(out)


_CSS = """body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;max-width:60rem;margin:2rem auto;padding:0 1rem;color:#222}
h1{font-size:1.5rem}h2{font-size:1.15rem;border-bottom:1px solid #ddd;padding-bottom:.2rem;margin-top:2rem}
table{border-collapse:collapse;margin:.5rem 0 1rem;font-size:.88rem}th,td{border:1px solid #ccc;padding:.25rem .5rem;text-align:left}
th{background:#f3f3f3}td{font-variant-numeric:tabular-nums}figure{margin:1rem 0}img{max-width:100%;border:1px solid #eee}
figcaption{font-size:.85rem;color:#555}code{background:#f5f5f5;padding:0 .2rem}"""


def _inline(text: str) -> str:
    t = html.escape(text)
    parts = t.split("**")
    t = "".join(f"<strong>{p}</strong>" if i % 2 else p for i, p in enumerate(parts))
    parts = t.split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


def to_html(r: Report, folder: Path) -> str:
    """Self-contained HTML: every figure read from ``folder`` and embedded as a data URI."""
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           f"<title>{html.escape(r.title)}</title><style>{_CSS}</style></head><body>", f"<h1>{html.escape(r.title)}</h1>"]
    for s in r.sections:
        out.append(f"<h2>{html.escape(s.title)}</h2>")
        for b in s.blocks:
            if isinstance(b, str):
                out.append(f"<p>{_inline(b)}</p>")
            elif isinstance(b, Table):
                out.append("<table><thead><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in b.header) + "</tr></thead><tbody>")
                out += ["<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in b.rows]
                out.append("</tbody></table>")
            elif isinstance(b, Figure):
                data = base64.b64encode((folder / b.file).read_bytes()).decode("ascii")
                out.append(f'<figure><img alt="{html.escape(b.caption)}" src="data:image/png;base64,{data}">'
                           f"<figcaption>{html.escape(b.caption)}</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out)


def write_report(sol: Solution, folder: Path) -> None:
    """Figures, report.md and report.html into ``folder`` (a staging folder: see ``legopt.output.export``)."""
    base = verify(sol.problem, {f.name: f.init for f in sol.problem.free})
    captions = draw_figures(sol, base, folder)
    rep = build(sol, base, captions)
    (folder / "report.md").write_text(to_markdown(rep), encoding="utf-8")
    (folder / "report.html").write_text(to_html(rep, folder), encoding="utf-8")

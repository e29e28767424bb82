"""What building by structure, not values, buys: side by side with a previous revision, in one run.

    python scripts/benchmark_structure.py [--baseline REV] [--repeats 5] [--quick] [--json FILE]

Each figure is measured by this checkout's code and, with ``--baseline``, by that revision's code
(its files, ``git archive``d into a temporary folder) in the same run, the two alternating where
they are repeated:

1. kernels in the cache after `legopt solve knee-extension --starts 2 --set r2=…` at three values
   (fresh cache, separate processes);
2. studies, cold (an empty kernel cache) and warm (the same cache again): the bundled
   knee-extension-grid (200 two-start solves) and an A1-style study (12 two-start solves of the
   Unitree A1 redesign of docs/getting-started/your-robot.md, differing in the added-mass limit and
   seed), whole `legopt study` processes on every core;
3. the 11-point knee-extension Pareto front against its 11 solves plus one NLP build;
4. a 10,000-point sweep over a URDF leg's own knee angle (`legopt.sweep_grid`: σ_max and whether
   the constraints hold at each point), warm, and the two revisions' numbers compared;
5. what constant folding was worth to the kernel (this checkout only): µs per design of R's kernel
   with the numbers folded in as constants, with them as shared inputs (what legopt runs: the
   work that depends on them alone done once per call), and with them as per-row inputs (nothing
   hoisted), and the operations per design of each.

Every number printed is measured in this run; medians of ``--repeats``.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmark_study import compiles_done  # noqa: E402 (scripts/ is on sys.path when this runs)

REPO = Path(__file__).resolve().parent.parent

A1_URDF_LEG = {"urdf": "a1.urdf", "base": "base", "foot": "FL_foot", "stance": ["FR_foot", "RL_foot", "RR_foot"],
               "configuration": {"*_hip_joint": 0, "*_thigh_joint": 45, "*_calf_joint": -90}, "srdf": "a1-rotors.srdf",
               "parts": {"FL_calf": [{"point": {"mass": "added_mass", "at": ["added_at", 0]}}]}}
A1_DESIGN = {
    "description": "Unitree A1's front-left calf and gears (docs/getting-started/your-robot.md)",
    "leg": A1_URDF_LEG,
    "parameters": {"FL_calf_mass_scale": {"min": 1.0, "max": 1.5, "init": 1.0},
                   "FL_calf_joint_gear": {"min": 6, "max": 12, "init": 9.1},
                   "FL_thigh_joint_gear": {"min": 6, "max": 12, "init": 9.1},
                   "added_mass": {"min": 0, "max": 0.1, "init": 0.01, "unit": "kg"},
                   "added_at": {"min": 0, "max": 0.2, "init": 0.1, "unit": "m"}},
    "derived": {"added": "added_mass + (FL_calf_mass_scale - 1) * 0.226"},
    "constraints": ["added <= 0.04"],
    "scenarios": {"q_FL_thigh_joint": [35, 45, 55], "q_FL_calf_joint": [-70, -90, -110]}}
A1_SRDF = """<?xml version="1.0"?>
<robot name="a1">
  <rotor_params>
    <joint name="FL_hip_joint" mass="5e-5" gear_ratio="9.1"/>
    <joint name="FL_thigh_joint" mass="5e-5" gear_ratio="9.1"/>
    <joint name="FL_calf_joint" mass="5e-5" gear_ratio="9.1"/>
  </rotor_params>
</robot>
"""


def say(text: str = "") -> None:
    print(text, flush=True)


def table(title: str, header: list[str], rows: list[list]) -> None:
    say(f"\n## {title}\n")
    w = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(header)]
    say("  ".join(str(h).ljust(w[i]) for i, h in enumerate(header)))
    say("  ".join("-" * w[i] for i in range(len(header))))
    for r in rows:
        say("  ".join(str(c).ljust(w[i]) for i, c in enumerate(r)))


class Revision:
    """One revision's code: this checkout's, or a git revision's files in a temporary folder."""

    def __init__(self, label: str, tree: Path | None) -> None:
        self.label, self.tree = label, tree

    def env(self, cache: Path | None = None, **extra) -> dict:
        env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", **extra)
        if self.tree is not None:
            env["PYTHONPATH"] = str(self.tree)
        if cache is not None:
            env["LEGOPT_CACHE_DIR"] = str(cache)
        return env

    def cwd(self, work: Path) -> Path:
        return self.tree if self.tree is not None else work

    def python(self, code: str, work: Path, *args: str, cache: Path | None = None, timeout: float = 3600) -> dict:
        """Run ``code`` with this revision's legopt; it prints one JSON document last."""
        r = subprocess.run([sys.executable, "-c", code, *args], cwd=self.cwd(work), env=self.env(cache),
                           capture_output=True, text=True, timeout=timeout)
        if r.returncode != 0:
            raise SystemExit(f"{self.label}: failed:\n{r.stderr[-2000:]}")
        return json.loads(r.stdout.strip().splitlines()[-1])

    def legopt(self, args: list[str], work: Path, cache: Path) -> float:
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "legopt", *args], cwd=self.cwd(work), env=self.env(cache),
                           capture_output=True, text=True, timeout=7200)
        if r.returncode not in (0, 1):
            raise SystemExit(f"{self.label}: legopt {' '.join(args)} failed:\n{r.stderr[-2000:]}")
        return time.perf_counter() - t0


# -- 1. the issue's example ---------------------------------------------------------------------------

def kernels_left(revs: list[Revision], work: Path) -> dict:
    rows, out = [], {}
    for rev in revs:
        cache = Path(tempfile.mkdtemp(dir=work, prefix="cache-"))
        secs = [rev.legopt(["solve", "knee-extension", "--starts", "2", "--set", f"r2={v}"], work, cache) for v in ("0.16", "0.17", "0.18")]
        n = len(list((cache / "kernels").glob("*.so"))) if (cache / "kernels").is_dir() else 0
        out[rev.label] = {"kernels": n, "seconds": secs}
        rows.append([rev.label, str(n), " + ".join(f"{s:.2f}" for s in secs)])
    table("`legopt solve knee-extension --starts 2 --set r2=0.16`, then 0.17, 0.18 (fresh cache)",
          ["revision", "kernels in the cache", "wall s of the three"], rows)
    return out


# -- 2. studies cold and warm -------------------------------------------------------------------------

def a1_study(folder: Path, n: int) -> Path:
    import yaml
    (folder / "a1-rotors.srdf").write_text(A1_SRDF)
    (folder / "a1-design.yaml").write_text(yaml.safe_dump(A1_DESIGN, sort_keys=False))
    limits = [0.02, 0.03, 0.04, 0.05, 0.06, 0.08]
    study = {"description": f"{n} variations of the A1 redesign", "base": "a1-design.yaml", "starts": 2,
             "variables": {"limit": {"path": "constraints.0", "format": "added <= {}"}},
             "list": [{"limit": limits[i % len(limits)], "seed": i // len(limits)} for i in range(n)]}
    f = folder / "a1-study.yaml"
    f.write_text(yaml.safe_dump(study, sort_keys=False))
    return f


def studies(revs: list[Revision], work: Path, quick: bool, repeats: int) -> dict:
    cores = os.cpu_count() or 1
    grid = work / "grid.yaml"
    import yaml
    from legopt.study.spec import load_study
    full = load_study("knee-extension-grid")
    picked = full.tasks[:: 20] if quick else full.tasks
    grid.write_text(yaml.safe_dump({
        "base": "knee-extension", "starts": 2,
        "variables": {"budget": {"path": "constraints.0", "format": "m1 + 4 + dead_mass <= {}"},
                      "extension_max": {"path": "parameters.extension.max"}},
        "list": [dict(t.values) for t in picked]}, sort_keys=False))
    cases = [(f"knee-extension-grid ({len(picked)} tasks)", grid, len(picked)),
             (f"A1 redesign ({3 if quick else 12} tasks)", a1_study(work, 3 if quick else 12), 3 if quick else 12)]
    rows, out = [], {}
    for label, study, n in cases:
        runs = {rev.label: [] for rev in revs}
        for _ in range(repeats):                  # the revisions alternate; each pair on a cache of its own
            for rev in revs:
                cache = Path(tempfile.mkdtemp(dir=work, prefix="cache-"))
                cold = rev.legopt(["study", str(study), "--out", str(Path(tempfile.mkdtemp(dir=work))), "--workers", str(cores)], work, cache)
                compiles_done()                   # a compile the cold run handed aside outlives it: warm means built
                warm = rev.legopt(["study", str(study), "--out", str(Path(tempfile.mkdtemp(dir=work))), "--workers", str(cores)], work, cache)
                runs[rev.label].append((cold, warm, len(list((cache / "kernels").glob("*.so")))))
        for rev in revs:
            cold, warm = (float(np.median([r[i] for r in runs[rev.label]])) for i in (0, 1))
            kernels = runs[rev.label][0][2]
            out[f"{label} @ {rev.label}"] = {"cold_s": cold, "warm_s": warm, "kernels": kernels, "runs": runs[rev.label]}
            rows.append([label, rev.label, f"{cold:.2f}", f"{warm:.2f}", f"{cold / warm:.2f}", f"{n / cold:.2f}", f"{n / warm:.2f}", str(kernels)])
    table(f"Studies as whole `legopt study --workers {cores}` processes: cold (empty kernel cache) and warm (median of {repeats})",
          ["study", "revision", "cold s", "warm s", "cold / warm", "tasks/s cold", "tasks/s warm", "kernels compiled"], rows)
    return out


# -- 3. a Pareto front --------------------------------------------------------------------------------

PARETO = """
import json, sys, time, warnings
warnings.simplefilter("ignore")
import numpy as np
import legopt
from legopt.solving.nlp import transcribe
from legopt.solving.pareto import default_limits, with_limit
from legopt.solving.strategy import solve
p = legopt.load("knee-extension")
legopt.pareto(p, "extension", points=11)                     # warm-up: kernels, imports
t0 = time.perf_counter(); front = legopt.pareto(p, "extension", points=11); front_s = time.perf_counter() - t0
order = sorted(default_limits(p, "extension", 11), reverse=True)
problems, start = [], None
for eps in order:                                            # each point's own problem, from the front's own starts
    q = with_limit(p, "extension", "<=", float(eps), start)
    problems.append(q)
    pt = next(x for x in front.points if x.limit == float(eps))
    if pt.status == "solved":
        start = pt.solution.values
solve_s = 0.0
for q in problems:
    tr = transcribe(q)
    t0 = time.perf_counter(); solve(q, transcription=tr); solve_s += time.perf_counter() - t0
builds = []
for q in problems[:3]:                                       # one NLP build, from nothing
    if hasattr(legopt.solving, "builds"):
        legopt.solving.builds.clear()
    t0 = time.perf_counter(); transcribe(q); builds.append(time.perf_counter() - t0)
print(json.dumps({"front_s": front_s, "solves_s": solve_s, "build_s": float(np.median(builds)),
                  "sigma": [pt.sigma_max for pt in front.points], "status": [pt.status for pt in front.points]}))
"""


def pareto(revs: list[Revision], work: Path, repeats: int) -> dict:
    runs = {rev.label: [] for rev in revs}
    for _ in range(repeats):
        for rev in revs:
            runs[rev.label].append(rev.python("import legopt.solving\n" + PARETO, work))
    rows, out = [], {}
    for rev in revs:
        rs = runs[rev.label]
        f, s, b = (float(np.median([r[k] for r in rs])) for k in ("front_s", "solves_s", "build_s"))
        out[rev.label] = {"front_s": f, "solves_s": s, "build_s": b, "sigma": rs[0]["sigma"]}
        rows.append([rev.label, f"{f:.3f}", f"{s:.3f}", f"{b:.3f}", f"{f / (s + b):.2f}", f"{sum(x == 'solved' for x in rs[0]['status'])} of 11"])
    if len(revs) > 1:
        a, b_ = np.array(out[revs[0].label]["sigma"]), np.array(out[revs[1].label]["sigma"])
        out["sigma_rel_diff"] = float(np.max(np.abs(a - b_) / np.abs(b_)))
    table(f"The 11-point knee-extension front (`legopt.pareto(p, 'extension', points=11)`, median of {repeats})",
          ["revision", "front s", "its 11 solves s", "one NLP build s", "front / (solves + one build)", "solved"], rows)
    if "sigma_rel_diff" in out:
        say(f"\nσ*_max along the front, the two revisions: largest relative difference {out['sigma_rel_diff']:.1e}")
    return out


# -- 4. a URDF joint-angle sweep ---------------------------------------------------------------------

SWEEP = """
import json, sys, time, warnings
warnings.simplefilter("ignore")
import numpy as np
import legopt
name, key, lo, hi, n, out = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5]), sys.argv[6]
p = legopt.load(name)
xs = np.linspace(lo, hi, n)
t0 = time.perf_counter(); legopt.sweep_grid(p, {key: xs[:16]}); first = time.perf_counter() - t0    # builds, compiles or loads
ts = []
for _ in range(int(sys.argv[7])):
    t0 = time.perf_counter(); s, ok, why = legopt.sweep_grid(p, {key: xs}); ts.append(time.perf_counter() - t0)
np.savez(out, sigma=s, ok=ok, why=np.array(why))
print(json.dumps({"first_s": first, "sweep_s": float(np.median(ts)), "feasible": int(ok.sum())}))
"""


def urdf_sweep(revs: list[Revision], work: Path, repeats: int, quick: bool) -> dict:
    n = 500 if quick else 10_000
    cases = [("solo12-redesign", "q_FL_KFE", -130.0, -50.0), ("go1-coupled-knee", "q_FL_calf_joint", -120.0, -60.0)]
    rows, out = [], {}
    for name, key, lo, hi in cases:
        got = {}
        for rev in revs:
            f = work / f"sweep-{name}-{rev.label}.npz"
            reps = 1 if rev.label != revs[0].label else repeats      # the baseline's loop is slow: one run
            got[rev.label] = rev.python(SWEEP, work, name, key, str(lo), str(hi), str(n), str(f), str(reps)) | {"file": f}
        now = got[revs[0].label]
        row = [f"{name}: {key} over [{lo:g}, {hi:g}]", f"{now['first_s']:.2f}", f"{now['sweep_s']:.3f}", str(now["feasible"])]
        entry = {"now": {k: v for k, v in now.items() if k != "file"}}
        if len(revs) > 1:
            then = got[revs[1].label]
            a, b = np.load(now["file"]), np.load(then["file"])
            rel = float(np.max(np.abs(a["sigma"] - b["sigma"]) / np.abs(b["sigma"])))
            same = bool((a["ok"] == b["ok"]).all() and (a["why"] == b["why"]).all())
            row += [f"{then['sweep_s']:.2f}", f"{then['sweep_s'] / now['sweep_s']:.0f}×", f"{rel:.1e}", "yes" if same else "NO"]
            entry |= {"baseline": {k: v for k, v in then.items() if k != "file"}, "sigma_rel_diff": rel, "same_feasibility": same}
        rows.append(row)
        out[name] = entry
    header = ["sweep", "first call s (build or load)", f"{n} points s", "feasible points"]
    if len(revs) > 1:
        header += [f"{n} points s @{revs[1].label}", "speed-up", "σ rel. difference", "same feasibility and reasons"]
    table(f"A {n}-point sweep over a URDF leg's own joint angle (`legopt.sweep_grid`, warm; median of {repeats})", header, rows)
    return out


# -- 5. what constant folding was worth --------------------------------------------------------------

def folding(repeats: int, quick: bool) -> dict:
    import casadi as ca
    import legopt
    from legopt.solving import evaluate as ev
    from legopt.solving import kernel
    N = 2000 if quick else 10_000
    cases = [("fig3", None), ("quadruped-3d", None), ("solo12-stance", None), ("solo12-redesign", None), ("go1-coupled-knee", None)]
    rows, out = [], {}
    for name, _ in cases:
        p = legopt.load(name)
        key = p.template.angle
        names = (key,)
        spec = p.template.spec(key)
        mid = p.values.get(key, spec.default)
        X = np.linspace(mid - 10.0, mid + 10.0, N)[:, None]
        G = ev.shock_graph(p, names)
        P = ev.graph_inputs(p)
        folded = ev.shock_function(p, names)
        x, q = ca.SX.sym("x", 1), ca.SX.sym("q", P.size)
        per_row = ca.Function("R", [ca.vertcat(x, q)], [G(x, q)])          # the numbers as row inputs: nothing hoisted
        XP = np.hstack([X, np.tile(P, (N, 1))])
        kernels = {"folded": (kernel.compile_function(folded), lambda K: K(X, threads=1)),
                   "shared inputs (legopt)": (kernel.compile_function(G), lambda K: K(X, P, threads=1)),
                   "per-row inputs": (kernel.compile_function(per_row), lambda K: K(XP, threads=1))}
        res = {}
        for label, (K, call) in kernels.items():
            call(K)
            ts = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                call(K)
                ts.append(time.perf_counter() - t0)
            res[label] = (float(np.median(ts)) / N * 1e6, K.flops)
        ref = res["folded"][0]
        for label, (t, flops) in res.items():
            rows.append([f"{name} ({key})", label, f"{t:.4f}", f"{t / ref:.2f}", str(flops)])
        out[name] = {label: {"us_per_design": t, "flops": fl} for label, (t, fl) in res.items()}
    table(f"What constant folding was worth: R's kernel over {N} values of the template's angle, one thread (µs per design, median of {repeats})",
          ["leg", "the problem's numbers", "µs / design", "× folded", "operations / design"], rows)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", metavar="REV", help="also measure this git revision's code (its files in a temporary folder)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--study-repeats", type=int, default=2, help="cold and warm pairs of each study per revision")
    ap.add_argument("--quick", action="store_true", help="tiny sizes: a smoke run, not a measurement")
    ap.add_argument("--json", default="benchmark-structure.json")
    ap.add_argument("--only", help="comma-separated sections to run (kernels, studies, pareto, sweep, folding)")
    args = ap.parse_args()
    reps = 2 if args.quick else args.repeats
    work = Path(tempfile.mkdtemp(prefix="legopt-structure-bench-"))
    revs = [Revision("now", None)]
    tree = None
    if args.baseline:
        tree = Path(tempfile.mkdtemp(prefix="legopt-baseline-"))
        archive = subprocess.run(["git", "archive", "--format=tar", args.baseline], check=True, capture_output=True, cwd=REPO).stdout
        subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
        revs.append(Revision(args.baseline, tree))
    say(f"legopt: building by structure — {os.cpu_count()} CPUs; this checkout" + (f" against {args.baseline}" if tree else "")
        + f"; in {work}")
    only = set(args.only.split(",")) if args.only else {"kernels", "studies", "pareto", "sweep", "folding"}
    out: dict = {"baseline": args.baseline}
    try:
        if "kernels" in only:
            out["kernels_left"] = kernels_left(revs, work)
        if "pareto" in only:
            out["pareto"] = pareto(revs, work, max(1, reps // 2))
        if "sweep" in only:
            out["urdf_sweep"] = urdf_sweep(revs, work, reps, args.quick)
        if "studies" in only:
            out["studies"] = studies(revs, work, args.quick, args.study_repeats)
        if "folding" in only:
            out["folding"] = folding(reps, args.quick)
    finally:
        if tree is not None:
            shutil.rmtree(tree, ignore_errors=True)
    Path(args.json).write_text(json.dumps(out, indent=2, default=str) + "\n")
    say(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()

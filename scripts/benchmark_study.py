"""Study throughput, side by side in one run: the same tasks by a shell loop, cold and warm caches,
the local pool and a Dask cluster on 1 and 2 workers, and a long study's memory.

    python scripts/benchmark_study.py                  # 200 tasks of knee-extension-grid, long run 10,000
    python scripts/benchmark_study.py --long 1000 --long-task evaluate
    python scripts/benchmark_study.py --quick          # a smoke run, not a measurement

- serial shell loop: one `legopt solve FILE --starts K --seed S --json` process per task (on
  ``--shell-tasks`` of them), what a user without `legopt study` writes;
- `legopt study --workers 1` with an empty kernel cache (cold) and again with it full (warm);
- the local pool (`--workers 2`) and a Dask cluster started here from the command line
  (`dask scheduler`, then one `dask worker`, then a second; with their nannies, as `dask worker`
  starts them, and again with `--no-nanny`): throughput with 1 and 2 workers, and the CPU seconds
  the scheduler and the workers spent over each run;
- each route run ``--rounds`` times (interleaved where the route allows), medians printed;
- per-task overhead of each route against the task itself: the study's own seconds (its `--json`:
  from the first task handed out to the last result committed, imports and start-up excluded) ×
  workers / tasks − the mean task time the workers measured;
- a long run: ``--long`` sampled tasks of solo12-redesign (a URDF leg) with three free parameters
  (its two gears sampled, fixed per task; the lower leg's mass scale and the added mass and its
  place free), on the local pool, with the resident memory
  of the study's processes (the command and its workers) at task 100 and at the end.

Needs legopt[dask].  Every number printed is measured in this run; on a machine shared with other
work they are noisy (the script prints the load average beside them).
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from legopt.study.spec import load_study


def say(text: str) -> None:
    print(text, flush=True)


def problem_files(folder: Path, n: int) -> list[tuple[Path, int, int]]:
    full = load_study("knee-extension-grid")
    out = []
    for t in full.tasks[:: max(1, len(full.tasks) // n)][:n]:
        f = folder / f"task-{t.id}.yaml"
        f.write_text(yaml.safe_dump(dict(t.document)))
        out.append((f, t.starts, t.seed))
    return out


def timed(cmd: list[str], cwd: Path, env: dict | None = None) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=env)
    if r.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(cmd)} failed: {r.stderr}")
    return time.perf_counter() - t0


def scheduler_address(path: Path, scheduler: subprocess.Popen | None = None, timeout: float = 60.0) -> str:
    """The address in the file that ``dask scheduler --scheduler-file PATH`` writes, once the file
    parses: it appears before it is complete, and half a file is not JSON.  Waits up to ``timeout``
    seconds, and stops early if ``scheduler`` has exited."""
    deadline = time.monotonic() + timeout
    state = "not written"
    while True:
        try:
            return json.loads(path.read_text())["address"]
        except FileNotFoundError:
            pass
        except (json.JSONDecodeError, KeyError, TypeError) as err:      # written in part: wait for the rest
            state = f"not complete ({type(err).__name__}: {err})"
        if scheduler is not None and scheduler.poll() is not None:
            raise SystemExit(f"{path}: the dask scheduler exited with status {scheduler.returncode}; the file is {state}")
        if time.monotonic() > deadline:
            raise SystemExit(f"{path}: {state} after {timeout:g} s; the dask scheduler did not start")
        time.sleep(0.05)


def mean_task_seconds(folder: Path) -> float:
    with (folder / "results.csv").open(newline="") as f:
        secs = [float(r["seconds"]) for r in csv.DictReader(f)]
    return sum(secs) / len(secs)


def study_file(folder: Path, name: str, doc: dict) -> Path:
    f = folder / f"{name}.yaml"
    f.write_text(yaml.safe_dump(doc, sort_keys=False))
    return f


def grid_study(folder: Path, n: int) -> Path:
    full = load_study("knee-extension-grid")
    picked = full.tasks[:: max(1, len(full.tasks) // n)][:n]
    return study_file(folder, "grid", {
        "description": f"{n} tasks of knee-extension-grid", "base": "knee-extension", "starts": 2,
        "variables": {"budget": {"path": "constraints.0", "format": "m1 + 4 + dead_mass <= {}"},
                      "extension_max": {"path": "parameters.extension.max"}},
        "list": [dict(t.values) for t in picked]})


def long_study(folder: Path, n: int, task: str) -> Path:
    return study_file(folder, "long", {
        "description": f"{n} sampled variations of solo12-redesign, three free parameters", "base": "solo12-redesign",
        "task": task, "starts": 1, "sample": {"n": n, "seed": 0, "ranges": {"FL_HFE_gear": [5.0, 12.0], "FL_KFE_gear": [5.0, 12.0]}}})


def run_study(study: Path, out: str, work: Path, env: dict, *extra: str) -> dict:
    """``legopt study … --json`` as a process: its JSON, its wall time, and the tasks' mean seconds."""
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "legopt", "study", str(study), "--out", out, "--json", *extra],
                       cwd=work, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if r.returncode not in (0, 1):
        raise SystemExit(f"legopt study {study.name} {' '.join(extra)} failed: {r.stderr.strip()[-400:]}")
    got = json.loads(r.stdout)
    return got | {"wall": wall, "task_s": mean_task_seconds(work / out)}


def start(cmd: list[str], env: dict) -> subprocess.Popen:
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True, env=env)


def stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait()


def process_tree(pid: int) -> list:
    """A process and its descendants (psutil, which Dask brings); [] once it has ended."""
    import psutil
    try:
        root = psutil.Process(pid)
        return [root, *root.children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def resident_mb(pid: int) -> float:
    """Resident memory of a process and its descendants, MB."""
    import psutil
    procs = process_tree(pid)
    total = 0
    for p in procs:
        try:
            total += p.memory_info().rss
        except psutil.NoSuchProcess:
            pass
    return total / 2**20 if procs else float("nan")


def long_run(study: Path, work: Path, env: dict, workers: int, n: int) -> dict:
    """The long study on the local pool, its memory sampled as its computed.log grows."""
    log = work / "long" / "computed.log"
    t0 = time.perf_counter()
    p = subprocess.Popen([sys.executable, "-m", "legopt", "study", str(study), "--out", "long", "--workers", str(workers), "--json"],
                         cwd=work, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    at100 = at_end = float("nan")
    seen = 0
    while p.poll() is None:
        try:
            lines = log.read_bytes().count(b"\n")
        except FileNotFoundError:            # not yet written, or between a commit's two renames
            lines = seen
        if lines >= min(100, n) and at100 != at100:
            at100 = resident_mb(p.pid)
        if lines >= n and at_end != at_end:
            at_end = resident_mb(p.pid)
        seen = lines
        time.sleep(0.2)
    out, err = p.communicate()
    if p.returncode not in (0, 1):
        raise SystemExit(f"the long study failed: {err.strip()[-400:]}")
    got = json.loads(out)
    return got | {"wall": time.perf_counter() - t0, "rss_100": at100, "rss_end": at_end, "seen": seen,
                  "task_s": mean_task_seconds(work / "long")}


def loadavg() -> str:
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:4])


def compiles_done(timeout: float = 600.0) -> None:
    """Wait until no kernel compile handed aside (``legopt.solving.compiling``'s build process) runs."""
    import psutil
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not any(any("kernel.build(sys.stdin.read())" in part for part in (p.info["cmdline"] or ()))
                   for p in psutil.process_iter(["cmdline"])):
            return
        time.sleep(0.1)
    raise SystemExit(f"a kernel compile still ran after {timeout:g} s")


def cpu_seconds(pid: int) -> float:
    """User and system CPU seconds of a process and its descendants so far."""
    import psutil
    procs = process_tree(pid)
    total = 0.0
    for p in procs:
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except psutil.NoSuchProcess:
            pass
    return total if procs else float("nan")


def dask_routes(work: Path, env: dict, rounds: int, nanny: bool, measure) -> None:
    """A Dask cluster started here from the command line (`dask scheduler`, then one `dask worker`,
    then a second; with their nannies, as `dask worker` starts by default, or ``--no-nanny``): the
    study ``rounds`` times on 1 worker, then on 2, and the CPU seconds the scheduler and the worker
    processes (each worker's nanny with it) spent over each run."""
    tag = "" if nanny else ", no nannies"
    sched = work / f"scheduler{tag.replace(', ', '-').replace(' ', '-')}.json"
    procs = [start([sys.executable, "-m", "dask", "scheduler", "--scheduler-file", str(sched), "--host", "127.0.0.1",
                    "--port", "0", "--no-dashboard"], env)]
    try:
        address = scheduler_address(sched, procs[0])
        from distributed import Client
        for w in (1, 2):
            name = f"Dask, {w} worker{'s' if w > 1 else ''}{tag}"
            say(f"[Dask] legopt study --scheduler: {name}, {rounds} round{'s' if rounds > 1 else ''} …")
            procs.append(start([sys.executable, "-m", "dask", "worker", address, "--nthreads", "1", "--no-dashboard",
                                *(() if nanny else ("--no-nanny",))], env))
            with Client(address, timeout=60) as c:
                c.wait_for_workers(w, timeout=120)
            for k in range(rounds):
                before = [cpu_seconds(p.pid) for p in procs]
                measure(name, w, f"dask{w}{'n' if nanny else ''}-{k}", env, "--scheduler", address)
                spent = [cpu_seconds(p.pid) - b for p, b in zip(procs, before)]
                say(f"    CPU s over the run: scheduler {spent[0]:.2f}, workers {', '.join(f'{x:.2f}' for x in spent[1:])}")
    finally:
        stop(procs)


def median(xs: list[float]) -> float:
    import statistics
    return statistics.median(xs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", type=int, default=200)
    ap.add_argument("--shell-tasks", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=3, help="runs of each study route, interleaved; medians printed")
    ap.add_argument("--long", type=int, default=10_000, help="tasks of the long run (0: none)")
    ap.add_argument("--long-task", choices=("solve", "evaluate"), default="solve")
    ap.add_argument("--long-only", action="store_true", help="the long run alone")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    if args.quick:
        args.tasks, args.shell_tasks, args.long, args.rounds = 6, 2, 120, 1
    n, rounds = args.tasks, max(1, args.rounds)
    work = Path(tempfile.mkdtemp(prefix="legopt-study-bench-"))
    env = dict(os.environ, LEGOPT_CACHE_DIR=str(work / "kernel-cache"))      # the warm runs' cache
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    if args.long_only:
        return long_report(args, work, env)
    grid = grid_study(work, n)
    say(f"study throughput on {n} tasks of knee-extension-grid (each a 2-start solve), {os.cpu_count()} cores, "
        f"{rounds} round{'s' if rounds > 1 else ''} of each route; in {work}")
    say(f"load average (1, 5, 15 min; running/threads) at the start: {loadavg()}")
    runs: dict[str, tuple[list[dict], int]] = {}

    def measure(name: str, workers: int, out: str, run_env: dict, *extra: str) -> None:
        got = run_study(grid, out, work, run_env, *extra)
        runs.setdefault(name, ([], workers))[0].append(got)

    say(f"[1/4] serial shell loop of `legopt solve` on {args.shell_tasks} tasks …")
    full = load_study("knee-extension-grid")
    shell = full.tasks[:: max(1, len(full.tasks) // args.shell_tasks)][:args.shell_tasks]
    t0 = time.perf_counter()
    for t in shell:
        f = work / f"task-{t.id}.yaml"
        f.write_text(yaml.safe_dump(dict(t.document)))
        timed([sys.executable, "-m", "legopt", "solve", str(f), "--starts", str(t.starts), "--seed", str(t.seed), "--json"], work, env)
    shell_rate = len(shell) / (time.perf_counter() - t0)
    run_study(grid, "fill-cache", work, env, "--workers", "1")        # the warm runs' cache filled (not counted)
    compiles_done()
    for k in range(rounds):
        say(f"[2/4] round {k + 1}: legopt study --workers 1, empty kernel cache (cold) …")
        measure("local, 1 worker, cold cache", 1, f"cold{k}", dict(env, LEGOPT_CACHE_DIR=str(work / f"cold-cache-{k}")), "--workers", "1")
        say(f"[3/4] round {k + 1}: legopt study --workers 1, kernel cache full (warm), then --workers 2 (local pool) …")
        measure("local, 1 worker, warm cache", 1, f"warm{k}", env, "--workers", "1")
        measure("local pool, 2 workers", 2, f"pool{k}", env, "--workers", "2")
    for nanny in (True, False):
        dask_routes(work, env, rounds, nanny, measure)
    say(f"load average after the throughput runs: {loadavg()}")
    say("\n| route | study s | tasks/s | mean task ms | overhead ms/task | whole process s |")
    say("|---|---|---|---|---|---|")
    say(f"| serial shell loop (`legopt solve` per task, {len(shell)} tasks) | | {shell_rate:.2f} | | | |")
    med: dict[str, dict[str, float]] = {}
    for name, (rs, w) in runs.items():
        m = {"seconds": median([r["seconds"] for r in rs]), "task_s": median([r["task_s"] for r in rs]),
             "wall": median([r["wall"] for r in rs]), "computed": rs[0]["computed"],
             "over": median([r["seconds"] * w / r["computed"] - r["task_s"] for r in rs])}
        med[name] = m
        say(f"| {name} | {m['seconds']:.2f} | {m['computed'] / m['seconds']:.2f} | {1e3 * m['task_s']:.1f} | {1e3 * m['over']:.1f} | {m['wall']:.2f} |")
    say(f"\n(medians of {rounds} run{'s' if rounds > 1 else ''}; study s: from the first task handed out to the last "
        "result committed, the workers started and warm before it; whole process: the command from start to exit)")
    rate = {name: m["computed"] / m["seconds"] for name, m in med.items()}
    cold, warm = med["local, 1 worker, cold cache"], med["local, 1 worker, warm cache"]
    say(f"cold against warm cache (one worker): {cold['seconds'] / warm['seconds']:.2f}× the time")
    say(f"2 workers against 1: local pool {rate['local pool, 2 workers'] / rate['local, 1 worker, warm cache']:.2f}×, "
        f"Dask {rate['Dask, 2 workers'] / rate['Dask, 1 worker']:.2f}× "
        f"(without nannies {rate['Dask, 2 workers, no nannies'] / rate['Dask, 1 worker, no nannies']:.2f}×) "
        f"(whole processes, start-up and summary included: local pool "
        f"{warm['wall'] / med['local pool, 2 workers']['wall']:.2f}×, Dask {med['Dask, 1 worker']['wall'] / med['Dask, 2 workers']['wall']:.2f}×)")
    say(f"study against the shell loop (1 worker, warm): {rate['local, 1 worker, warm cache'] / shell_rate:.1f}×")
    if args.long:
        long_report(args, work, env)


def long_report(args, work: Path, env: dict) -> None:
    say(f"\n[long] {args.long} sampled {args.long_task} tasks of solo12-redesign (3 free parameters) on the local pool, 2 workers; "
        f"load average {loadavg()} …")
    r = long_run(long_study(work, args.long, args.long_task), work, env, 2, args.long)
    say(f"long run: {r['computed']} tasks in {r['seconds']:.1f} s: {r['computed'] / r['seconds']:.2f} tasks/s, "
        f"{r['computed'] / r['seconds'] / 2:.2f} per core (mean task {1e3 * r['task_s']:.1f} ms); "
        f"resident memory of the study's processes {r['rss_100']:.0f} MB at task 100, {r['rss_end']:.0f} MB at the end "
        f"({r['rss_end'] / r['rss_100']:.2f}×); {r['solved']} solved, {r['failed']} not")
    say(f"load average after the long run: {loadavg()}")

if __name__ == "__main__":
    main()

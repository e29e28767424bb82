"""Design studies: expansion, results that match single solves, locally and on a Dask cluster
started from the command line, resuming after SIGKILL, a Dask worker killed mid-study."""
import csv
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

import legopt
from legopt.errors import ProblemError
from legopt.study.spec import load_study

from conftest import processes, script

ENV = dict(os.environ, PYTHONUNBUFFERED="1")


def legopt_cli(*args, cwd, timeout=600):
    return subprocess.run([sys.executable, "-m", "legopt", *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)


def rows(folder: Path) -> dict[str, dict]:
    with (folder / "results.csv").open(newline="") as f:
        return {r["task"]: r for r in csv.DictReader(f)}


def test_the_bundled_study_expands_to_200_tasks_with_stable_identities():
    a, b = load_study("knee-extension-grid"), load_study("knee-extension-grid")
    assert len(a.tasks) == 200 and [t.id for t in a.tasks] == [t.id for t in b.tasks]
    assert len({t.id for t in a.tasks}) == 200
    assert len({t.problem_key() for t in a.tasks}) == 50            # seeds share a problem: one solver each
    t = next(t for t in a.tasks if t.values == {"budget": 6.8, "extension_max": 0.06, "seed": 2})
    assert t.document["constraints"] == ["m1 + 4 + dead_mass <= 6.8"]
    assert t.document["parameters"]["extension"]["max"] == 0.06 and t.seed == 2 and t.starts == 2


@pytest.mark.parametrize("text, said", [
    ("base: knee-extension\ngrid: {r2: []}\n", "non-empty list"),
    ("base: knee-extension\ngrid: {x: {path: nope.deeper, values: [1]}}\n", "no key 'nope'"),
    ("base: knee-extension\ngrid: {x: {path: constraints.5, values: [1]}}\n", "not an index"),
    ("base: knee-extension\nfrobnicate: 1\ngrid: {r2: [0.1]}\n", "unknown key of a study"),
    ("base: knee-extension\n", "at least one variation"),
    ("base: no-such-problem\ngrid: {r2: [0.1]}\n", "no bundled problem"),
    ("base: knee-extension\ngrid: {seed: [0.5]}\n", "whole number from 0"),
    ("base: knee-extension\nsample: {n: 3, ranges: {r2: [0.2, 0.1]}}\n", "low ≤ high"),
])
@pytest.mark.subprocess
def test_bad_study_files_are_one_line_exit_2(tmp_path, text, said):
    f = tmp_path / "s.yaml"
    f.write_text(text)
    r = legopt_cli("study", str(f), "--out", "o", cwd=tmp_path)
    assert r.returncode == 2, r.stdout
    assert said in r.stderr and r.stderr.count("\n") == 1
    assert not (tmp_path / "o" / "results.csv").exists()


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("study-local")
    r = legopt_cli("study", "knee-extension-grid", "--out", "res", "--workers", "2", cwd=d)
    assert r.returncode == 0, r.stderr
    return d, rows(d / "res"), r.stdout


@pytest.mark.slow
@pytest.mark.subprocess
def test_local_study_writes_every_task(local_run):
    d, table, out = local_run
    assert len(table) == 200 and all(r["status"] == "solved" for r in table.values())
    assert "200 tasks computed" in out and "best: sigma_max" in out
    assert len(list((d / "res" / "tasks").glob("*.yaml"))) == 200
    for name in ("summary.md", "fig-study-budget.png", "fig-study-extension_max.png", "study.json"):
        assert (d / "res" / name).is_file()
    assert len((d / "res" / "computed.log").read_text().splitlines()) == 200


@pytest.mark.slow
@pytest.mark.subprocess
def test_tasks_match_single_solves_of_their_variation(local_run, tmp_path, legopt_here):
    d, table, _ = local_run
    study = load_study("knee-extension-grid")
    for t in study.tasks[::37]:                          # six tasks across the grid
        f = tmp_path / f"{t.id}.yaml"
        f.write_text(yaml.safe_dump(dict(t.document)))
        r = legopt_here("solve", f, "--starts", t.starts, "--seed", t.seed, "--json")
        assert r.returncode == 0, r.stderr
        single = json.loads(r.stdout)
        row = table[t.id]
        assert abs(float(row["sigma_max"]) - single["sigma_max"]) <= 1e-9
        for name in single["free"]:
            assert abs(float(row[f"optimum.{name}"]) - single["parameters"][name]) <= 1e-9


@pytest.mark.slow
@pytest.mark.subprocess
def test_a_rerun_skips_what_is_done(local_run):
    d, table, _ = local_run
    r = legopt_cli("study", "knee-extension-grid", "--out", "res", cwd=d)
    assert r.returncode == 0 and "0 tasks computed" in r.stdout and "200 already done" in r.stdout
    assert rows(d / "res") == table


@pytest.mark.slow
@pytest.mark.subprocess
def test_sigkill_halfway_then_rerun_computes_each_task_once(tmp_path):
    """Counting: computed.log gets one line per task result committed to results.csv; after a
    SIGKILL and a rerun, there are 200 rows, 200 distinct tasks and 200 log lines."""
    p = subprocess.Popen([sys.executable, "-m", "legopt", "study", "knee-extension-grid", "--out", "res", "--workers", "2"],
                         cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True, env=ENV)
    log = tmp_path / "res" / "computed.log"
    deadline = time.time() + 120
    while time.time() < deadline and (not log.is_file() or len(log.read_text().splitlines()) < 80):
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    before = len(rows(tmp_path / "res"))
    assert 80 <= before < 200
    r = legopt_cli("study", "knee-extension-grid", "--out", "res", "--workers", "2", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert f"{before} already done" in r.stdout and f"{200 - before} tasks computed" in r.stdout
    table = rows(tmp_path / "res")
    lines = [json.loads(x)["task"] for x in log.read_text().splitlines()]
    assert len(table) == 200 and len(lines) == 200 and len(set(lines)) == 200


@pytest.mark.slow
@pytest.mark.subprocess
def test_failed_tasks_are_rows_not_a_dead_study(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("base: knee-extension\ngrid: {m1: [2, -1]}\n")
    r = legopt_cli("study", str(f), "--out", "o", "--workers", "1", cwd=tmp_path)
    assert r.returncode == 1
    table = rows(tmp_path / "o")
    assert sorted(x["status"] for x in table.values()) == ["error", "solved"]
    bad = next(x for x in table.values() if x["status"] == "error")
    assert "m1" in bad["reason"] and "NOT solved" in r.stdout


# -- a Dask cluster started from the command line ---------------------------------------------------

@pytest.fixture
def cluster(tmp_path):
    """`dask scheduler` and two `dask worker` processes on this machine; the second has no nanny, so
    killing it removes it for good."""
    sched_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--scheduler-file", str(sched_file), "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True, env=ENV)]
    address = script("benchmark_study").scheduler_address(sched_file, procs[0], timeout=60)   # once the file is whole
    for extra in ([], ["--no-nanny"]):
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nthreads", "1", "--no-dashboard", *extra],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True, env=ENV))
    from distributed import Client
    with Client(address, timeout=60) as c:
        c.wait_for_workers(2, timeout=60)
    yield address, procs
    script("benchmark_study").stop(procs)


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.dask
def test_dask_study_matches_the_local_one(cluster, local_run, tmp_path):
    address, _ = cluster
    r = legopt_cli("study", "knee-extension-grid", "--out", "res", "--scheduler", address, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    table, local = rows(tmp_path / "res"), local_run[1]
    assert set(table) == set(local)
    for k, row in table.items():
        assert abs(float(row["sigma_max"]) - float(local[k]["sigma_max"])) <= 1e-9
    workers = {row["worker"] for row in table.values()}
    assert len(workers) == 2                                      # both workers took tasks
    from distributed import Client
    with Client(address, timeout=60) as c:                        # the premise of run.heap_kept
        trims = sorted(str(v) for v in c.run(lambda: os.environ.get("MALLOC_TRIM_THRESHOLD_")).values())
    assert trims == ["65536", "None"]                             # the nanny's worker, the other


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.dask
def test_a_study_beside_a_dask_client_of_the_programs_own(cluster, monkeypatch):
    """A program that holds a Dask client of its own (a notebook's) runs a study on the cluster: the
    study waits for its results on its own client's event loop (``as_completed`` took the default
    client's, and each batch then waited for a timeout: 30 s for 200 tasks against 5 s)."""
    import distributed

    from legopt.study import run
    address, _ = cluster
    loops, real = [], distributed.as_completed

    def spy(futures, *args, **kwargs):
        futures = list(futures)
        loops.append((kwargs.get("loop"), futures[0].client.loop))
        return real(futures, *args, **kwargs)
    monkeypatch.setattr(distributed, "as_completed", spy)
    tasks = load_study("knee-extension-grid").tasks[:4]
    with distributed.Client(address, timeout=60) as mine, run.Cluster(address, tasks[0]) as study:
        assert distributed.default_client() is mine and study.client is not mine
        got = [r for batch in study.run(tasks) for r in batch]
    assert sorted(r["row"]["task"] for r in got) == sorted(t.id for t in tasks)
    assert loops and all(used is its_own for used, its_own in loops), loops


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.dask
def test_dask_study_survives_a_worker_killed_mid_study(cluster, tmp_path):
    address, procs = cluster
    p = subprocess.Popen([sys.executable, "-m", "legopt", "study", "knee-extension-grid", "--out", "res", "--scheduler", address],
                         cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    log = tmp_path / "res" / "computed.log"
    deadline = time.time() + 120
    while time.time() < deadline and (not log.is_file() or len(log.read_text().splitlines()) < 40):
        time.sleep(0.05)
    os.killpg(procs[2].pid, signal.SIGKILL)                       # the worker without a nanny: gone for good
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    table = rows(tmp_path / "res")
    assert len(table) == 200 and all(r["status"] == "solved" for r in table.values())


@pytest.mark.slow
@pytest.mark.subprocess
def test_ctrl_c_mid_study_says_what_was_kept(tmp_path):
    p = subprocess.Popen([sys.executable, "-m", "legopt", "study", "knee-extension-grid", "--out", "res", "--workers", "2"],
                         cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=ENV)
    log = tmp_path / "res" / "computed.log"
    deadline = time.time() + 120
    while time.time() < deadline and (not log.is_file() or len(log.read_text().splitlines()) < 20):
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    err = p.communicate(timeout=120)[1]
    assert p.returncode == 130
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "tasks are in" in lines[0] and "rerun to resume" in lines[0], err
    assert 20 <= len(rows(tmp_path / "res")) < 200


# -- execution: batches, one warm pool, workers that keep what they built ---------------------------

def test_batches_are_sized_from_measured_durations():
    """One task a batch until a duration is known, then about TARGET_BATCH_S of them, never more
    than the remaining tasks shared over the batches in flight; every task taken once, in order."""
    from legopt.study import run
    plan = run.Batches(range(1000), workers=2, target=0.25)
    first = plan.take()
    assert first == [0] and plan.size() == 1                      # nothing measured yet
    plan.done([{"row": {"seconds": 0.01}}])                       # 10 ms a task → 25 a batch
    assert plan.size() == 25
    taken = list(first)
    while plan:
        batch = plan.take()
        taken += batch
        plan.done([{"row": {"seconds": 0.01}} for _ in batch])
    assert taken == list(range(1000))
    assert plan.sizes[1:4] == [25, 25, 25]
    # the tail: 999 - 25k left over 4 batches in flight → shares of ceil(left / 4), down to 1
    tail = plan.sizes[-6:]
    assert tail == sorted(tail, reverse=True) and tail[-1] == 1 and max(tail) < 25
    slow = run.Batches(range(10), workers=2)
    slow.take()
    slow.done([{"row": {"seconds": 3.0}}])                        # a task longer than the target: one at a time
    assert slow.size() == 1


@pytest.mark.slow
@pytest.mark.subprocess
def test_the_local_pool_starts_once_and_its_workers_keep_what_they_built():
    """24 tasks of knee-extension-grid (numbers only differ) on two spawned workers: both were up
    and had built the study's NLP before the first task was handed out (``Local``'s entry), two
    processes ran them all (the pool started once), none built another NLP or compiled a kernel
    twice (its caches kept across batches), batches grew past one task, and every task came back
    once."""
    from legopt.study import run
    tasks = load_study("knee-extension-grid").tasks[:24]
    plan = run.Batches(tasks, workers=2, target=2.0)          # a busy machine's solves take ~0.1-0.5 s
    with run.Local(2, tasks[0]) as local:
        warmed = {w["worker"]: w["builds"] for w in local.warmed}
        assert len(warmed) == 2 and all(b.get("nlp") == 1 for b in warmed.values()), local.warmed
        results = [r for batch in local.run(tasks, plan) for r in batch]
    assert sorted(r["row"]["task"] for r in results) == sorted(t.id for t in tasks)
    assert all(r["row"]["status"] == "solved" for r in results)
    workers = {r["row"]["worker"] for r in results}
    assert workers == set(warmed)
    for w in workers:
        last = [r["builds"] for r in results if r["row"]["worker"] == w][-1]
        assert last.get("nlp") == 1, last
        assert last.get("compile", 0) <= 1, last
    assert max(plan.sizes) > 1 and sum(plan.sizes) == 24


@pytest.mark.slow
@pytest.mark.subprocess
def test_a_worker_killed_while_the_pool_starts_is_worker_lost_not_a_hang():
    """One of two pool processes SIGKILLed while the pool starts (importing, building the first
    task's NLP): entering ``Local`` raises ``WorkerLost`` instead of waiting for a warm-up that will
    never come (the no-op jobs that start the pool may both have gone to the other process)."""
    import threading

    from legopt.errors import WorkerLost
    from legopt.study import run
    task = load_study("knee-extension-grid").tasks[0]
    said: list[BaseException | None] = []

    def enter():
        try:
            with run.Local(2, task):
                said.append(None)
        except BaseException as err:               # noqa: BLE001 — what entering raised, for the test
            said.append(err)
    t = threading.Thread(target=enter, daemon=True)
    t.start()
    deadline = time.time() + 60
    kids: list[int] = []
    while time.time() < deadline and len(kids) < 2 and not said:
        kids = [pid for pid, (_, parent, _) in processes().items() if parent == os.getpid() and "spawn_main" in _cmdline(pid)]
        time.sleep(0.01)
    assert len(kids) == 2 and not said, (kids, said)
    os.kill(kids[1], signal.SIGKILL)
    t.join(120)
    assert not t.is_alive(), "entering the pool still waited 120 s after one of its processes was killed"
    assert len(said) == 1 and isinstance(said[0], WorkerLost), said


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def test_a_batch_keeps_its_heap_where_the_worker_fixes_the_trim_threshold(monkeypatch):
    """Dask's nanny fixes ``MALLOC_TRIM_THRESHOLD_``, which turns glibc's threshold adjustment off:
    a batch runs with the thresholds glibc would reach, and the worker's own are put back after it,
    with its free memory trimmed; without the variable nothing is touched."""
    from legopt.study import run
    calls = []

    class Libc:
        def mallopt(self, param, value):
            calls.append(("mallopt", param, value))
            return 1

        def malloc_trim(self, pad):
            calls.append(("malloc_trim", pad))
            return 1
    monkeypatch.setattr(run, "_glibc", Libc)
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    with run.heap_kept():
        pass
    assert calls == []
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")
    with run.heap_kept():
        assert calls == [("mallopt", -3, 32 << 20), ("mallopt", -1, 64 << 20)]
    assert calls[2:] == [("mallopt", -3, 128 * 1024), ("mallopt", -1, 65536), ("malloc_trim", 0)]


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_a_batch_under_a_fixed_trim_threshold_runs_on_the_real_allocator_to_the_same_numbers():
    """A worker whose environment fixes glibc's trim threshold (as Dask's nanny does) runs a batch
    through the real mallopt and malloc_trim (in a process of its own: the thresholds it leaves fixed
    would slow every later test here) to the σ_max and optimum this process finds."""
    from legopt.study import run
    assert run._glibc() is not None
    task = load_study("knee-extension-grid").tasks[0]
    here = run.run_batch([task])[0]["row"]
    code = ("import json, sys; from legopt.study import run; from legopt.study.spec import load_study; "
            "r = run.run_batch([load_study('knee-extension-grid').tasks[0]])[0]['row']; "
            "print(json.dumps({k: v for k, v in r.items() if k == 'status' or k == 'sigma_max' or k.startswith('optimum.')}))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       env=dict(ENV, MALLOC_TRIM_THRESHOLD_="65536"))
    assert r.returncode == 0, r.stderr
    there = json.loads(r.stdout.strip().splitlines()[-1])
    assert there["status"] == here["status"] == "solved"
    for k, v in there.items():
        if k != "status":
            assert v == pytest.approx(here[k], rel=1e-9, abs=1e-12), k


def test_a_batch_is_committed_at_once_each_task_once(tmp_path):
    """A batch of results (as a worker hands it back) goes to disk in two commits, its params and
    then the table with the log; a task that comes back again keeps one row."""
    from legopt.study.results import Results
    study = load_study("knee-extension-grid")
    t = study.tasks

    def result(task, sigma=0.5):
        return {"row": {"task": task.id, **task.values, "status": "solved", "sigma_max": sigma, "optimum.m1": 1.0,
                        "iterations": 3, "seconds": 0.1, "worker": "w:1"}, "params": f"task: {task.id}\n"}
    with Results(tmp_path, study) as res:
        res.add(*(result(x) for x in (t[3], t[1], t[0])))
        res.add(result(t[1], sigma=0.25), result(t[2]))
    table = tmp_path / "results.csv"
    got = rows_in_order(table)
    assert [r["task"] for r in got] == [t[0].id, t[1].id, t[2].id, t[3].id]          # the study's order
    assert float(next(r for r in got if r["task"] == t[1].id)["sigma_max"]) == 0.25
    assert sorted(p.stem for p in (tmp_path / "tasks").glob("*.yaml")) == sorted(x.id for x in t[:4])
    assert len((tmp_path / "computed.log").read_text().splitlines()) == 5           # computations, not rows


def test_the_table_is_what_a_whole_rewrite_gives_commit_after_commit(tmp_path, monkeypatch):
    """results.csv re-encodes only a commit's own rows: after every commit (rows out of order, a task
    again with a new σ, a new optimum column, a NaN, the rows that had a column again without it) the
    file is, byte for byte, the table written whole from every row so far; a commit that fails leaves
    nothing of its rows for the next."""
    import math
    import random

    from legopt.study import results as results_mod
    from legopt.study.results import Results
    study = load_study("knee-extension-grid")
    rng = random.Random(5)
    by_id = {t.id: t for t in study.tasks}

    def result(task, k):
        row = {"task": task.id, **task.values, "status": "solved", "sigma_max": rng.random(), "optimum.m1": rng.random(),
               "iterations": k, "seconds": 0.1, "worker": "w:1"}
        if k >= 6 and k % 3 == 0:                                 # a column that comes later
            row["optimum.m2"] = math.nan if k % 2 else rng.random()
        return {"row": row, "params": None}

    def whole(rows):
        optimum = sorted({c for r in rows.values() for c in r if c.startswith("optimum.")})
        columns = ["task", *(v.name for v in study.variables), "status", "sigma_max", *optimum,
                   "iterations", "seconds", "worker", "reason"]
        out = io.StringIO()
        w = csv.DictWriter(out, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        order = [t.id for t in study.tasks]
        for task in sorted(rows, key=order.index):
            w.writerow({c: ("" if isinstance(v, float) and math.isnan(v) else v) for c, v in rows[task].items()})
        return out.getvalue()
    rows = {}
    with Results(tmp_path, study) as res:
        for k in range(14):
            if k < 13:
                batch = [result(t, k) for t in rng.sample(study.tasks[:30], 4)]
            else:                                                 # the rows with optimum.m2 again, without it
                batch = [result(by_id[task], 1) for task, r in rows.items() if "optimum.m2" in r]
                assert batch
            res.add(*batch)
            rows |= {r["row"]["task"]: r["row"] for r in batch}
            assert (tmp_path / "results.csv").read_text(encoding="utf-8") == whole(rows), k

        def full(*args, **kwargs):
            raise ProblemError(str(tmp_path), "results.csv", "(test)", "cannot be written: no space left")
        monkeypatch.setattr(results_mod, "commit_files", full)
        with pytest.raises(ProblemError):
            res.add(result(study.tasks[40], 6))                   # optimum.m2 again, in a commit that fails
        monkeypatch.undo()
        last = result(study.tasks[41], 1)
        res.add(last)
        rows[last["row"]["task"]] = last["row"]
        assert (tmp_path / "results.csv").read_text(encoding="utf-8") == whole(rows)


def rows_in_order(table: Path) -> list[dict]:
    with table.open(newline="") as f:
        return list(csv.DictReader(f))

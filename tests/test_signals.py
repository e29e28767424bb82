"""Crash and signal injection over ``study`` and ``export``, and the one signal policy.

- A SIGKILL at every step of every commit of a run (each rename in the folder and the commit
  point): afterwards the folder is old or new, a study's results.csv and computed.log agree row for
  row, no process of the killed run is alive 5 s later, and the rerun computes each task once.
- A SIGINT at every step of an export's commit: the commit is finished, exit 130, and the one line
  says the folder was written; before the commit: the old set and "nothing was exported".
- SIGINT/SIGTERM at any moment of a study or an export, a worker killed, the parent killed alone,
  an interrupt some library swallowed: 130/143 (or 1 for a lost worker) with one true line.
"""
import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import legopt
from conftest import processes
from legopt.output.files import exclusive

pytestmark = pytest.mark.subprocess

PY = sys.executable
ENV = dict(os.environ, PYTHONUNBUFFERED="1")

INJECT = textwrap.dedent("""
    import os, signal, sys
    mode, k, out = sys.argv[1], int(sys.argv[2]), os.path.abspath(sys.argv[3])
    real_replace, real_unlink, count = os.replace, os.unlink, [0]
    def inside(p):
        return os.path.abspath(str(p)).startswith(out + os.sep)
    def step():                      # the k-th step of the run's commits: SIGKILL or SIGINT this process
        count[0] += 1
        if mode == "count":
            with open(out + ".steps", "a") as f:
                f.write("step\\n")
        elif count[0] == k:
            os.kill(os.getpid(), signal.SIGKILL if mode == "kill" else signal.SIGINT)
    def replace(a, b, *args, **kw):  # a rename inside the folder
        if inside(a):
            step()
        return real_replace(a, b, *args, **kw)
    real_link = os.link
    def link(a, b, *args, **kw):     # an old file kept by a second link inside the folder
        if inside(a):
            step()
        return real_link(a, b, *args, **kw)
    def unlink(p, *args, **kw):      # removing a journal: a commit point
        if os.path.basename(str(p)) == ".legopt-commit.json" and inside(p):
            step()
        return real_unlink(p, *args, **kw)
    os.replace, os.link, os.unlink = replace, link, unlink
    from legopt.cli import main
    sys.exit(main(sys.argv[4:]))
""")


def handling(p: subprocess.Popen, seconds: float = 10.0) -> None:
    """Wait until ``p`` catches SIGTERM (its SigCgt mask in /proc): legopt's first line has run.
    Before it, in the interpreter's own start-up (about 0.1 s here, mostly site's .pth files), a
    signal has Python's default effect, which no code of legopt can change; from it on, the promise
    holds (the early handler, then ``Interrupts``)."""
    deadline = time.time() + seconds
    while time.time() < deadline and p.poll() is None:
        try:
            status = Path(f"/proc/{p.pid}/status").read_text()
        except OSError:
            return
        mask = int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:")), 16)
        if mask >> (signal.SIGTERM - 1) & 1:
            return
        time.sleep(0.002)


def inject(mode: str, k: int, out: Path, *args, cwd: Path) -> subprocess.CompletedProcess:
    p = subprocess.Popen([PY, "-c", INJECT, mode, str(k), str(out), *args], cwd=cwd, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True, env=ENV)
    out_text, err = p.communicate(timeout=180)
    assert gone(p.pid) == [], "processes of the run are alive 5 s after it ended"
    return subprocess.CompletedProcess(args, p.returncode, out_text, err)


def steps(out: Path, *args, cwd: Path) -> int:
    """How many steps the run's commits take (counted by a run that is not interrupted)."""
    r = inject("count", 0, out, *args, cwd=cwd)
    assert r.returncode == 0, r.stderr
    return len(Path(f"{out}.steps").read_text().splitlines())


def alive(session: int) -> list[int]:
    """The processes of a session that are not zombies (a zombie has ended; its parent has not reaped it)."""
    return [pid for pid, (state, _, sid) in processes().items() if sid == session and state != "Z"]


def gone(session: int, seconds: float = 5.0) -> list[int]:
    """The processes of ``session`` still alive after ``seconds`` (none, when every worker noticed)."""
    deadline = time.time() + seconds
    while alive(session) and time.time() < deadline:
        time.sleep(0.1)
    return alive(session)


def table(folder: Path) -> list[str]:
    if not (folder / "results.csv").exists():
        return []
    with (folder / "results.csv").open(newline="") as f:
        return [r["task"] for r in csv.DictReader(f)]


def logged(folder: Path) -> list[str]:
    if not (folder / "computed.log").exists():
        return []
    return [json.loads(line)["task"] for line in (folder / "computed.log").read_text().splitlines()]


def assert_consistent(folder: Path) -> list[str]:
    """results.csv and computed.log agree row for row, each task once; study.json whole if there."""
    rows, log = table(folder), logged(folder)
    assert sorted(rows) == sorted(log) and len(set(rows)) == len(rows), (rows, log)
    if (folder / "study.json").exists():
        json.loads((folder / "study.json").read_text())
    for f in (folder / "tasks").glob("*.yaml") if (folder / "tasks").is_dir() else ():
        assert f.read_text().startswith("problem:"), f
    return rows


# -- SIGKILL at every step of a study's commits ------------------------------------------------------

EVALUATE = "base: knee-extension\ntask: evaluate\ngrid: {r2: [0.15, 0.17]}\n"
SOLVE = "base: knee-extension\nstarts: 1\ngrid: {extension_max: {path: parameters.extension.max, values: [0.05]}}\n"


@pytest.mark.slow
@pytest.mark.parametrize("text", [EVALUATE, SOLVE], ids=["evaluate", "solve"])
def test_sigkill_at_every_step_of_a_study_leaves_its_table_and_log_agreeing(text, tmp_path):
    (tmp_path / "s.yaml").write_text(text)
    study = legopt.load_study(tmp_path / "s.yaml")
    args = ("study", "s.yaml", "--workers", "1", "--out")
    n = steps(tmp_path / "count", *args, str(tmp_path / "count"), cwd=tmp_path)
    assert n >= 10
    for k in range(1, n + 1):
        d = tmp_path / f"k{k}"
        r = inject("kill", k, d, *args, str(d), cwd=tmp_path)
        assert r.returncode == -signal.SIGKILL, (k, r.returncode, r.stderr[-500:])
        with exclusive(d):                      # what the next run does first: finish or undo the commit
            pass
        before = assert_consistent(d)
        legopt.run_study(study, d, workers=1)   # the rerun: every task once, the kept ones not again
        after = assert_consistent(d)
        assert sorted(after) == sorted(t.id for t in study.tasks) and set(before) <= set(after), k
        assert [n for n in os.listdir(d) if n.startswith(".")] == [], k


# -- an export: SIGKILL and SIGINT at every step of its commit ------------------------------------------

ROBOT = ("export", "knee-extension")


def robot_args(d: Path) -> tuple[str, ...]:
    return (*ROBOT, "--urdf", str(d / "leg.urdf"), "--mjcf", str(d / "leg.xml"))


@pytest.fixture(scope="module")
def robot_sets(tmp_path_factory):
    """An old export (a1 = 0.21) and the texts a new one (the problem as it is) writes."""
    d = tmp_path_factory.mktemp("robot")
    old, new = d / "old", d / "new"
    for folder, extra in ((old, ("--set", "a1=0.21")), (new, ())):
        r = subprocess.run([PY, "-m", "legopt", *robot_args(folder), *extra], cwd=d, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
    texts = {f: {p.name: p.read_text() for p in f.iterdir()} for f in (old, new)}
    assert texts[old] != texts[new]
    return old, texts[old], texts[new]


def held(folder: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in folder.iterdir()}


@pytest.mark.slow
def test_sigkill_at_every_step_of_an_export_leaves_old_or_new(robot_sets, tmp_path):
    import shutil
    old, old_texts, new_texts = robot_sets
    n = 1 + 2 * 2 + 1                           # the journal, each old file kept, each new file in, the commit point
    outcomes = {}
    for k in range(1, n + 2):                   # and one past the end
        d = tmp_path / f"k{k}"
        shutil.copytree(old, d)
        r = inject("kill", k, d, *robot_args(d), cwd=tmp_path)
        assert r.returncode == (-signal.SIGKILL if k <= n else 0), (k, r.stderr[-500:])
        with exclusive(d):
            pass
        got = held(d)
        assert got in (old_texts, new_texts), (k, sorted(got))
        outcomes[k] = "old" if got == old_texts else "new"
    assert all(outcomes[k] == "old" for k in range(1, n)) and outcomes[n] == outcomes[n + 1] == "new", outcomes


@pytest.mark.slow
def test_sigint_at_every_step_of_an_exports_commit_finishes_it_and_says_so(robot_sets, tmp_path):
    import shutil
    old, _, new_texts = robot_sets
    for k in range(1, 1 + 2 * 2 + 1 + 1):
        d = tmp_path / f"k{k}"
        shutil.copytree(old, d)
        r = inject("sigint", k, d, *robot_args(d), cwd=tmp_path)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 130 and len(lines) == 1, (k, r.returncode, r.stderr)
        assert lines[0] == f"legopt: interrupted by SIGINT; {d}/ was written in full before it", lines
        assert held(d) == new_texts, k


STOP_IN_STAGING = textwrap.dedent("""
    import os, pathlib, signal, sys
    real = pathlib.Path.write_text
    def write_text(self, *a, **kw):              # Ctrl-C while the new files are written, before the commit
        if ".legopt-staging-" in str(self):
            os.kill(os.getpid(), signal.SIGINT)
        return real(self, *a, **kw)
    pathlib.Path.write_text = write_text
    from legopt.cli import main
    sys.exit(main(sys.argv[1:]))
""")


@pytest.mark.slow
def test_sigint_before_an_exports_commit_leaves_the_old_set_and_says_nothing_was_exported(robot_sets, tmp_path):
    import shutil
    old, old_texts, _ = robot_sets
    shutil.copytree(old, tmp_path / "o")
    r = subprocess.run([PY, "-c", STOP_IN_STAGING, *robot_args(tmp_path / "o")], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 130 and r.stderr.strip().splitlines() == ["legopt: interrupted by SIGINT; nothing was exported"], r.stderr
    assert held(tmp_path / "o") == old_texts


LATE = textwrap.dedent("""
    import os, signal, sys, time
    import legopt.cli as cli
    command, signame = sys.argv[1], sys.argv[2]
    real = cli.COMMANDS[command]
    def then_signal(args, interrupts):           # a signal after the work, while the command ends
        code = real(args, interrupts)
        os.kill(os.getpid(), getattr(signal, "SIG" + signame))
        time.sleep(1)
        return code
    cli.COMMANDS[command] = then_signal
    sys.exit(cli.main(sys.argv[3:]))
""")


@pytest.mark.slow
@pytest.mark.parametrize("signame, code", [("INT", 130), ("TERM", 143)])
def test_a_signal_after_an_export_has_written_says_it_was_written(signame, code, tmp_path):
    r = subprocess.run([PY, "-c", LATE, "export", signame, *robot_args(tmp_path / "o")], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == code, (r.returncode, r.stderr)
    assert r.stderr.strip().splitlines() == [f"legopt: interrupted by SIG{signame}; {tmp_path / 'o'}/ was written in full before it"]
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["leg.urdf", "leg.xml"]


@pytest.mark.slow
@pytest.mark.sim
@pytest.mark.parametrize("signame, code", [("INT", 130), ("TERM", 143)])
def test_a_signal_late_in_simulate_says_what_it_wrote(signame, code, tmp_path):
    """It exited -2 with no message: the signal landed after main had returned."""
    r = subprocess.run([PY, "-c", LATE, "simulate", signame, "simulate", "knee-extension", "--out", "o"], cwd=tmp_path,
                       capture_output=True, text=True)
    assert r.returncode == code, (r.returncode, r.stderr)
    assert r.stderr.strip().splitlines() == [f"legopt: interrupted by SIG{signame}; o/ was written in full before it"], r.stderr
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["fig-landing.png", "simulation.json"]


SWALLOWED = textwrap.dedent("""
    import os, signal, sys, time
    import legopt.solving.findings as findings
    real = findings.findings
    def swallowing(*a, **kw):                    # after the solve, a library that catches the interrupt and goes on
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
        except KeyboardInterrupt:
            pass
        return real(*a, **kw)
    findings.findings = swallowing
    from legopt.cli import main
    sys.exit(main(sys.argv[1:]))
""")


@pytest.mark.slow
def test_an_interrupt_a_library_swallowed_still_stops_the_export(tmp_path):
    r = subprocess.run([PY, "-m", "legopt", "solve", "ideal-leg", "--set", "m1=1.9", "--out", "o"], cwd=tmp_path,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    before = {p.name: p.read_bytes() for p in (tmp_path / "o").iterdir()}
    r = subprocess.run([PY, "-c", SWALLOWED, "solve", "ideal-leg", "--out", "o"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 130, (r.returncode, r.stderr)
    assert r.stderr.strip().splitlines()[-1] == "legopt: interrupted by SIGINT; nothing was exported", r.stderr
    assert "Traceback" not in r.stderr and "SOLVED" not in r.stdout
    assert {p.name: p.read_bytes() for p in (tmp_path / "o").iterdir()} == before


@pytest.mark.slow
@pytest.mark.parametrize("signame, code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_a_signal_at_any_moment_of_an_export_is_one_true_line(robot_sets, signame, code, tmp_path):
    import shutil
    old, old_texts, new_texts = robot_sets
    for i, delay in enumerate((0.05, 0.3, 0.6, 0.9, 1.2, 1.6, 2.2)):
        d = tmp_path / f"d{i}"
        shutil.copytree(old, d)
        p = subprocess.Popen([PY, "-m", "legopt", *robot_args(d)], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, start_new_session=True)
        handling(p)
        time.sleep(delay)
        p.send_signal(getattr(signal, signame))
        out, err = p.communicate(timeout=60)
        lines = err.strip().splitlines()
        if p.returncode == 0:                    # it had finished: the new set, and no word of a signal
            assert held(d) == new_texts and lines == [], (delay, err)
            continue
        assert p.returncode == code and len(lines) == 1 and "Traceback" not in err, (delay, p.returncode, err)
        if lines[0].endswith("nothing was exported"):
            assert held(d) == old_texts, delay
        else:
            assert lines[0].endswith(f"{d}/ was written in full before it") and held(d) == new_texts, (delay, lines)


# -- a study on two local workers: signals, a lost worker, a parent killed alone -------------------------

TWELVE = "base: knee-extension\nstarts: 1\ngrid: {extension_max: {path: parameters.extension.max, values: [0.04, 0.05, 0.06, 0.07]},\n" \
         "       budget: {path: constraints.0, format: 'm1 + 4 + dead_mass <= {}', values: [6.2, 6.4, 6.6]}}\n"


def start_study(tmp_path: Path, workers: int = 2) -> subprocess.Popen:
    (tmp_path / "s.yaml").write_text(TWELVE)
    return subprocess.Popen([PY, "-m", "legopt", "study", "s.yaml", "--out", "res", "--workers", str(workers)], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True, env=ENV)


def wait_for_rows(tmp_path: Path, n: int, p: subprocess.Popen) -> None:
    deadline = time.time() + 120
    while time.time() < deadline and len(logged(tmp_path / "res")) < n and p.poll() is None:
        time.sleep(0.05)
    assert len(logged(tmp_path / "res")) >= n, "the study did not get going"


def workers_of(pid: int) -> list[int]:
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
                cmd = Path(f"/proc/{d}/cmdline").read_bytes()
            except OSError:
                continue
            if int(fields[1]) == pid and b"spawn_main" in cmd:
                out.append(int(d))
    return out


def statuses(folder: Path) -> list[str]:
    with (folder / "results.csv").open(newline="") as f:
        return [f"{r['status']}: {r['reason']}" for r in csv.DictReader(f)]


@pytest.mark.slow
@pytest.mark.parametrize("signame, code, group, workers", [("SIGINT", 130, True, 2), ("SIGTERM", 143, False, 2),
                                                           ("SIGINT", 130, True, 1)])
def test_a_signal_mid_study_is_one_true_line_and_leaves_no_process(signame, code, group, workers, tmp_path):
    """SIGINT to the whole group, as a terminal's Ctrl-C (the workers hear it too and say nothing),
    SIGTERM to the parent alone: one line, whose count is the table's, and no process left.  On one
    worker the tasks run in the command itself, so the interrupt lands inside a solve: it is not
    kept as a failed task (it was "NotImplementedError … _horzcat", never computed again)."""
    p = start_study(tmp_path, workers)
    wait_for_rows(tmp_path, 2, p)
    (os.killpg if group else os.kill)(p.pid, getattr(signal, signame))
    out, err = p.communicate(timeout=120)
    # ours, after at most CasADi's own one line from inside an interrupted IPOPT (as docs/reference/limits.md says)
    lines = [line for line in err.strip().splitlines() if 'WARNING("KeyboardInterruptException")' not in line]
    assert len(err.strip().splitlines()) <= 2
    assert p.returncode == code and len(lines) == 1 and "Traceback" not in err, (p.returncode, err)
    rows = assert_consistent(tmp_path / "res")
    assert lines[0] == f"legopt: interrupted by {signame}; {len(rows)} of 12 tasks are in res/results.csv; rerun to resume", lines
    assert gone(p.pid) == []
    assert all(s.startswith("solved") for s in statuses(tmp_path / "res")), statuses(tmp_path / "res")


@pytest.mark.slow
def test_a_worker_killed_mid_study_is_one_line_and_the_rows_are_kept(tmp_path):
    p = start_study(tmp_path)
    wait_for_rows(tmp_path, 1, p)
    os.kill(workers_of(p.pid)[0], signal.SIGKILL)
    out, err = p.communicate(timeout=120)
    lines = err.strip().splitlines()
    if p.returncode == 0:                       # the pool had finished with that worker's tasks already
        pytest.skip("the study ended before the worker was killed")
    rows = assert_consistent(tmp_path / "res")
    assert p.returncode == 1 and len(lines) == 1 and "Traceback" not in err, (p.returncode, err)
    assert lines[0].startswith("legopt: error: a local worker process ended abruptly") and \
        lines[0].endswith(f"{len(rows)} of 12 tasks are in res/results.csv; rerun to resume"), lines
    assert gone(p.pid) == []


@pytest.mark.slow
def test_the_parent_killed_alone_leaves_no_worker_and_the_rerun_computes_each_task_once(tmp_path):
    p = start_study(tmp_path)
    wait_for_rows(tmp_path, 2, p)
    assert workers_of(p.pid)
    os.kill(p.pid, signal.SIGKILL)             # the parent alone: its workers must notice and end
    p.wait()
    assert gone(p.pid) == []
    with exclusive(tmp_path / "res"):          # what the next run does first: finish a commit the kill cut short
        pass
    before = assert_consistent(tmp_path / "res")
    r = subprocess.run([PY, "-m", "legopt", "study", "s.yaml", "--out", "res", "--workers", "2"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"{len(before)} already done" in r.stdout
    assert sorted(assert_consistent(tmp_path / "res")) == sorted(t.id for t in legopt.load_study(tmp_path / "s.yaml").tasks)


def forked_children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (a solve's forked starts)."""
    return [p for p, (state, parent, _) in processes().items() if parent == pid and state != "Z"]


@pytest.mark.slow
def test_a_solve_killed_alone_leaves_none_of_its_forked_starts(tmp_path):
    """A solve's starts on two forked workers (``solving/pool.py``): a ``kill -9`` of the solve alone,
    and its workers notice (``_signals.worker``) and end within 5 s, although their starts are not done."""
    p = subprocess.Popen([PY, "-m", "legopt", "solve", "knee-extension", "--starts", "400", "--workers", "2"], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True, env=ENV)
    deadline = time.time() + 60
    while time.time() < deadline and len(forked_children(p.pid)) < 2 and p.poll() is None:
        time.sleep(0.02)
    assert len(forked_children(p.pid)) == 2, "the solve did not fork its two workers"
    time.sleep(0.5)                              # at work on their starts
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    assert gone(p.pid) == []


@pytest.mark.slow
@pytest.mark.parametrize("signame, code", [("SIGINT", 130)])
def test_a_signal_at_any_moment_of_a_solve_into_an_existing_folder_is_one_true_line(signame, code, tmp_path):
    """Ctrl-C during ``solve --out`` into a folder holding an earlier export, from the moment the
    handler is installed to past the end: exit 0 with the new set and no word, or 130 with one line
    that is true of the folder (it was swallowed at ~0.6 s: exit 0, SOLVED, the folder rewritten; at
    1.8 s of 2.5 s a KeyboardInterrupt traceback and still exit 0).  params.yaml tells the sets apart
    (result.json holds timings)."""
    import shutil
    old = tmp_path / "old"
    for folder, extra in ((old, ("--set", "m1=1.9")), (tmp_path / "new", ())):
        r = subprocess.run([PY, "-m", "legopt", "solve", "ideal-leg", "--out", str(folder), *extra], cwd=tmp_path,
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
    old_params, new_params = (tmp_path / "old" / "params.yaml").read_text(), (tmp_path / "new" / "params.yaml").read_text()
    assert old_params != new_params
    seen = set()
    for i, delay in enumerate((0.2, 0.6, 1.8, 4.0)):
        d = tmp_path / f"d{i}"
        shutil.copytree(old, d)
        p = subprocess.Popen([PY, "-m", "legopt", "solve", "ideal-leg", "--out", str(d)], cwd=tmp_path, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, start_new_session=True)
        handling(p)
        time.sleep(delay)
        p.send_signal(getattr(signal, signame))
        out, err = p.communicate(timeout=120)
        lines = err.strip().splitlines()
        params = (d / "params.yaml").read_text()
        assert sorted(n for n in os.listdir(d) if n.startswith(".")) == [], (delay, os.listdir(d))
        if p.returncode == 0:                    # it had finished: the new set, and no word of a signal
            assert params == new_params and lines == [], (delay, err)
            seen.add("finished")
            continue
        assert p.returncode == code and "Traceback" not in err, (delay, p.returncode, err)
        assert 1 <= len(lines) <= 2 and lines[-1].startswith(f"legopt: interrupted by {signame}; "), (delay, err)
        if lines[-1].endswith("nothing was exported"):
            assert params == old_params and "SOLVED" not in out, (delay, out)
            seen.add("old")
        else:
            assert lines[-1].endswith(f"{d}/ was written in full before it") and params == new_params, (delay, lines)
            seen.add("new")
    assert "old" in seen, seen                   # at least one signal landed while it worked (the early ones)

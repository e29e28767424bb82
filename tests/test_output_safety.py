"""Output folders: checked before any work, written by one run at a time, and old-complete or
new-complete after a SIGKILL at any step of the commit or a SIGINT/SIGTERM at any moment."""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import children_cpu_seconds
from legopt.output.files import exclusive as output_folder
from legopt.output.export import FILES

PY = sys.executable


def legopt(*args, cwd, **kw):
    return subprocess.run([PY, "-m", "legopt", *args], capture_output=True, text=True, cwd=cwd, **kw)


def one_clean_line(r, code=2):
    lines = r.stderr.strip().splitlines()
    assert r.returncode == code and len(lines) == 1 and "Traceback" not in r.stderr, (r.returncode, r.stderr)
    return lines[0]


@pytest.mark.slow
@pytest.mark.parametrize("case", ["file", "below_file", "dangling", "loop", "long_name", "proc", "empty"])
@pytest.mark.subprocess
def test_a_bad_output_folder_is_refused_before_solving(case, tmp_path):
    out = {"file": "f", "below_file": "f/sub", "dangling": "dangling", "loop": "loop", "long_name": "x" * 300,
           "proc": "/proc/legopt-cannot", "empty": ""}[case]
    (tmp_path / "f").write_text("a file")
    os.symlink(tmp_path / "missing", tmp_path / "dangling")
    os.symlink(tmp_path / "loop", tmp_path / "loop")
    cpu = children_cpu_seconds()
    r = legopt("solve", "knee-extension", "--starts", "1000", "--out", out, cwd=tmp_path)
    line = one_clean_line(r)
    assert "output folder" in line or "--out" in line
    assert children_cpu_seconds() - cpu < 3.0 and r.stdout == ""    # refused before solving: 1000 starts take ~15 s of CPU
    assert (tmp_path / "f").read_text() == "a file"


@pytest.mark.subprocess
def test_another_problems_result_json_alone_is_not_overwritten_without_force(tmp_path):
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "result.json").write_text(json.dumps({"problem": "ideal-leg"}))
    line = one_clean_line(legopt("solve", "knee-extension", "--out", "o", cwd=tmp_path))
    assert "holds results of problem 'ideal-leg'" in line
    assert json.loads((tmp_path / "o" / "result.json").read_text()) == {"problem": "ideal-leg"}


@pytest.mark.subprocess
def test_a_folder_being_written_is_refused_in_one_line_before_solving(tmp_path):
    with output_folder(tmp_path / "o"):
        cpu = children_cpu_seconds()
        r = legopt("solve", "knee-extension", "--starts", "1000", "--out", "o", cwd=tmp_path)
        assert "being written by another legopt run" in one_clean_line(r)
        assert children_cpu_seconds() - cpu < 3.0                   # refused before solving
    assert list((tmp_path / "o").iterdir()) == []


@pytest.mark.slow
@pytest.mark.subprocess
def test_two_exports_started_together_one_wins_one_is_refused(tmp_path):
    procs = [subprocess.Popen([PY, "-m", "legopt", "solve", "knee-extension", "--starts", "3", "--out", "o"],
                              cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    assert sorted(code for code, _ in results) == [0, 2], results
    assert any("being written by another legopt run" in err for _, err in results)
    assert_complete(tmp_path / "o")


def fingerprint(folder: Path) -> str:
    """The σ_max of a complete export, the same in params.yaml, result.json and report.md."""
    import yaml
    res = json.loads((folder / "result.json").read_text())
    params = yaml.safe_load((folder / "params.yaml").read_text())
    assert params["sigma_max"] == res["sigma_max"]
    assert f"{res['sigma_max']:.6e}" in (folder / "report.md").read_text()
    return f"{res['sigma_max']:.12e}"


def assert_complete(folder: Path) -> str:
    names = {p.name for p in folder.iterdir()}
    assert set(FILES) <= names, names
    hidden = [n for n in names if n.startswith(".")]
    assert hidden == [], hidden
    return fingerprint(folder)


def solve_killed_at(k: int, out: Path, log: Path) -> int:
    """``legopt solve ideal-leg --out OUT`` in a child forked from this process (legopt is already
    imported, so no interpreter starts) that SIGKILLs itself at the k-th step of the commit: a rename
    or a second link inside the folder, or removing the journal (the commit point).  Its output goes to ``log``;
    returns its wait status."""
    out = os.path.abspath(out)
    pid = os.fork()
    if pid == 0:                                 # the child: it never returns into pytest
        code = 1
        try:
            sink = open(log, "a", buffering=1)
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            sys.stdout = sys.stderr = sink
            real_replace, real_link, real_unlink, count = os.replace, os.link, os.unlink, [0]

            def step():
                count[0] += 1
                if count[0] == k:
                    os.kill(os.getpid(), signal.SIGKILL)

            def replace(a, b, *args, **kw):      # a rename inside the folder
                if os.path.abspath(str(a)).startswith(out + os.sep):
                    step()
                return real_replace(a, b, *args, **kw)

            def link(a, b, *args, **kw):         # an old file kept by a second link, before its new one comes in
                if os.path.abspath(str(a)).startswith(out + os.sep):
                    step()
                return real_link(a, b, *args, **kw)

            def unlink(p, *args, **kw):          # removing the journal: the commit point
                if os.path.abspath(str(p)) == os.path.join(out, ".legopt-commit.json"):
                    step()
                return real_unlink(p, *args, **kw)
            os.replace, os.link, os.unlink = replace, link, unlink
            from legopt.cli import main
            code = main(["solve", "ideal-leg", "--out", out])
        finally:
            os._exit(code)
    deadline = time.monotonic() + 120
    while not (ended := os.waitpid(pid, os.WNOHANG))[0]:
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            pytest.fail(f"the solve killed at step {k} of the commit was still running after 120 s")
        time.sleep(0.01)
    return ended[1]


def test_a_file_a_commit_replaces_is_there_at_every_step(tmp_path, monkeypatch):
    """A program reading a folder while legopt commits to it (a study's computed.log, polled) finds
    each file at every step of the commit, old or new, never missing."""
    from legopt.output.files import commit_files
    names = ("results.csv", "computed.log")

    def write(text):
        return lambda d: [(d / n).write_text(f"{text} {n}") for n in names]
    commit_files(tmp_path, names, write("old"))
    seen = set()
    real_replace, real_link = os.replace, os.link

    def look():
        seen.update((tmp_path / n).read_text() for n in names)       # FileNotFoundError if one is missing

    def replace(a, b, *args, **kw):
        look()
        real_replace(a, b, *args, **kw)
        look()

    def link(a, b, *args, **kw):
        look()
        real_link(a, b, *args, **kw)
        look()
    monkeypatch.setattr(os, "replace", replace)
    monkeypatch.setattr(os, "link", link)
    commit_files(tmp_path, names, write("new"))
    assert seen == {f"{t} {n}" for t in ("old", "new") for n in names}


@pytest.fixture(scope="module")
def old_set(tmp_path_factory):
    d = tmp_path_factory.mktemp("old")
    assert legopt("solve", "ideal-leg", "--set", "m1=1.9", "--out", "o", cwd=d).returncode == 0
    return d / "o", assert_complete(d / "o")


@pytest.mark.slow
@pytest.mark.subprocess
def test_sigkill_at_every_step_of_the_commit_leaves_old_or_new_after_the_next_run(old_set, tmp_path, legopt_here):
    old, old_print = old_set
    outcomes = {}
    steps = 1 + 2 * len(FILES) + 1 + 1         # the journal, each old file kept, each new file in, the commit point, past the end
    assert legopt_here("solve", "ideal-leg", "--out", tmp_path / "warm").returncode == 0   # imports and built functions, for the forks
    for k in range(1, steps + 1):
        d = tmp_path / f"k{k}"
        shutil.copytree(old, d)
        status = solve_killed_at(k, d, tmp_path / f"k{k}.log")
        killed = os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL
        ended = os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0
        assert killed or (k == steps and ended), (k, status, (tmp_path / f"k{k}.log").read_text()[-500:])
        nxt = legopt_here("evaluate", "ideal-leg", "--params", d / "params.yaml", "--json")   # the next run
        assert nxt.returncode == 0, nxt.stderr
        with output_folder(d):                 # what every writing run does first: recover, clear stale staging
            pass
        outcomes[k] = "old" if assert_complete(d) == old_print else "new"
    # before the commit point (every rename, the last new file not yet in) the next run rolls back;
    # at the commit point (every new file in, the journal not yet gone) it rolls forward
    assert all(outcomes[k] == "old" for k in range(1, steps - 1)), outcomes
    assert outcomes[steps - 1] == "new" and outcomes[steps] == "new", outcomes


@pytest.mark.parametrize("signame, code", [("SIGINT", 130), ("SIGTERM", 143)])
@pytest.mark.parametrize("delay", [0.4, pytest.param(1.2, marks=pytest.mark.slow), pytest.param(2.5, marks=pytest.mark.slow)])
@pytest.mark.subprocess
def test_a_signal_stops_the_work_exports_nothing_and_says_so(old_set, tmp_path, signame, code, delay):
    old, old_print = old_set
    d = tmp_path / "o"
    shutil.copytree(old, d)
    p = subprocess.Popen([PY, "-X", "importtime", "-m", "legopt", "solve", "ideal-leg", "--starts", "1000", "--out", str(d)],
                         cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in p.stderr:                     # the delay counts from legopt's early handler, not from the
        if "legopt._version" in line:         # interpreter's own start-up (a busy machine stretches that, and a
            break                             # signal inside it is Python's "Fatal Python error", not legopt's)
    time.sleep(delay)
    p.send_signal(getattr(signal, signame))
    rc = p.wait(timeout=60)
    err = "".join(l for l in p.stderr.read().splitlines(keepends=True) if not l.startswith("import time:"))
    assert rc == code, (rc, err)
    lines = err.strip().splitlines()          # ours, after at most CasADi's own one-line warning from inside IPOPT
    assert len(lines) in (1, 2) and lines[-1] == f"legopt: interrupted by {signame}; nothing was exported", err
    assert "Traceback" not in err
    assert assert_complete(d) == old_print


@pytest.mark.parametrize("signame, code", [("SIGINT", 130), ("SIGTERM", 143)])
@pytest.mark.subprocess
def test_a_signal_while_the_command_is_still_importing_is_one_line(tmp_path, signame, code):
    """Sent as soon as legopt's own imports are under way (``-X importtime`` reports each import as
    it finishes; ``legopt._version`` comes right after the early handler is installed), long before
    the CLI's handler: one line and the usual status, no traceback."""
    p = subprocess.Popen([PY, "-X", "importtime", "-m", "legopt", "solve", "ideal-leg", "--starts", "1000"],
                         cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = []
    for line in p.stderr:
        seen.append(line)
        if "legopt._version" in line:
            p.send_signal(getattr(signal, signame))
            break
    rest = p.stderr.read()
    rc = p.wait(timeout=60)
    ours = [l for l in rest.splitlines() if not l.startswith("import time:")]
    assert rc == code, (rc, rest[-500:])
    assert ours == [f"legopt: interrupted by {signame}; nothing was exported"], ours

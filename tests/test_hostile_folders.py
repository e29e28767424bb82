"""Hostile folders: what stands where legopt writes, what it reads back, whose results a folder holds.

The one door (``legopt.output.files``) for every file legopt writes and every file it reads back
from a folder: a folder, a link or a FIFO where a file is expected, a name outside the folder or one
of legopt's own, a journal that names ``../victim.txt``, a file system that refuses to write, a
folder of another command's results.  Each case is a fresh ``legopt`` process: exit 2 (or the
promised status) with one or two lines, no traceback, under 5 s, and nothing outside the folder or
of another command's results touched.
"""
import json
import os
import resource
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from test_hostile import assert_clean_refusal, legopt

pytestmark = pytest.mark.subprocess

PY = sys.executable


def tree(folder: Path) -> dict[str, bytes | str]:
    """Every entry under ``folder``: a file's bytes, or what else it is."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        out[rel] = ("link" if p.is_symlink() else "dir" if p.is_dir() else "fifo" if p.is_fifo()
                    else p.read_bytes())
    return out


# -- a robot export: what stands at the name, the name itself --------------------------------------

ROBOT = ["export", "knee-extension"]


@pytest.mark.parametrize("case", ["folder", "folder_slash", "folder_dot", "link", "fifo", "journal_name",
                                  "staging_name", "long_name", "dotdot"])
@pytest.mark.slow
def test_a_robot_export_over_what_is_not_a_file_is_one_line_and_leaves_it(case, tmp_path):
    o = tmp_path / "o"
    o.mkdir()
    (o / "adir").mkdir()
    (o / "adir" / "mine.txt").write_text("the user's")
    (tmp_path / "outside.txt").write_text("outside")
    os.symlink(tmp_path / "outside.txt", o / "link.urdf")
    os.mkfifo(o / "fifo.urdf")
    target = {"folder": "o/adir", "folder_slash": "o/", "folder_dot": "o/.", "link": "o/link.urdf", "fifo": "o/fifo.urdf",
              "journal_name": "o/.legopt-commit.json", "staging_name": "o/.legopt-staging-abc",
              "long_name": "o/" + "x" * 256, "dotdot": "o/.."}[case]
    before = tree(tmp_path)
    r, s = legopt(*ROBOT, "--urdf", target, cwd=tmp_path)
    assert_clean_refusal(r, s)
    assert tree(tmp_path) == before                     # the user's folder in place, nothing hidden or added
    r, s = legopt(*ROBOT, "--urdf", "o/leg.urdf", cwd=tmp_path)   # and the folder still takes a good export
    assert r.returncode == 0, r.stderr
    assert (o / "leg.urdf").is_file() and (o / "adir" / "mine.txt").read_text() == "the user's"


@pytest.mark.slow
def test_a_name_near_255_bytes_is_written_whole(tmp_path):
    """A commit sets old files aside inside its staging folder, so the name's length is free up to
    the file system's 255 bytes (an old file's backup name was longer, and crashed after the commit)."""
    name = "x" * 250 + ".urdf"
    for _ in range(2):                                   # written, then replaced
        r, s = legopt(*ROBOT, "--urdf", f"o/{name}", cwd=tmp_path)
        assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == [name]


@pytest.mark.parametrize("where", ["params.yaml", "result.json", "report.md", pytest.param("simulation.json", marks=pytest.mark.sim)])
def test_a_folder_where_a_solve_writes_a_file_is_refused_before_solving(where, tmp_path):
    (tmp_path / "o" / where).mkdir(parents=True)
    r, s = legopt("solve", "knee-extension", "--starts", "40", "--out", "o", *(["--simulate"] if where == "simulation.json" else []),
                  cwd=tmp_path)
    assert_clean_refusal(r, s, says="exists and is a folder")
    assert r.stdout == "" and sorted(p.name for p in (tmp_path / "o").iterdir()) == [where]


# -- recovery trusts nothing it reads ----------------------------------------------------------------

@pytest.mark.parametrize("journal", [
    {"staging": ".legopt-staging-x", "names": ["../victim.txt"]},
    {"staging": "../elsewhere", "names": ["params.yaml"]},
    {"staging": ".legopt-staging-x", "names": ["/tmp/victim.txt"]},
    {"staging": ".legopt-staging-x", "names": ["a"], "remove": ["../victim.txt"]},
    "not json {",
])
@pytest.mark.slow
def test_a_journal_naming_files_outside_the_folder_touches_nothing(journal, tmp_path):
    o = tmp_path / "o"
    (o / ".legopt-staging-x").mkdir(parents=True)
    (tmp_path / "victim.txt").write_text("keep me")
    (o / ".legopt-commit.json").write_text(journal if isinstance(journal, str) else json.dumps(journal))
    before = tree(tmp_path)
    for args in (["solve", "ideal-leg", "--out", "o"], ["evaluate", "ideal-leg", "--params", "o/params.yaml"],
                 [*ROBOT, "--urdf", "o/leg.urdf"]):
        r, s = legopt(*args, cwd=tmp_path)
        assert_clean_refusal(r, s, says="is not a commit journal legopt wrote")
        assert tree(tmp_path) == before


def test_a_linked_journal_is_not_followed(tmp_path):
    o = tmp_path / "o"
    o.mkdir()
    (tmp_path / "j.json").write_text(json.dumps({"staging": ".legopt-staging-x", "names": ["params.yaml"]}))
    os.symlink(tmp_path / "j.json", o / ".legopt-commit.json")
    r, s = legopt(*ROBOT, "--urdf", "o/leg.urdf", cwd=tmp_path)
    assert_clean_refusal(r, s, says="symbolic link")
    assert (tmp_path / "j.json").is_file()


# -- files read back from a folder -------------------------------------------------------------------

@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    d = tmp_path_factory.mktemp("exported")
    r, _ = legopt("solve", "ideal-leg", "--out", "o", cwd=d, timeout=120)
    assert r.returncode == 0, r.stderr
    return d / "o"


LAUGHS = "problem: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(   # 10⁹ strings if expanded; 90 aliases
    f"p{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi")) + "parameters: {}\n"


@pytest.mark.slow
@pytest.mark.parametrize("case", ["folder", "fifo", "bomb", "huge", "latin1", "link_outside"])
def test_a_hostile_params_yaml_is_one_line_for_every_reader(case, exported, tmp_path):
    o = tmp_path / "o"
    shutil.copytree(exported, o)
    p = o / "params.yaml"
    p.unlink()
    if case == "folder":
        p.mkdir()
    elif case == "fifo":
        os.mkfifo(p)
    elif case == "bomb":
        p.write_text(LAUGHS)
    elif case == "huge":
        p.write_text("parameters: {}\n#" + "x" * 300_000 + "\n")
    elif case == "latin1":
        p.write_bytes("problem: caf\xe9\n".encode("latin-1"))
    else:
        (tmp_path / "outside.yaml").write_text((exported / "params.yaml").read_text())
        os.symlink(tmp_path / "outside.yaml", p)
    for args in (["evaluate", "ideal-leg", "--params", "o/params.yaml"], ["solve", "ideal-leg", "--out", "o"]):
        r, s = legopt(*args, cwd=tmp_path)
        if case == "link_outside" and args[0] == "evaluate":       # a parameter set the user names may be a link
            assert r.returncode == 0, r.stderr
            continue
        assert_clean_refusal(r, s)
        assert "params.yaml" in r.stderr


# -- the file system refuses ----------------------------------------------------------------------------

def _limit_file_size(limit):
    return lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))


@pytest.mark.slow
def test_a_file_size_limit_during_an_export_is_one_line_and_the_folder_unchanged(tmp_path):
    r, _ = legopt(*ROBOT, "--set", "a1=0.21", "--urdf", "o/leg.urdf", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    before = tree(tmp_path / "o")
    p = subprocess.run([PY, "-m", "legopt", *ROBOT, "--urdf", "o/leg.urdf", "--mjcf", "o/leg.xml"], cwd=tmp_path,
                       capture_output=True, text=True, preexec_fn=_limit_file_size(1000), timeout=60)
    assert_clean_refusal(p, 0.0, says="File too large")
    assert tree(tmp_path / "o") == before


INJECT = textwrap.dedent("""
    import errno, os, sys
    phase, k, out = sys.argv[1], int(sys.argv[2]), os.path.abspath(sys.argv[3])
    real_replace, real_open, count = os.replace, open, [0]
    def full(): raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    def replace(a, b, *args, **kw):               # a rename inside the folder: the commit
        if phase == "commit" and os.path.abspath(str(a)).startswith(out + os.sep):
            count[0] += 1
            if count[0] == k:
                full()
        return real_replace(a, b, *args, **kw)
    real_link = os.link
    def link(a, b, *args, **kw):                  # an old file kept by a second link: the commit
        if phase == "commit" and os.path.abspath(str(a)).startswith(out + os.sep):
            count[0] += 1
            if count[0] == k:
                full()
        return real_link(a, b, *args, **kw)
    os.replace, os.link = replace, link
    import pathlib
    real_write = pathlib.Path.write_text
    def write_text(self, *a, **kw):               # a file written into the staging folder
        if phase == "write" and ".legopt-staging-" in str(self):
            count[0] += 1
            if count[0] == k:
                full()
        return real_write(self, *a, **kw)
    pathlib.Path.write_text = write_text
    from legopt.cli import main
    sys.exit(main(sys.argv[4:]))
""")


@pytest.mark.slow
@pytest.mark.parametrize("phase, k", [("write", 1), ("write", 2), ("commit", 1), ("commit", 2), ("commit", 4)])
def test_no_space_left_during_an_export_is_one_line_and_the_folder_unchanged(phase, k, tmp_path):
    """ENOSPC while the files are written into staging, or at the journal, a link or a rename of the commit:
    one line, exit 2, and the old set in place (the rollback)."""
    r, _ = legopt(*ROBOT, "--set", "a1=0.21", "--urdf", "o/leg.urdf", "--mjcf", "o/leg.xml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    before = tree(tmp_path / "o")
    p = subprocess.run([PY, "-c", INJECT, phase, str(k), str(tmp_path / "o"), *ROBOT, "--urdf", "o/leg.urdf", "--mjcf", "o/leg.xml"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert_clean_refusal(p, 0.0, says="No space left on device")
    assert tree(tmp_path / "o") == before


# -- whose results a folder holds ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def study_folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("studied")
    (d / "s.yaml").write_text("base: knee-extension\ntask: evaluate\ngrid: {r2: [0.15, 0.16]}\n")
    r = subprocess.run([PY, "-m", "legopt", "study", "s.yaml", "--out", "st", "--workers", "1"], cwd=d, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return d


@pytest.mark.slow
@pytest.mark.parametrize("name", ["params.yaml", "result.json", "report.md", "fig-leg.png"])
def test_a_robot_export_does_not_replace_a_solves_files(name, exported, tmp_path):
    o = tmp_path / "o"
    shutil.copytree(exported, o)
    before = tree(o)
    r, s = legopt(*ROBOT, "--urdf", "o/leg.urdf", "--mjcf", f"o/{name}", cwd=tmp_path)
    assert_clean_refusal(r, s, says="is a file of the export of a solve of problem 'ideal-leg'")
    assert tree(o) == before


@pytest.mark.slow
@pytest.mark.parametrize("name", ["results.csv", "study.json", "computed.log", "summary.md", "fig-study-r2.png"])
def test_a_robot_export_does_not_replace_a_studys_files(name, study_folder, tmp_path):
    shutil.copytree(study_folder, tmp_path / "d")
    before = tree(tmp_path / "d" / "st")
    r, s = legopt(*ROBOT, "--mjcf", f"st/{name}", cwd=tmp_path / "d")
    assert_clean_refusal(r, s, says="is a file of the results of study 's'")
    assert tree(tmp_path / "d" / "st") == before


def test_a_study_into_a_solves_folder_is_refused_before_any_task(exported, tmp_path):
    shutil.copytree(exported, tmp_path / "o")
    (tmp_path / "s.yaml").write_text("base: knee-extension\ntask: evaluate\ngrid: {r2: [0.15]}\n")
    before = tree(tmp_path / "o")
    r, s = legopt("study", "s.yaml", "--out", "o", "--workers", "1", cwd=tmp_path)
    assert_clean_refusal(r, s, says="holds the export of a solve of problem 'ideal-leg'")
    assert tree(tmp_path / "o") == before and r.stdout == ""


@pytest.mark.slow
def test_a_solve_into_a_studys_folder_is_refused(study_folder, tmp_path):
    shutil.copytree(study_folder, tmp_path / "d")
    r, s = legopt("solve", "knee-extension", "--out", "st", cwd=tmp_path / "d")
    assert_clean_refusal(r, s, says="holds the results of study 's'")


def test_two_study_files_of_one_name_do_not_share_a_folder(study_folder, tmp_path):
    """The second file's tasks differ: without --force it is refused and the first one's rows stay."""
    shutil.copytree(study_folder, tmp_path / "d")
    (tmp_path / "d" / "other").mkdir()
    (tmp_path / "d" / "other" / "s.yaml").write_text("base: knee-extension\ntask: evaluate\ngrid: {r2: [0.17]}\n")
    before = tree(tmp_path / "d" / "st")
    r, s = legopt("study", "other/s.yaml", "--out", "st", "--workers", "1", cwd=tmp_path / "d")
    assert_clean_refusal(r, s, says="another study file named 's'")
    assert tree(tmp_path / "d" / "st") == before


@pytest.mark.slow
@pytest.mark.sim
def test_simulate_does_not_replace_another_problems_simulation(tmp_path):
    r, _ = legopt("simulate", "fig3", "--out", "o", cwd=tmp_path, timeout=120)
    assert r.returncode == 0, r.stderr
    before = tree(tmp_path / "o")
    r, s = legopt("simulate", "ideal-leg", "--out", "o", cwd=tmp_path)
    assert_clean_refusal(r, s, says="holds results of problem 'fig3', not 'ideal-leg'; not overwritten without force (--force)")
    assert tree(tmp_path / "o") == before


@pytest.mark.sim
def test_simulate_does_not_write_beside_a_solves_report(exported, tmp_path):
    shutil.copytree(exported, tmp_path / "o")
    before = tree(tmp_path / "o")
    r, s = legopt("simulate", "ideal-leg", "--out", "o", cwd=tmp_path)
    assert_clean_refusal(r, s, says="whose report describes its own simulation")
    assert tree(tmp_path / "o") == before

"""Shared fixtures and helpers, and the guard that keeps the lane markers honest.

The markers (registered in pyproject.toml) select lanes and never skip a test: ``-m "not slow"`` is
the fast lane, ``-m sim``, ``-m dask`` and ``-m subprocess`` pick out what needs MuJoCo, Dask or
other programs.  The guard records, for each test, the command lines it starts (its fixtures'
included) and the MuJoCo models built in this process, and fails the test's teardown when a marker
that this calls for is missing, so a new test cannot slip into the wrong lane.  It sees this
process and the command lines it starts, not what those programs start in turn (the study
benchmark's own Dask cluster is marked by hand).
"""
import collections
import contextlib
import functools
import importlib.util
import os
import resource
import shlex
import shutil
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from legopt.legs.templates import THREE_LINK
from legopt.solving import compiling, kernel

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def rng():
    return np.random.default_rng(20200101)


def three_link(**overrides):
    """The paper's leg at the template defaults (user units) with overrides."""
    values = THREE_LINK.defaults() | overrides
    return THREE_LINK.build({k: v * THREE_LINK.spec(k).to_si for k, v in values.items()})


def random_rotation(rng):
    Qm, Rm = np.linalg.qr(rng.normal(size=(3, 3)))
    Qm = Qm * np.sign(np.diag(Rm))
    return Qm if np.linalg.det(Qm) > 0 else -Qm


@functools.cache
def script(name: str):
    """``scripts/NAME.py`` as a module (scripts/ is not a package), loaded once."""
    spec = importlib.util.spec_from_file_location(f"legopt_script_{name}", ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def processes() -> dict[int, tuple[str, int, int]]:
    """Every process on the machine, from /proc: pid → (state, parent pid, session id)."""
    out = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            out[int(d)] = (fields[0], int(fields[1]), int(fields[3]))
    return out


def children_cpu_seconds() -> float:
    """CPU seconds (user + system) used so far by this process's ended children, theirs included:
    a bound on the work a command did that, unlike its wall time, a busy machine does not stretch."""
    used = resource.getrusage(resource.RUSAGE_CHILDREN)
    return used.ru_utime + used.ru_stime


@pytest.fixture
def legopt_here(capsys):
    """``legopt ARGS`` run by ``legopt.cli.main`` in this process, for tests about what a command
    computes rather than about a fresh process: returns a CompletedProcess (status, stdout, stderr).
    main() sets SIGINT/SIGTERM handlers and the warning display for the process it owns; they are
    put back, so pytest can still be interrupted."""
    from legopt.cli import main

    def run(*args) -> subprocess.CompletedProcess:
        sigs = (signal.SIGINT, signal.SIGTERM)
        handlers, shown = [signal.getsignal(s) for s in sigs], warnings.showwarning
        capsys.readouterr()
        try:
            code = main([str(a) for a in args])
        except SystemExit as stop:             # argparse refusing the command line
            code = stop.code
        finally:
            for s, h in zip(sigs, handlers):
                signal.signal(s, h)
            warnings.showwarning = shown
        out, err = capsys.readouterr()
        return subprocess.CompletedProcess(list(args), code, out, err)
    return run


# -- parallel runs (pytest-xdist; pyproject's addopts ask for -n auto --dist loadfile) -----------------

@pytest.hookimpl(optionalhook=True)
def pytest_xdist_auto_num_workers(config):
    """Two worker processes for the whole suite or a lane (``-m ...``) where there are two cores or
    more; none (the tests run in this process, as without xdist) for a run that names its files or
    tests, since one file goes to one worker anyway.  PYTEST_XDIST_AUTO_NUM_WORKERS or ``-n N``
    decide instead."""
    if os.environ.get("PYTEST_XDIST_AUTO_NUM_WORKERS"):
        return None
    if config.args_source == pytest.Config.ArgsSource.ARGS:
        return 0
    return 2 if len(os.sched_getaffinity(0)) >= 2 else 0


@pytest.hookimpl(trylast=True)                     # after -m and -k have deselected
def pytest_collection_modifyitems(config, items):
    """In a worker of a parallel run, the costliest files first (a slow test counted as ten that
    start a program), so that no worker is left running a long file alone at the end; a serial run
    keeps pytest's order."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        cost = collections.Counter()
        for item in items:
            cost[item.path] += 10 * bool(item.get_closest_marker("slow")) + bool(item.get_closest_marker("subprocess"))
        items.sort(key=lambda item: -cost[item.path])          # stable: the order within a file is kept


# -- CPU seconds per test: --cpu-durations=N ------------------------------------------------------------

def pytest_addoption(parser):
    parser.addoption("--cpu-durations", type=int, default=None, metavar="N",
                     help="list the N tests that used the most CPU seconds (the test process and the programs "
                          "it ran, fixtures set up for it included): unlike --durations, not stretched by a busy machine")


def _cpu_now() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    return own.ru_utime + own.ru_stime + children_cpu_seconds()


_CPU_START = pytest.StashKey[float]()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    report = yield
    if call.when == "teardown" and _CPU_START in item.stash:        # the last report of the test
        report.user_properties.append(("cpu_seconds", round(_cpu_now() - item.stash[_CPU_START], 3)))
    return report


def pytest_terminal_summary(terminalreporter, config):
    n = config.getoption("--cpu-durations")
    if not n:
        return
    rows = [(dict(r.user_properties)["cpu_seconds"], r.nodeid) for reports in terminalreporter.stats.values()
            for r in reports if getattr(r, "when", None) == "teardown" and "cpu_seconds" in dict(getattr(r, "user_properties", ()))]
    terminalreporter.write_sep("=", f"{min(n, len(rows))} tests using the most CPU seconds")
    for seconds, nodeid in sorted(rows, reverse=True)[:n]:
        terminalreporter.write_line(f"{seconds:8.2f}s  {nodeid}")
    terminalreporter.write_line(f"{sum(s for s, _ in rows):8.2f}s  in all {len(rows)} tests")


# -- the marker guard ---------------------------------------------------------------------------------

def markers_for_command(argv) -> set[str]:
    """The lane markers that starting ``argv`` calls for: ``subprocess`` for any program but the C
    compiler legopt's batch kernel calls and the process that calls it aside
    (``legopt.solving.compiling``): legopt's own business, and cache-dependent; ``dask`` for a Dask
    process or a study sent to a scheduler, ``sim`` for a run that simulates."""
    words = shlex.split(argv) if isinstance(argv, str) else [os.fsdecode(a) for a in
                                                             ([argv] if isinstance(argv, (bytes, os.PathLike)) else argv)]
    if not words:
        return set()
    cc = kernel.compiler()
    if cc is not None and shutil.which(words[0]) == cc:
        return set()
    if words[1:3] == ["-c", compiling.BUILD_PROCESS]:     # the process that compiles a kernel aside: the same business
        return set()
    need = {"subprocess"}
    if "dask" in words or "--scheduler" in words:
        need.add("dask")
    if "simulate" in words or "--simulate" in words:
        need.add("sim")
    return need


def missing_markers(need: set[str], has) -> list[str]:
    """What of ``need`` a test lacks; ``has(name)`` says whether it carries marker ``name``."""
    return sorted(m for m in need if not has(m))


_needed: set[str] | None = None          # what the running test (setup, call, teardown) calls for
_real_popen_init = subprocess.Popen.__init__


def _recording_popen_init(self, args, *rest, **kw):
    if _needed is not None:
        _needed.update(markers_for_command(args))
    _real_popen_init(self, args, *rest, **kw)


def _record_mujoco_models() -> None:
    """Once MuJoCo is imported (by a test module, or lazily by legopt.sim), building a model
    counts as ``sim``."""
    mujoco = sys.modules.get("mujoco")
    if mujoco is None or getattr(mujoco.MjModel, "_legopt_guarded", False):
        return
    for name in ("from_xml_string", "from_xml_path", "from_binary_path"):
        real = getattr(mujoco.MjModel, name)

        def built(*args, _real=real, **kw):
            if _needed is not None:
                _needed.add("sim")
            return _real(*args, **kw)
        setattr(mujoco.MjModel, name, staticmethod(built))
    mujoco.MjModel._legopt_guarded = True


def pytest_configure(config):
    # MuJoCo's glfw binding starts a Python process once, on import, to read the library's version:
    # imported here, before the guard records, it is counted against no test (whichever test first
    # imported it was flagged 'subprocess' in a fast-lane run)
    with contextlib.suppress(ImportError):
        import mujoco  # noqa: F401
    subprocess.Popen.__init__ = _recording_popen_init


def pytest_unconfigure(config):
    subprocess.Popen.__init__ = _real_popen_init


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item, nextitem):
    global _needed
    _record_mujoco_models()
    item.stash[_CPU_START] = _cpu_now()
    _needed = set()
    try:
        return (yield)
    finally:
        _needed = None


WHY = {"subprocess": "starts another program", "dask": "starts Dask or sends a study to a scheduler",
       "sim": "builds a MuJoCo model or runs a simulation"}


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item, nextitem):
    _record_mujoco_models()                  # imported during this test: guard the ones after it
    missing = missing_markers(_needed or set(), lambda m: item.get_closest_marker(m) is not None)
    if missing:
        pytest.fail(f"{item.nodeid} " + "; ".join(f"{WHY[m]}: mark it @pytest.mark.{m}" for m in missing)
                    + " (the lane markers, tests/conftest.py)", pytrace=False)

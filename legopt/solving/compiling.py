"""Batch kernels built aside, for callers that can do without one for now.

The screening of a solve's starting points (``legopt.solving.seeding``) evaluates 2,048 points: a
few ms through the compiled kernel, a few hundred through CasADi's mapped function, against a C
compile of a URDF leg's screening graph of 3 s on an idle core and 15–22 s on this shared machine
(measured).  A short study would spend most of its cold run waiting for that compile.  So the
screening asks ``kernel_if_ready``: the kernel at once if the cache has it, else its compile is
handed to a separate process (``kernel.build``, which outlives this one and leaves the kernel in
the cache for the next) and waited for ``WAIT`` seconds (knee-extension's compiles in about that
on an idle core; the Unitree A1 leg's takes 4.3 s, which two workers waiting 2 s spent idle);
past that the caller maps through CasADi, and later calls take the kernel once the build is done
(without waiting again).  The build process logs its compile (``LEGOPT_BUILD_LOG``); the process
that started it counts it (``builds.counts``) when it sees it finish.  ``wait`` blocks until every build this process started is done (for tests that
count builds).
"""
from __future__ import annotations

import os
import subprocess
import sys
import threading

WAIT = 0.5              # seconds the first caller waits for a kernel being compiled before it goes on without one

BUILD_PROCESS = ("import sys\nfrom legopt.solving import builds, kernel\nkernel.build(sys.stdin.read())\n"
          "sys.exit(3 if builds.counts().get('compile') else 0)\n")
_lock = threading.Lock()
_state: dict = {"pid": None, "jobs": {}}


class _Build:
    """One kernel: loaded, or being compiled by a separate process."""

    def __init__(self, f) -> None:
        from legopt.solving import kernel
        self.f, self.kernel, self.proc, self.waited = f, None, None, False
        src = kernel.source(f)[0]
        if kernel.cached_path(src).exists():                # raises KernelError where there is no compiler
            self.kernel = kernel.compile_function(f)
            return
        self.proc = subprocess.Popen([sys.executable, "-c", BUILD_PROCESS], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL, start_new_session=True)
        self.proc.stdin.write(src.encode())
        self.proc.stdin.close()

    def result(self, wait: float | None):
        """The kernel, or None while its compile runs (waiting up to ``wait`` seconds the first time
        only; None waits for the end)."""
        if self.kernel is None:
            try:
                rc = self.proc.wait(timeout=None if wait is None else (0.0 if self.waited else wait))
            except subprocess.TimeoutExpired:
                self.waited = True
                return None
            from legopt.solving import builds, kernel
            if rc == 3:
                builds.noted("compile", log=False)          # the build process logged it
            self.kernel = kernel.compile_function(self.f)   # loads it; where the build failed, says why (KernelError)
        return self.kernel


def _jobs() -> dict:
    """This process's builds (a forked child starts with none: its parent's are not its own)."""
    if _state["pid"] != os.getpid():
        _state.update(pid=os.getpid(), jobs={})
    return _state["jobs"]


def kernel_if_ready(f, wait: float = WAIT):
    """The batch kernel of ``f`` (``kernel.compile_function``) if it is ready within ``wait`` seconds,
    else None while it is compiled aside; ``KernelError`` where it cannot be built."""
    from legopt.solving.kernel import KernelError
    with _lock:
        jobs = _jobs()
        job = jobs.get(f)
        if job is None:
            try:
                job = jobs[f] = _Build(f)
            except KernelError as err:          # no compiler: said once per function, not searched for again
                job = jobs[f] = err
    if isinstance(job, KernelError):
        raise job
    return job.result(wait)


def wait() -> None:
    """Block until every kernel build this process started has finished (and count it)."""
    with _lock:
        pending = list(_jobs().values())
    for job in pending:
        try:
            if isinstance(job, _Build):
                job.result(None)
        except Exception:          # a failed build says why to the caller that asks for it
            pass

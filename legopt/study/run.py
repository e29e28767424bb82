"""Running a study's tasks: on a local process pool over all cores, or on a Dask cluster.

``run_task`` is what a worker executes.  Each worker keeps the problems and transcriptions it has
built (``_CACHE``, keyed by the task's problem; the NLP and kernels of a structure in
``legopt.solving.builds``), so a solver is built once per worker and structure, not once per task.
Tasks travel in batches sized from their measured duration (``Batches``), so a round trip costs
little against the work; results come back batch by batch and go through
``legopt.study.results``, which commits each one before the next is counted.
"""
from __future__ import annotations

import os
import time
import traceback
from collections import OrderedDict
from collections.abc import Iterable, Iterator
from contextlib import contextmanager

from legopt import _signals
from legopt.errors import LegError, ProblemError, WorkerLost
from legopt.study.scheduler import CLIENT_S
from legopt.study.spec import Task

CACHE_SIZE = 64
_CACHE: "OrderedDict[str, tuple]" = OrderedDict()


def _prepared(task: Task):
    """The task's Problem and (for a solve) its transcription, built once per worker and problem."""
    from legopt.problem.schema import parse
    from legopt.solving.nlp import transcribe
    key = task.problem_key()
    hit = _CACHE.get(key)
    if hit is None:
        problem = parse(task.document, name=task.name, source=task.source)
        tr = transcribe(problem) if task.kind == "solve" and problem.free and not problem.ranges else None
        hit = (problem, tr)
        _CACHE[key] = hit
        if len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return hit


def run_task(task: Task) -> dict:
    """One task, on whichever worker runs it: a row of the results table (status, σ_max, the
    optimum, iterations, time) and, when solved, its params.yaml text.  A task that fails is a row
    with its status and reason, never an exception."""
    t0 = time.perf_counter()
    row = {"task": task.id, **{k: v for k, v in task.values.items()}, "worker": f"{os.uname().nodename}:{os.getpid()}"}
    try:
        problem, tr = _prepared(task)
        if task.kind == "evaluate" or not problem.free:
            from legopt.solving.evaluate import evaluate
            from legopt.solving.exchange import evaluate_over_box
            ev = evaluate_over_box(problem) if problem.ranges else evaluate(problem)     # over ranges: the whole box
            row |= {"status": "evaluated", "sigma_max": ev.sigma_max, "iterations": 0}
            params = None
        else:
            import yaml

            from legopt.output.params import params_document
            from legopt.solving.strategy import solve
            if problem.ranges:                     # the exchange method: the worst over the whole box
                from legopt.solving.exchange import solve_ranges
                sol = solve_ranges(problem, starts=task.starts, seed=task.seed)
            else:
                sol = solve(problem, starts=task.starts, seed=task.seed, transcription=tr)
            row |= {"status": sol.status, "sigma_max": sol.sigma_max, "iterations": sol.best.iterations,
                    **{f"optimum.{k}": v for k, v in sol.values.items()}}
            params = yaml.safe_dump(params_document(sol), sort_keys=False)
    except (ProblemError, LegError, ValueError, ArithmeticError) as err:
        if interrupted(err):
            raise KeyboardInterrupt from None
        row |= {"status": "error", "sigma_max": float("nan"), "iterations": 0,
                "reason": " ".join(str(err).split())[:300] or type(err).__name__}
        params = None
    except Exception as err:                       # a bug, not an input: kept with its type and place
        if interrupted(err):
            raise KeyboardInterrupt from None      # not a result: the task is computed again on resume
        where = traceback.extract_tb(err.__traceback__)[-1]
        row |= {"status": "error", "sigma_max": float("nan"), "iterations": 0,
                "reason": f"{type(err).__name__} at {os.path.basename(where.filename)}:{where.lineno}: {str(err)[:200]}"}
        params = None
    row["seconds"] = time.perf_counter() - t0
    return {"row": row, "params": params}


def interrupted(err: BaseException) -> bool:
    """Whether ``err`` came of a signal: CasADi turns a ``KeyboardInterrupt`` raised inside one of
    its calls into another exception (seen: NotImplementedError from _horzcat), which must not
    become a failed task's row."""
    seen = 0
    while err is not None and seen < 20:
        if isinstance(err, KeyboardInterrupt):
            return True
        err, seen = err.__cause__ or err.__context__, seen + 1
    return _signals.received() is not None


def run_on_worker(task: Task) -> dict:
    """``run_task`` in a worker that shares the machine with others (a local pool's process, a Dask
    worker): batch kernels there run on one thread (``kernel.default_threads``): each worker holds a
    core already."""
    from legopt.solving import kernel
    with kernel.default_threads(1):
        return run_task(task)


def run_batch(tasks: list[Task]) -> list[dict]:
    """Several tasks in turn on one worker (one round trip for all of them), each result with the
    worker's build counts after it (``legopt.solving.builds``: what this worker has compiled and
    built so far, for counting, not for the table)."""
    from legopt.solving import builds
    out = []
    with heap_kept():
        for t in tasks:
            r = run_on_worker(t)
            r["builds"] = builds.counts()
            out.append(r)
    return out


M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3        # glibc's mallopt parameters (malloc.h)
MMAP_DEFAULT = 128 * 1024                          # glibc's M_MMAP_THRESHOLD before any adjustment
HEAP_MMAP, HEAP_TRIM = 32 << 20, 64 << 20          # where glibc's own adjustment tops out on 64 bits


@contextmanager
def heap_kept() -> Iterator[None]:
    """A batch with the heap a solve expects, in a worker whose environment fixes glibc's trim
    threshold (Dask's nanny starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536``).  A fixed
    threshold turns glibc's own adjustment off, so every buffer over 128 KiB that a solve allocates
    is mapped and unmapped afresh, page faults and all: Dask workers ran the benchmark's tasks ~20 %
    slower than the local pool's.  For the batch the thresholds are where glibc's adjustment would
    take them (32 MiB mapped, 64 MiB trimmed); after it the worker's own are put back and its free
    memory handed back to the system (``malloc_trim``), which is what the setting is for.  Elsewhere
    (no such variable, not glibc) nothing is changed."""
    trim = os.environ.get("MALLOC_TRIM_THRESHOLD_")
    libc = _glibc() if trim is not None else None
    if libc is None:
        yield
        return
    mmap = os.environ.get("MALLOC_MMAP_THRESHOLD_", MMAP_DEFAULT)
    libc.mallopt(M_MMAP_THRESHOLD, HEAP_MMAP)
    libc.mallopt(M_TRIM_THRESHOLD, HEAP_TRIM)
    try:
        yield
    finally:
        libc.mallopt(M_MMAP_THRESHOLD, _whole(mmap, MMAP_DEFAULT))
        libc.mallopt(M_TRIM_THRESHOLD, _whole(trim, HEAP_TRIM))
        libc.malloc_trim(0)


def _whole(text: object, default: int) -> int:
    try:
        return int(str(text))
    except ValueError:
        return default


def _glibc():
    """The C library, if it is glibc (it has ``mallopt`` and ``malloc_trim``); else None."""
    import ctypes
    try:
        libc = ctypes.CDLL(None)
        libc.mallopt.argtypes, libc.malloc_trim.argtypes = (ctypes.c_int, ctypes.c_int), (ctypes.c_size_t,)
        return libc
    except (OSError, AttributeError):
        return None


def warm(first: Task | None = None) -> dict:
    """Import what a solve uses and build ``first``'s problem (its NLP, and for a multi-start solve
    the screening of starting points and its kernel, kept in the worker's caches), so that the
    worker's first task pays for its solve, not for Python's imports or for building its structure;
    returns the worker's name and what it has built (``legopt.solving.builds``).  A ``first`` that
    fails to build is left to its task, which reports it as a row; a signal is not such a failure."""
    import legopt.output.params  # noqa: F401
    import legopt.problem.schema  # noqa: F401
    import legopt.solving.nlp  # noqa: F401
    import legopt.solving.strategy  # noqa: F401
    if first is not None:
        from legopt.solving import kernel
        try:
            with kernel.default_threads(1):
                problem, tr = _prepared(first)
                if tr is not None and first.starts > 1:       # the screening of starting points, and its kernel
                    import numpy as np

                    from legopt.solving.seeding import screen
                    screen(problem, np.full((1, len(problem.free)), 0.5))
        except Exception as err:       # noqa: BLE001 — the task itself says what is wrong with it
            if interrupted(err):
                raise KeyboardInterrupt from None
    from legopt.solving import builds
    return {"worker": f"{os.uname().nodename}:{os.getpid()}", "builds": builds.counts()}


TARGET_BATCH_S = 0.25      # a batch's aim in seconds of work: long against a round trip, short against a commit
IN_FLIGHT = 2              # batches per worker in flight: one running, one waiting at the worker


class Batches:
    """The tasks in batches sized from their measured duration: one task each until the first results
    come back, then as many as take about ``TARGET_BATCH_S`` by the median of the last ``WINDOW``
    tasks' seconds (a worker's first task, which builds its solver, counts for no more than one),
    never so many that a worker would wait while another holds the rest (at most the remaining tasks
    shared over the batches in flight)."""

    WINDOW = 256

    def __init__(self, tasks: Iterable[Task], workers: int, target: float = TARGET_BATCH_S) -> None:
        from collections import deque
        self.todo = deque(tasks)
        self.workers, self.target = max(1, workers), target
        self.seconds: deque[float] = deque(maxlen=self.WINDOW)
        self.sizes: list[int] = []

    def __bool__(self) -> bool:
        return bool(self.todo)

    def size(self) -> int:
        if not self.seconds:
            return 1
        import statistics
        typical = max(statistics.median(self.seconds), 1e-6)
        share = -(-len(self.todo) // (IN_FLIGHT * self.workers))       # ceil: the tail spread over every worker
        return max(1, min(round(self.target / typical), share))

    def take(self) -> list[Task]:
        n = min(self.size(), len(self.todo))
        self.sizes.append(n)
        return [self.todo.popleft() for _ in range(n)]

    def done(self, results: list[dict]) -> None:
        self.seconds.extend(float(r["row"].get("seconds", 0.0)) for r in results)


class Local:
    """``workers`` local processes (spawned: CasADi and forked threads do not mix), started and warmed
    (``warm``: imports, and the first task's structure built) on entry, before the first task is
    handed out; ``run`` feeds them batches (``Batches``) and yields the results of each as it comes
    back; each process keeps what it built.  One worker runs the tasks in this process instead,
    handing them back about ``TARGET_BATCH_S`` of work at a time (a commit costs ~25 ms of fsyncs,
    whatever its size).  On exit the processes end; a stop does not wait for the tasks in flight:
    their workers end when this process does (``_signals.worker``), and their results would not be
    committed anyway."""

    def __init__(self, workers: int, first: Task | None = None) -> None:
        self.workers, self.first = max(1, workers), first
        self.pool = None
        self.finished = False
        self.warmed: list[dict] = []          # each process's ``warm`` once it is up: name, builds

    def __enter__(self) -> Local:
        if self.workers == 1:
            self.warmed = [warm(self.first)]
            return self
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor
        ctx = mp.get_context("spawn")
        ready = ctx.Queue()
        self.pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx, initializer=start_worker,
                                        initargs=(os.getpid(), self.first, ready))
        try:
            self._wait_until_warm(ready)
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def _wait_until_warm(self, ready) -> None:
        """Every process started and warm: each says so on ``ready`` once ``start_worker`` is done;
        a no-op job per worker makes the pool start them all now.  A process that dies meanwhile
        (killed, out of memory, its initializer failed) breaks the pool, which then refuses a job:
        asked every 0.1 s, since the no-op jobs may all have gone to a process that is up already."""
        import queue
        from concurrent.futures.process import BrokenProcessPool
        try:
            for _ in range(self.workers):
                self.pool.submit(os.getpid)
            while len(self.warmed) < self.workers:
                try:
                    self.warmed.append(ready.get(timeout=0.1))
                except queue.Empty:
                    self.pool.submit(os.getpid)              # BrokenProcessPool once a process has died
        except BrokenProcessPool:
            raise WorkerLost("a local worker process ended abruptly while it started (killed, or out of memory)") from None
        ready.close()

    def __exit__(self, *exc) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=self.finished, cancel_futures=True)
            self.pool = None

    def run(self, tasks: Iterable[Task], batches: Batches | None = None) -> Iterator[list[dict]]:
        tasks = list(tasks)
        if self.pool is None:
            yield from _in_process(tasks)
            self.finished = True
            return
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool
        plan = batches or Batches(tasks, self.workers)
        flying: set = set()
        try:
            while plan or flying:
                while plan and len(flying) < IN_FLIGHT * self.workers:
                    flying.add(self.pool.submit(run_batch, plan.take()))
                done, flying = wait(flying, return_when=FIRST_COMPLETED)
                arrived = [r for f in done for r in f.result()]      # every batch back by now: one commit
                plan.done(arrived)
                yield arrived
        except BrokenProcessPool:
            raise WorkerLost("a local worker process ended abruptly (killed, or out of memory) with tasks in hand") from None
        self.finished = True


def _in_process(tasks: list[Task]) -> Iterator[list[dict]]:
    pending, spent = [], 0.0
    for t in tasks:
        pending.append(run_task(t))
        spent += pending[-1]["row"]["seconds"]
        if spent >= TARGET_BATCH_S:
            yield pending
            pending, spent = [], 0.0
    if pending:
        yield pending


def run_local(tasks: Iterable[Task], workers: int, *, batches: Batches | None = None) -> Iterator[list[dict]]:
    """Batches of results as they come back from ``workers`` local processes (``Local``), started
    and warmed first."""
    tasks = list(tasks)
    with Local(workers, tasks[0] if tasks else None) as local:
        yield from local.run(tasks, batches)


def start_worker(parent: int, first: Task | None = None, ready=None) -> None:
    """A local pool's process, before its first task: it ends with its parent (``_signals.worker``),
    has imported what a solve uses and built the first task's structure (``warm``), and says so on
    ``ready``."""
    _signals.worker(parent)
    warmed = warm(first)
    if ready is not None:
        ready.put(warmed)


class Cluster:
    """The Dask cluster at ``address``: connected and each of its workers warmed (``warm``: imports,
    and the first task's structure built, as a task pinned to it) on entry, before the first task
    is handed out; ``run`` feeds them batches (``Batches``, sized for the workers the cluster has)
    through ``Client.submit`` and yields the results of the batches finished by then together.  A worker that dies has its batches run
    elsewhere (Dask's own rescheduling); the client reconnects to none of it by hand."""

    def __init__(self, address: str, first: Task | None = None, *, connect_timeout: float = CLIENT_S) -> None:
        self.address, self.first, self.connect_timeout = address, first, connect_timeout
        self.client = None
        self.workers = 1
        self.warmed: list[dict] = []          # each worker's ``warm``: name, builds

    def __enter__(self) -> Cluster:
        try:
            from distributed import Client
        except ImportError:
            raise ProblemError("run_study", "scheduler", self.address, "needs Dask: pip install 'legopt[dask]'",
                               argument="scheduler") from None
        try:
            self.client = Client(self.address, timeout=self.connect_timeout)
        except (OSError, TimeoutError, ValueError) as err:
            raise ProblemError("run_study", "scheduler", self.address, f"no Dask scheduler answered ({type(err).__name__})",
                               argument="scheduler") from None
        try:
            # as a task on each worker, not Client.run (which runs on the worker's event loop and would
            # hold its heartbeats for as long as a large leg takes to build); a worker that leaves
            # meanwhile has its warm-up run elsewhere rather than waited for
            addresses = list(self.client.scheduler_info().get("workers", {}))
            self.warmed = self.client.gather([self.client.submit(warm, self.first, workers=[a], allow_other_workers=True,
                                                                 pure=False) for a in addresses])
            self.workers = len(addresses) or 1
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None

    def run(self, tasks: Iterable[Task], batches: Batches | None = None) -> Iterator[list[dict]]:
        from distributed import as_completed
        client, workers = self.client, self.workers
        plan = batches or Batches(tasks, workers)
        first = [client.submit(run_batch, plan.take(), pure=False) for _ in range(IN_FLIGHT * workers) if plan]
        flying = as_completed(first, loop=client.loop)      # this client's loop, not the default client's
        for done in flying.batches():                                # every batch back by now: one commit
            arrived = [r for f in done for r in f.result()]
            plan.done(arrived)
            yield arrived
            while plan and flying.count() < IN_FLIGHT * workers:
                flying.add(client.submit(run_batch, plan.take(), pure=False))


def run_dask(tasks: Iterable[Task], address: str, *, connect_timeout: float = CLIENT_S,
             batches: Batches | None = None) -> Iterator[list[dict]]:
    """Batches of results as they come back from the Dask cluster at ``address`` (``Cluster``), its
    workers warmed first."""
    tasks = list(tasks)
    with Cluster(address, tasks[0] if tasks else None, connect_timeout=connect_timeout) as cluster:
        yield from cluster.run(tasks, batches)


def engine(workers: int | None, scheduler: str | None, first: Task | None = None) -> Local | Cluster:
    """Where a study's tasks run, as a context manager that starts and warms it (``first``: the task
    whose structure every worker builds before the first task is handed out): the Dask cluster at
    ``scheduler``, else ``workers`` local processes (default: every core)."""
    if scheduler:
        return Cluster(scheduler, first)
    return Local(workers or os.cpu_count() or 1, first)

"""A study from its file to its results folder: expand, skip what is done, run the rest on the
chosen engine, commit results a batch at a time as they arrive, and summarise."""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from legopt._signals import deferred
from legopt.output.files import exclusive
from legopt.study.results import Results
from legopt.study.run import engine
from legopt.study.scheduler import checked
from legopt.study.spec import Study


@dataclass(frozen=True)
class Outcome:
    study: Study
    folder: Path
    skipped: int              # finished before this run
    computed: int             # finished in this run
    seconds: float            # from the first task handed out to the last result committed (not the workers'
                              # start-up, not the summary)
    results: Results

    @property
    def rate(self) -> float:
        return self.computed / self.seconds if self.seconds > 0 else 0.0


def run_study(study: Study, out: Path, *, workers: int | None = None, scheduler: str | None = None,
              force: bool = False, progress: Callable[[dict | None, int, int], None] | None = None,
              cancelled: Callable[[], bool] | None = None) -> Outcome:
    """Run every task of ``study`` not yet in ``out``'s results, holding ``out``'s lock for the whole
    run (a second run on it is refused before any work).  A ``scheduler`` is parsed and probed
    before anything is written (``scheduler.checked``).  Results are committed a batch at a time as
    they come back.  ``progress(None, done, total)`` once the results already there are read, then
    ``progress(row, done, total)`` after each task committed; ``cancelled()`` is asked as each batch
    arrives: a stop keeps what was committed, and a batch that arrives after it is not committed."""
    address = checked(scheduler) if scheduler else None
    with exclusive(Path(out)) as out, Results(out, study, force=force) as results:
        todo = results.pending()
        skipped = len(study.tasks) - len(todo)
        if progress is not None:
            progress(None, skipped, len(study.tasks))
        done, seconds = 0, 0.0
        if todo:
            with engine(workers, address, todo[0]) as running:      # workers started and warm
                t0 = time.perf_counter()
                for batch in running.run(todo):
                    if cancelled is not None and cancelled():
                        raise KeyboardInterrupt
                    commit(results, batch, progress, skipped + done)
                    done += len(batch)
                seconds = time.perf_counter() - t0      # the tasks' run: handing out, computing, committing
        from legopt.study.summary import write_summary
        write_summary(results, out)
        return Outcome(study, out, skipped, done, seconds, results)


def commit(results: Results, batch: list[dict], progress: Callable | None, before: int) -> None:
    """A batch of results committed and reported as one step: a signal that comes meanwhile takes
    effect after both, so what the command says it kept is what the folder holds."""
    with deferred():
        results.add(*batch)
        if progress is not None:
            for i, result in enumerate(batch, 1):
                progress(result["row"], before + i, len(results.study.tasks))

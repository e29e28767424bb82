"""A study's results on disk, written as tasks finish.

- ``results.csv``: one row per finished task (its variables, status, σ_max, the optimum,
  iterations, seconds, worker), rewritten through the staged door of ``legopt.output.files`` after
  every task, so it is always whole;
- ``tasks/TASK.yaml``: each solved task's params.yaml (committed before its row);
- ``computed.log``: one line per task computation that reached the table, for counting; committed
  with ``results.csv`` in the same commit, so the two agree row for row at every instant;
- ``study.json``: which study the folder holds (``owners.claim``: a folder of another study file of
  the same name, or of a solve, is refused without ``force``).

A rerun reads ``results.csv`` back through the one door (``files.read_back``) and trusts nothing in
it: each row must be one a run of this study wrote (a task of it, once; a known status; numbers that
read), else the folder is refused in one line naming the file, the row and the key.  A ``kill -9``
loses only the tasks that were in flight: their rows were never committed.
"""
from __future__ import annotations

import contextlib
import csv
import io
import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path

from legopt.errors import NO_VALUE, ProblemError
from legopt.output.files import check_destinations, commit_files, exclusive, read_back, subfolder
from legopt.output.owners import STUDY_FIGURE, claim
from legopt.study.spec import MAX_TASKS

FIXED = ("task", "status", "sigma_max", "iterations", "seconds", "worker", "reason")
STATUSES = ("solved", "failed", "infeasible", "evaluated", "error")
DONE = ("solved", "evaluated")
MAX_FIELD = 4096                   # characters in one field (a reason is cut at 300)
MAX_TABLE = MAX_TASKS * 2048       # bytes of results.csv
MAX_LOG = 64 << 20                 # bytes of computed.log (a line is about 60)
TABLE, LOG, MARK = "results.csv", "computed.log", "study.json"


def _number(text: str, *, whole: bool = False) -> float | None:
    """The number a field holds, None if it holds none (empty is a number left out: nan)."""
    if text == "":
        return math.nan
    try:
        return float(int(text)) if whole else float(text)
    except (ValueError, OverflowError):
        return None


class Results:
    """The results of ``study`` in ``folder``, read back and checked; ``add`` commits more.  Use it
    as a context manager for a run: it holds the lock of ``tasks/`` for the run."""

    def __init__(self, folder: Path, study, *, force: bool = False) -> None:
        self.folder, self.study = Path(folder), study
        claim(self.folder, "study", study.name, identity=study.identity, force=force)
        check_destinations(self.folder, (TABLE, LOG, MARK, "summary.md", *(f"{STUDY_FIGURE}{v.name}.png" for v in study.variables)))
        self.tasks = subfolder(self.folder, "tasks")
        self.rows: dict[str, dict] = self._read_table(force)
        self.log: list[str] = self._read_log()
        held = self._held()
        if held != study.held() or force:
            text = json.dumps(study.held()) + "\n"
            commit_files(self.folder, (MARK,), lambda d: (d / MARK).write_text(text, encoding="utf-8"))
        self._locks = contextlib.ExitStack()

    def __enter__(self) -> Results:
        self._locks.enter_context(exclusive(self.tasks))
        return self

    def __exit__(self, *exc) -> None:
        self._locks.close()

    # -- reading back ---------------------------------------------------------------------------------

    def _held(self) -> dict | None:
        path = self.folder / MARK
        if not path.exists():
            return None
        try:
            doc = json.loads(read_back(path, limit=1 << 16))
        except (ValueError, RecursionError):
            return None
        return doc if isinstance(doc, dict) else None

    def _read_table(self, force: bool) -> dict[str, dict]:
        path = self.folder / TABLE
        if not (path.exists() or path.is_symlink()):
            return {}
        text = read_back(path, limit=MAX_TABLE)
        known = {t.id for t in self.study.tasks}
        reader = csv.DictReader(io.StringIO(text, newline=""))
        rows: dict[str, dict] = {}
        try:
            header = reader.fieldnames or []
            missing = [k for k in ("task", "status", "sigma_max") if k not in header]
            if missing:
                raise ProblemError(str(path), "header", ",".join(header)[:120], f"has no column {missing[0]!r}; not a table legopt wrote")
            for raw in reader:
                row = self._row(raw, reader.line_num, path)
                if row["task"] not in known:
                    if force:                      # another study took the folder: its rows go
                        continue
                    raise self._bad(path, reader.line_num, "task", row["task"],
                                    "is not a task of this study (a row of another study file, or edited)", remedy="force")
                if row["task"] in rows:
                    raise self._bad(path, reader.line_num, "task", row["task"], "is in the table twice")
                rows[row["task"]] = row
        except csv.Error as err:
            raise ProblemError(str(path), f"line {reader.line_num}", NO_VALUE, f"is not CSV legopt wrote: {err}") from None
        return rows

    @staticmethod
    def _bad(path: Path, line: int, key: str, value: object, why: str, remedy: str | None = None) -> ProblemError:
        return ProblemError(str(path), f"line {line}: {key}", value,
                            f"{why}; remove the row (its task is computed again) or the file", remedy=remedy)

    def _row(self, raw: Mapping, line: int, path: Path) -> dict:
        """One row of results.csv as legopt wrote it, else a ``ProblemError`` naming the line and key."""
        if None in raw or None in raw.values():
            raise self._bad(path, line, "(row)", NO_VALUE, "has another number of fields than the header")
        for k, v in raw.items():
            if len(v) > MAX_FIELD:
                raise self._bad(path, line, k, NO_VALUE, f"is {len(v):,} characters long; legopt writes at most {MAX_FIELD:,}")
        if raw["status"] not in STATUSES:
            raise self._bad(path, line, "status", raw["status"], f"must be one of {', '.join(STATUSES)}")
        sigma = _number(raw["sigma_max"])
        if sigma is None or (raw["status"] in DONE and not math.isfinite(sigma)):
            raise self._bad(path, line, "sigma_max", raw["sigma_max"], "must be a number" + (" (the task is done)" if raw["status"] in DONE else ""))
        for k in ("iterations", "seconds", *(k for k in raw if k.startswith("optimum."))):
            if k in raw and _number(raw[k], whole=(k == "iterations")) is None:
                raise self._bad(path, line, k, raw[k], "must be a number" if k != "iterations" else "must be a whole number")
        return dict(raw)

    def _read_log(self) -> list[str]:
        path = self.folder / LOG
        if not (path.exists() or path.is_symlink()):
            return []
        lines = read_back(path, limit=MAX_LOG).splitlines()
        for i, line in enumerate(lines, 1):
            try:
                ok = isinstance(json.loads(line).get("task"), str)
            except (ValueError, AttributeError, RecursionError):
                ok = False
            if not ok:
                raise ProblemError(str(path), f"line {i}", NO_VALUE, "is not a line legopt wrote ({\"task\": …}); remove the file")
        return lines

    # -- writing --------------------------------------------------------------------------------------

    def pending(self):
        return [t for t in self.study.tasks if t.id not in self.rows]

    def columns(self, rows: Mapping[str, dict] | None = None) -> list[str]:
        variables = [v.name for v in self.study.variables]
        optimum = sorted({k for r in (rows or self.rows).values() for k in r if k.startswith("optimum.")})
        return ["task", *variables, "status", "sigma_max", *optimum, "iterations", "seconds", "worker", "reason"]

    def _csv(self, rows: Mapping[str, dict], new: Iterable[dict] = ()) -> str:
        """The table's text, rows in the study's order.  Each row is encoded once for the columns it
        was encoded with: a commit encodes its own rows (``new``) and joins the rest as they were,
        unless a new column came with it or a task came again (then all are encoded again).  Rewriting a 10,000-row table
        whole took 80 ms a commit, a third of a core on a long study's coordinator."""
        encoded = getattr(self, "_encoded", None)
        new = list(new)
        optimum = {k for r in new for k in r if k.startswith("optimum.")}
        again = any(r["task"] in self.rows for r in new)      # a task again: a column may have gone with its old row
        if encoded is None or again or not optimum <= self._optimum:
            self._optimum = {k for r in rows.values() for k in r if k.startswith("optimum.")}
            self._columns = self.columns(rows)
            self._order = {t.id: i for i, t in enumerate(self.study.tasks)}
            encoded = self._encoded = {}
        for task, row in rows.items():
            if encoded.get(task, (None,))[0] is not row:
                encoded[task] = (row, self._line(row))
        header = io.StringIO()
        csv.writer(header, lineterminator="\n").writerow(self._columns)
        return header.getvalue() + "".join(encoded[t][1] for t in sorted(rows, key=lambda t: self._order.get(t, 0)))

    def _line(self, row: Mapping) -> str:
        out = io.StringIO()
        csv.DictWriter(out, fieldnames=self._columns, extrasaction="ignore", lineterminator="\n").writerow(
            {k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()})
        return out.getvalue()

    def add(self, *results: dict) -> None:
        """Commit finished tasks (a batch as it came back): their params first, in one commit, then the
        table with their rows and the log with their lines, in one commit (the rows and the log change
        together or not at all)."""
        params = {f"{r['row']['task']}.yaml": r["params"] for r in results if r.get("params")}
        if params:                                   # a batch's params in one staged commit

            def write_params(d: Path) -> None:
                for name, text in params.items():
                    (d / name).write_text(text, encoding="utf-8")
            commit_files(self.tasks, tuple(params), write_params)
        rows = {**self.rows, **{r["row"]["task"]: r["row"] for r in results}}
        log = self.log + [json.dumps({"task": r["row"]["task"], "worker": r["row"].get("worker", "")}) for r in results]
        table, lines = self._csv(rows, (r["row"] for r in results)), "\n".join(log) + "\n"

        def write(d: Path) -> None:
            (d / TABLE).write_text(table, encoding="utf-8")
            (d / LOG).write_text(lines, encoding="utf-8")
        try:
            commit_files(self.folder, (TABLE, LOG), write)
        except BaseException:
            self._encoded = None            # encoded for rows that are not in the table: encode afresh
            raise
        self.rows, self.log = rows, log

    # -- what the table says --------------------------------------------------------------------------

    def solved(self) -> list[dict]:
        return [r for r in self.rows.values() if r["status"] == "solved"]

    def failed(self) -> list[dict]:
        return [r for r in self.rows.values() if r["status"] not in DONE]

    def best(self) -> dict | None:
        ok = [r for r in self.rows.values() if r["status"] in DONE]
        return min(ok, key=lambda r: float(r["sigma_max"])) if ok else None

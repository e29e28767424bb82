"""Exports of a solution: params.yaml, result.json, report.md, report.html and the figures, all
through the one staged door of ``legopt.output.files``."""
from __future__ import annotations

import json
from pathlib import Path

import yaml

from legopt.output.files import commit_files
from legopt.output.params import owner, params_document
from legopt.output.report import FIGURES, write_report
from legopt.problem.problem import Problem, ProblemError

FILES = ("params.yaml", "result.json", "report.md", "report.html", *FIGURES.values())


def check_destination(out: Path, problem: Problem, *, force: bool) -> None:
    """Folder ``out`` must not hold another problem's results unless ``force``."""
    held = owner(Path(out))
    if held is not None and held != problem.name and not force:
        raise ProblemError(str(out), "output folder", str(out),
                           f"holds results of problem {held!r}, not {problem.name!r}; not overwritten without force")


def write_files(sol, folder: Path) -> None:
    """Every export file into ``folder``."""
    (folder / "result.json").write_text(json.dumps(sol.as_json(), indent=2) + "\n", encoding="utf-8")
    write_report(sol, folder)
    (folder / "params.yaml").write_text(yaml.safe_dump(params_document(sol), sort_keys=False), encoding="utf-8")


def export(sol, out: Path, *, force: bool = False) -> list[Path]:
    """Write every export file into folder ``out`` at once (see ``legopt.output.files``)."""
    check_destination(Path(out), sol.problem, force=force)
    return commit_files(Path(out), FILES, lambda staging: write_files(sol, staging))

"""Exports of a solution: params.yaml, result.json, report.md, report.html and the figures.

All of them are written into a staging folder beside DIR first; only when every file is complete are
they moved into DIR, each old file set aside first and restored if any move fails.  An interrupted
export therefore leaves the previous results in DIR whole, and never a half-written file.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

import yaml

from legopt._version import __version__
from legopt.problem.problem import Problem, ProblemError
from legopt.output.report import FIGURES, write_report

FILES = ("params.yaml", "result.json", "report.md", "report.html", *FIGURES.values())


def problem_hash(text: str) -> str:
    return "sha256:" + hashlib.sha256(text.encode("utf-8")).hexdigest()


def params_document(sol) -> dict:
    p = sol.problem
    params = sol.parameters()
    return {"problem": p.name, "problem_source": p.source, "problem_hash": problem_hash(p.text),
            "legopt": __version__, "status": sol.status, "sigma_max": sol.sigma_max,
            "parameters": {n: {"value": params[n], "unit": p.unit(n), "free": n in sol.values}
                           for n in p.parameter_names if n in params}}


def _owner(out: Path) -> str | None:
    f = out / "params.yaml"
    if not f.is_file():
        return None
    try:
        return str((yaml.safe_load(f.read_text(encoding="utf-8")) or {}).get("problem"))
    except (yaml.YAMLError, AttributeError):
        return "(unreadable params.yaml)"


def check_destination(out: Path, problem: Problem, *, force: bool) -> None:
    """DIR must not hold another problem's results unless ``force``."""
    owner = _owner(Path(out))
    if owner is not None and owner != problem.name and not force:
        raise ProblemError(str(out), "--out", str(out),
                           f"holds results of problem {owner!r}, not {problem.name!r}; use --force to overwrite")


def write_files(sol, folder: Path) -> None:
    """Every export file into ``folder``."""
    (folder / "result.json").write_text(json.dumps(sol.as_json(), indent=2) + "\n", encoding="utf-8")
    write_report(sol, folder)
    (folder / "params.yaml").write_text(yaml.safe_dump(params_document(sol), sort_keys=False), encoding="utf-8")


def _commit(staging: Path, out: Path) -> None:
    """Move the staged files into ``out`` as one transaction."""
    tag = staging.name
    aside: list[tuple[Path, Path]] = []
    moved: list[Path] = []
    try:
        for name in FILES:
            if (out / name).exists():
                backup = out / f".{name}.{tag}.old"
                os.replace(out / name, backup)
                aside.append((out / name, backup))
        for name in FILES:
            os.replace(staging / name, out / name)
            moved.append(out / name)
    except BaseException:
        for f in moved:
            f.unlink(missing_ok=True)
        for original, backup in aside:
            os.replace(backup, original)
        raise
    for _, backup in aside:
        backup.unlink(missing_ok=True)


def export(sol, out: Path, *, force: bool = False) -> None:
    """Write every export file into ``out`` atomically (see the module's docstring)."""
    out = Path(out)
    check_destination(out, sol.problem, force=force)
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".legopt-staging-", dir=out))
    try:
        write_files(sol, staging)
        missing = [n for n in FILES if not (staging / n).is_file()]
        if missing:
            raise RuntimeError(f"export: staging is missing {missing}")
        _commit(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def read_params(path: Path, problem: Problem) -> dict[str, float]:
    """The parameter values of an exported params.yaml for ``problem`` (user units).  A file of
    another problem is an error; a problem file changed since the export is reported by the caller."""
    source = str(path)
    try:
        doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except OSError as err:
        raise ProblemError(source, "(file)", str(path), f"cannot be read: {err.strerror}") from None
    except yaml.YAMLError as err:
        raise ProblemError(source, "(file)", str(path), f"YAML syntax error: {getattr(err, 'problem', err)}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("parameters"), dict):
        raise ProblemError(source, "parameters", None, "not a legopt params.yaml (no parameters mapping)")
    if doc.get("problem") != problem.name:
        raise ProblemError(source, "problem", doc.get("problem"), f"is a parameter set of another problem, not {problem.name!r}")
    values = {}
    for name, entry in doc["parameters"].items():
        value = entry.get("value") if isinstance(entry, dict) else entry
        if name not in problem.parameter_names:
            raise ProblemError(source, f"parameters.{name}", value, "is not a parameter of this problem")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ProblemError(source, f"parameters.{name}.value", value, "must be a number")
        values[str(name)] = float(value)
    return values


def stale(path: Path, problem: Problem) -> bool:
    """True if the problem file has changed since this parameter set was exported."""
    doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    return doc.get("problem_hash") != problem_hash(problem.text)

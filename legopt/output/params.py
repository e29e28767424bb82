"""Parameter sets: the params.yaml that an export writes, and reading one back for a problem."""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import yaml

from legopt._version import __version__
from legopt.problem.problem import Problem, ProblemError


def problem_hash(text: str) -> str:
    return "sha256:" + hashlib.sha256(text.encode("utf-8")).hexdigest()


def params_document(sol) -> dict:
    """The params.yaml of a solution: provenance, status, and every parameter with unit and role."""
    p = sol.problem
    params = sol.parameters()
    return {"problem": p.name, "problem_source": p.source, "problem_hash": problem_hash(p.text),
            "legopt": __version__, "status": sol.status, "sigma_max": sol.sigma_max,
            "parameters": {n: {"value": params[n], "unit": p.unit(n), "free": n in sol.values}
                           for n in p.parameter_names if n in params}}


@dataclass(frozen=True)
class ParamSet:
    """A parameter set read back for a problem: its values (user units), and whether the problem
    file has changed since the set was exported."""

    path: Path
    values: dict[str, float]
    stale: bool


def _document(path: Path) -> dict:
    source = str(path)
    try:
        doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except OSError as err:
        raise ProblemError(source, "(file)", str(path), f"cannot be read: {err.strerror}") from None
    except yaml.YAMLError as err:
        raise ProblemError(source, "(file)", str(path), f"YAML syntax error: {getattr(err, 'problem', err)}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("parameters"), dict):
        raise ProblemError(source, "parameters", None, "not a legopt params.yaml (no parameters mapping)")
    return doc


def read_params(path: Path, problem: Problem) -> ParamSet:
    """The parameter values of an exported params.yaml for ``problem``.  A file of another problem,
    an unknown parameter or a value that is not a number is an error."""
    source = str(path)
    doc = _document(path)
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
    return ParamSet(Path(path), values, doc.get("problem_hash") != problem_hash(problem.text))


def owner(out: Path) -> str | None:
    """The problem whose results folder ``out`` is (from its params.yaml), or None."""
    f = Path(out) / "params.yaml"
    if not f.is_file():
        return None
    try:
        return str((yaml.safe_load(f.read_text(encoding="utf-8")) or {}).get("problem"))
    except (yaml.YAMLError, AttributeError):
        return "(unreadable params.yaml)"

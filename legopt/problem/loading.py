"""Finding and reading problem files: a bundled name or a path → YAML → ``legopt.problem.schema.parse``."""
from __future__ import annotations

from importlib import resources
from pathlib import Path

import yaml

from legopt.problem.problem import NO_VALUE, Problem, ProblemError
from legopt.problem.schema import parse


def _bundled_root():
    """The folder of bundled problems: the installed ``legopt.problems`` package (the repository's
    top-level ``problems/``, mapped there by pyproject), or that folder itself when legopt is imported
    from a source checkout that was not installed."""
    try:
        return resources.files("legopt.problems")
    except ModuleNotFoundError:
        return Path(__file__).resolve().parent.parent.parent / "problems"


def bundled_names() -> list[str]:
    """Names of the problems shipped with legopt."""
    return sorted(p.name[:-5] for p in _bundled_root().iterdir() if p.name.endswith(".yaml"))


def locate(ref: str) -> tuple[str, str, str]:
    """NAME or FILE → (name, source label, text)."""
    path = Path(ref)
    if ref.endswith((".yaml", ".yml")) or path.is_file():
        try:
            return path.stem, str(path), path.read_text(encoding="utf-8")
        except OSError as err:
            raise ProblemError(str(path), "(file)", NO_VALUE, f"cannot be read: {err.strerror}") from None
    res = _bundled_root() / f"{ref}.yaml"
    if not res.is_file():
        raise ProblemError(ref, "(problem)", NO_VALUE,
                           f"no such file and no bundled problem of that name; bundled: {', '.join(bundled_names())}")
    return ref, f"{ref}.yaml", res.read_text(encoding="utf-8")


def load(ref: str) -> Problem:
    """Load and validate a problem by bundled name or by path."""
    name, source, text = locate(ref)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "(file)"
        raise ProblemError(source, where, NO_VALUE, f"YAML syntax error: {getattr(err, 'problem', err)}") from None
    return parse(data, name=name, source=source, text=text)

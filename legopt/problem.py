"""Design problems: YAML → a validated, frozen ``Problem``.  Knows nothing of solvers or reports.

Schema (user units: degrees for angles, SI otherwise)::

    description: text
    leg: {template: three-link}
    parameters:
      NAME: 0.2                              # fixed value
      NAME: {min: 0.02, max: 0.1, init: 0.08} # free design variable (used by `legopt solve`)

Every template parameter not named keeps the template's default.  Every error is a ``ProblemError``
whose one-line message names the file, the key and the offending value.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from types import MappingProxyType

import yaml

from legopt.templates import TEMPLATES, Template


NO_VALUE = object()   # for errors where there is no value to show


class ProblemError(ValueError):
    """Bad problem input.  ``str(err)`` is one line: ``SOURCE: KEY: VALUE: why``."""

    def __init__(self, source: str, key: str, value: object, why: str) -> None:
        self.source, self.key, self.value, self.why = source, key, value, why
        shown = "" if value is NO_VALUE else f" = {value!r}"
        super().__init__(f"{source}: {key}{shown}: {why}")


TOP_KEYS = {"description", "leg", "parameters"}
FREE_KEYS = {"min", "max", "init"}


@dataclass(frozen=True)
class FreeParam:
    """A design variable with its box and starting value (user units)."""

    name: str
    low: float
    high: float
    init: float


@dataclass(frozen=True)
class Problem:
    """A validated design problem.  ``values`` holds every template parameter in user units (the
    fixed ones, and the starting value of the free ones)."""

    name: str
    source: str
    description: str
    template: Template
    values: Mapping[str, float]
    free: tuple[FreeParam, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "values", MappingProxyType(dict(self.values)))

    def si_values(self) -> dict[str, float]:
        """Every parameter in SI units (radians for angles), ready for ``template.build``."""
        return {k: v * self.template.spec(k).to_si for k, v in self.values.items()}

    def with_settings(self, settings: Mapping[str, str], *, source: str = "--set") -> "Problem":
        """The problem with ``--set KEY=VALUE`` overrides applied: each named parameter becomes fixed."""
        values = dict(self.values)
        fixed = set()
        for key, text in settings.items():
            spec = _spec(self.template, key, source, text)
            try:
                value = float(text)
            except (TypeError, ValueError):
                raise ProblemError(source, key, text, "is not a number") from None
            _check_physical(spec, value, source, key)
            values[key] = value
            fixed.add(key)
        return replace(self, values=values, free=tuple(p for p in self.free if p.name not in fixed))


def _spec(template: Template, key: str, source: str, value: object):
    try:
        return template.spec(key)
    except KeyError:
        raise ProblemError(source, key, value,
                           f"unknown parameter of template {template.name!r}; known: {', '.join(template.names)}") from None


def _number(x: object, source: str, key: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ProblemError(source, key, x, "must be a number")
    if not math.isfinite(float(x)):
        raise ProblemError(source, key, x, "must be finite")
    return float(x)


def _check_physical(spec, value: float, source: str, key: str) -> None:
    why = spec.violation(value)
    if why:
        raise ProblemError(source, key, value, f"{spec.doc} {why}")


def _parameter(template: Template, name: str, raw: object, source: str) -> tuple[float, FreeParam | None]:
    key = f"parameters.{name}"
    spec = _spec(template, name, source, raw)
    if not isinstance(raw, Mapping):
        value = _number(raw, source, key)
        _check_physical(spec, value, source, key)
        return value, None
    for k in raw:
        if k not in FREE_KEYS:
            raise ProblemError(source, f"{key}.{k}", raw[k], f"unknown key; a free parameter has {sorted(FREE_KEYS)}")
    for k in ("min", "max"):
        if k not in raw:
            raise ProblemError(source, f"{key}.{k}", NO_VALUE, "missing; a free parameter needs min and max")
    low, high = _number(raw["min"], source, f"{key}.min"), _number(raw["max"], source, f"{key}.max")
    if low > high:
        raise ProblemError(source, f"{key}.min", low, f"is greater than max = {high!r}")
    _check_physical(spec, low, source, f"{key}.min")
    _check_physical(spec, high, source, f"{key}.max")
    init = _number(raw.get("init", 0.5 * (low + high)), source, f"{key}.init")
    if not low <= init <= high:
        raise ProblemError(source, f"{key}.init", init, f"is outside [min, max] = [{low!r}, {high!r}]")
    return init, FreeParam(name, low, high, init)


def parse(data: object, *, name: str, source: str) -> Problem:
    """Validate already-loaded YAML data into a Problem."""
    if not isinstance(data, Mapping):
        raise ProblemError(source, "(top level)", type(data).__name__, "must be a mapping of keys")
    for k in data:
        if k not in TOP_KEYS:
            raise ProblemError(source, str(k), data[k], f"unknown key; known: {', '.join(sorted(TOP_KEYS))}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ProblemError(source, "description", description, "must be text")
    leg = data.get("leg")
    if not isinstance(leg, Mapping):
        raise ProblemError(source, "leg", leg if leg is not None else NO_VALUE, "must be a mapping such as {template: three-link}")
    for k in leg:
        if k != "template":
            raise ProblemError(source, f"leg.{k}", leg[k], "unknown key; known: template")
    tname = leg.get("template")
    if tname not in TEMPLATES:
        raise ProblemError(source, "leg.template", tname if tname is not None else NO_VALUE,
                           f"unknown template; known: {', '.join(TEMPLATES)}")
    template = TEMPLATES[tname]
    params = data.get("parameters", {}) or {}
    if not isinstance(params, Mapping):
        raise ProblemError(source, "parameters", params, "must be a mapping of name: value")
    values = template.defaults()
    free = []
    for pname, raw in params.items():
        value, fp = _parameter(template, str(pname), raw, source)
        values[str(pname)] = value
        if fp is not None:
            free.append(fp)
    return Problem(name=name, source=source, description=description.strip(), template=template,
                   values=values, free=tuple(free))


def _bundled_root():
    """The folder of bundled problems: the installed ``legopt.problems`` package (the repository's
    top-level ``problems/``, mapped there by pyproject), or that folder itself when legopt is imported
    from a source checkout that was not installed."""
    try:
        return resources.files("legopt.problems")
    except ModuleNotFoundError:
        return Path(__file__).resolve().parent.parent / "problems"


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
    return parse(data, name=name, source=source)

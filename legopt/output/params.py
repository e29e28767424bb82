"""Parameter sets: the params.yaml that an export writes, and reading one back for a problem."""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path


from legopt._version import __version__
from legopt.output.files import read_back
from legopt.problem.problem import Problem
from legopt.errors import NO_VALUE, ProblemError
from legopt.problem.yamlread import MAX_BYTES, read_yaml


def problem_hash(text: str) -> str:
    return "sha256:" + hashlib.sha256(text.encode("utf-8")).hexdigest()


def problem_identity(problem: Problem) -> str:
    """What a parameter set's values mean, hashed: the leg (the template, or the URDF's text, an
    MJCF's text with the files it includes, and the chain taken from it; parts, rotors, rig) and the free parameters with their units.  A renamed
    copy of a problem has the same identity; so does one whose fixed values, scenarios, boxes or
    constraints were edited (the set still applies, and says what differs); another leg, or other
    design variables, does not."""
    t = problem.template
    robot = getattr(t, "robot", None)
    text = lambda ex: None if ex is None else ex.text
    what = {"template": t.name, "leg": t.doc,
            "urdf": None if robot is None else (robot.digest or problem_hash(Path(robot.path).read_text(encoding="utf-8", errors="replace"))),
            "parts": [[ps.link, ps.kind, text(ps.mass), [text(x) for x in ps.at], [text(x) for x in ps.to or ()], text(ps.radius)]
                      for ps in problem.parts],
            "rotors": [[r.name, r.housed_in, text(r.gear), [[j, text(c)] for j, c in r.rates], text(r.inertia),
                        r.axis if r.axis is None or isinstance(r.axis, str) else [text(x) for x in r.axis]] for r in problem.rotors],
            "rig": problem.rig, "free": sorted([f.name, problem.unit(f.name)] for f in problem.free)}
    return problem_hash(json.dumps(what, sort_keys=True, default=str))


def params_document(sol) -> dict:
    """The params.yaml of a solution: provenance (the problem's name, where it came from, its text's
    hash and its identity, ``problem_identity``), status, and every parameter with unit and role; a
    parameter that the scenarios vary is stored with its value in each scenario."""
    p = sol.problem
    params = sol.parameters()
    entries = {}
    for n in p.parameter_names:
        if n not in params:
            continue
        value = {"scenarios": params[n]} if isinstance(params[n], list) else {"value": params[n]}
        entries[n] = value | {"unit": p.unit(n), "free": n in sol.values}
    return {"problem": p.name, "problem_source": p.source, "problem_path": p.path, "problem_hash": problem_hash(p.text),
            "problem_identity": problem_identity(p), "legopt": __version__, "status": sol.status,
            "sigma_max": sol.sigma_max, "parameters": entries}


def _agree(a, b) -> bool:
    """Two exported or used values (a number or a list per scenario) agree to rounding."""
    a, b = (x if isinstance(x, (list, tuple)) else [x] for x in (a, b))
    return len(a) == len(b) and all(math.isclose(float(x), float(y), rel_tol=1e-12, abs_tol=1e-15) for x, y in zip(a, b))


def _shown(v, unit: str) -> str:
    text = "[" + ", ".join(f"{x:g}" for x in v) + "]" if isinstance(v, (list, tuple)) else f"{v:g}"
    return f"{text} {unit}".rstrip()


@dataclass(frozen=True)
class ParamSet:
    """A parameter set read back for a problem: the exported values that are one number, those per
    scenario, and whether the problem file's text has changed since the set was exported.  What it
    applies is the design: the exported values of the problem's free parameters (``design``); the
    problem's own fixed values and scenarios stand, and ``differences`` says where they differ from
    the export."""

    path: Path
    values: dict[str, float]
    scenarios: dict[str, tuple[float, ...]]
    stale: bool

    def design(self, problem: Problem) -> dict[str, float]:
        """The exported values of ``problem``'s free parameters (those the set holds)."""
        return {f.name: self.values[f.name] for f in problem.free if f.name in self.values}

    def fixed(self, problem: Problem) -> Problem:
        """``problem`` with its free parameters fixed at the exported design; everything else as the
        problem file says."""
        return problem.with_settings(self.design(problem), source=str(self.path))

    def start(self, problem: Problem) -> Problem:
        """``problem`` with its free parameters starting from the exported design."""
        return problem.with_values(self.design(problem))

    def differences(self, problem: Problem) -> list[str]:
        """One line per exported parameter that the problem does not take from the set, whose value
        in the problem (at the exported design) differs from the export: what was exported, what is
        used; a free parameter the set does not hold keeps its start."""
        design = self.design(problem)
        used = problem.parameter_values(design)
        out = []
        for name, exported in list(self.values.items()) + [(n, list(v)) for n, v in self.scenarios.items()]:
            if name in design:
                continue
            unit = problem.unit(name)
            if name not in used:
                out.append(f"{self.path}: {name} was exported as {_shown(exported, unit)}; this problem has no such parameter")
            elif not _agree(exported, used[name]):
                out.append(f"{self.path}: {name} was exported as {_shown(exported, unit)}; "
                           f"the problem file's {_shown(used[name], unit)} is used")
        out += [f"{self.path}: {f.name} is free here and not in the parameter set; its start {f.init:g} is used"
                for f in problem.free if f.name not in design]
        if not out and self.stale:
            out.append(f"{self.path}: {problem.source} has changed since this parameter set was exported (no parameter it sets differs)")
        return out


def _document(path: Path) -> dict:
    """A params.yaml read back through the one door (its folder's interrupted commit finished first,
    bounded, a regular file; the user may name it through a link), with the limits of a problem file."""
    source = str(path)
    doc = read_yaml(read_back(Path(path), limit=MAX_BYTES, links=True), source)
    if not isinstance(doc, dict) or not isinstance(doc.get("parameters"), dict):
        raise ProblemError(source, "parameters", None, "not a legopt params.yaml (no parameters mapping)")
    return doc


def _number(value: object, source: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ProblemError(source, key, value, "must be a finite number")
    return float(value)


def _check_owner(doc: dict, problem: Problem, source: str, force: bool) -> None:
    """The set must be ``problem``'s, by identity (a set written before sets named their problem by
    content: by name), unless ``force``."""
    ident = doc.get("problem_identity")
    same = ident == problem_identity(problem) if ident is not None else doc.get("problem") == problem.name
    if not same and not force:
        where = doc.get("problem_path") or doc.get("problem_source")
        raise ProblemError(source, "problem", doc.get("problem"),
                           f"is a parameter set of another problem (exported from {where}): its leg or free parameters "
                           f"differ from those of {problem.source}; not applied without force", remedy="force")


def read_params(path: Path, problem: Problem, *, force: bool = False) -> ParamSet:
    """The parameter values of an exported params.yaml for ``problem``: a set of another problem
    (``problem_identity``) is refused unless ``force``; a value that is not a number is an error."""
    source = str(path)
    doc = _document(path)
    _check_owner(doc, problem, source, force)
    values, scenarios = {}, {}
    for name, entry in doc["parameters"].items():
        key = f"parameters.{name}"
        if isinstance(entry, dict) and "scenarios" in entry:
            column = entry["scenarios"]
            if not isinstance(column, list) or not column:
                raise ProblemError(source, f"{key}.scenarios", column, "must be a non-empty list of numbers")
            scenarios[str(name)] = tuple(_number(v, source, f"{key}.scenarios") for v in column)
        else:
            values[str(name)] = _number(entry.get("value") if isinstance(entry, dict) else entry, source, f"{key}.value")
    return ParamSet(Path(path), values, scenarios, doc.get("problem_hash") != problem_hash(problem.text))

"""Exports of a solution: ``result.json`` and a reloadable ``params.yaml``, written atomically."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import yaml

from legopt.files import atomic_text
from legopt.problem import ProblemError


def problem_hash(text: str) -> str:
    return "sha256:" + hashlib.sha256(text.encode("utf-8")).hexdigest()


def params_document(sol) -> dict:
    p = sol.problem
    params = sol.parameters()
    return {"problem": p.name, "problem_source": p.source, "problem_hash": problem_hash(p.text),
            "status": sol.status, "sigma_max": sol.sigma_max,
            "parameters": {n: {"value": params[n], "unit": p.unit(n), "free": n in sol.values}
                           for n in p.parameter_names if n in params}}


def export(sol, out: Path, *, force: bool = False) -> None:
    """Write result.json and params.yaml into ``out``.  A folder holding another problem's results is
    left alone unless ``force``."""
    out = Path(out)
    previous = out / "params.yaml"
    if previous.is_file() and not force:
        try:
            owner = (yaml.safe_load(previous.read_text(encoding="utf-8")) or {}).get("problem")
        except yaml.YAMLError:
            owner = "(unreadable)"
        if owner != sol.problem.name:
            raise ProblemError(str(out), "--out", str(out),
                               f"holds results of problem {owner!r}, not {sol.problem.name!r}; use --force to overwrite")
    atomic_text(out / "result.json", json.dumps(sol.as_json(), indent=2) + "\n")
    atomic_text(out / "params.yaml", yaml.safe_dump(params_document(sol), sort_keys=False))

"""Record, or compare against a record, the numbers of `legopt evaluate NAME --json` and
`legopt solve NAME --json` for every bundled problem (timings left out).

    python scripts/compare_outputs.py record before.json     # on one commit
    python scripts/compare_outputs.py compare before.json    # on another: exit 1 on any difference

Numbers must agree to ``--rtol`` (default 1e-12 relative, 1e-15 absolute); every other value exactly.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys

TIMINGS = {"solve_seconds", "build_seconds", "seconds"}


def run(*args: str) -> dict | None:
    r = subprocess.run([sys.executable, "-m", "legopt", *args, "--json"], capture_output=True, text=True)
    if not r.stdout.strip():
        return {"exit": r.returncode, "stderr": r.stderr.strip().splitlines()[-1:] if r.stderr else []}
    return {"exit": r.returncode, "out": json.loads(r.stdout)}


def names() -> list[str]:
    out = subprocess.run([sys.executable, "-m", "legopt", "list"], capture_output=True, text=True, check=True).stdout
    return [line.split()[0] for line in out.splitlines() if line.strip()]


def record() -> dict:
    rec = {}
    for n in names():
        rec[f"evaluate {n}"] = run("evaluate", n)
        rec[f"solve {n}"] = run("solve", n)
        print(f"recorded {n}", file=sys.stderr)
    return rec


def diff(a, b, path: str, rtol: float, out: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k in TIMINGS:
                continue
            if k not in a or k not in b:
                out.append(f"{path}.{k}: only in {'after' if k not in a else 'before'}")
            else:
                diff(a[k], b[k], f"{path}.{k}", rtol, out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{path}: length {len(a)} before, {len(b)} after")
        for i, (x, y) in enumerate(zip(a, b)):
            diff(x, y, f"{path}[{i}]", rtol, out)
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        if not math.isclose(a, b, rel_tol=rtol, abs_tol=1e-15):
            out.append(f"{path}: {a!r} before, {b!r} after")
    elif a != b:
        out.append(f"{path}: {a!r} before, {b!r} after")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("record", "compare"))
    ap.add_argument("file")
    ap.add_argument("--rtol", type=float, default=1e-12)
    args = ap.parse_args()
    now = record()
    if args.mode == "record":
        with open(args.file, "w") as f:
            json.dump(now, f, indent=1)
        return 0
    with open(args.file) as f:
        before = json.load(f)
    out: list[str] = []
    diff(before, now, "", args.rtol, out)
    for line in out:
        print(line)
    print(f"{len(now)} runs compared: {len(out)} differences (rtol {args.rtol:g})")
    return 1 if out else 0


if __name__ == "__main__":
    sys.exit(main())

"""The one door through which legopt writes files: stage them all, then move them in at once.

``commit_files(out, names, write)`` has ``write(staging)`` produce every named file in a staging folder
inside ``out``; only when all of them exist are they moved into ``out``, each old file set aside first
and restored if any move fails.  An interrupted write therefore leaves the previous files whole, and
never a half-written one.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path


def _commit(staging: Path, out: Path, names: Sequence[str]) -> None:
    """Move the staged files into ``out`` as one transaction."""
    tag = staging.name
    aside: list[tuple[Path, Path]] = []
    moved: list[Path] = []
    try:
        for name in names:
            if (out / name).exists():
                backup = out / f".{name}.{tag}.old"
                os.replace(out / name, backup)
                aside.append((out / name, backup))
        for name in names:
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


def commit_files(out: Path, names: Sequence[str], write: Callable[[Path], None]) -> list[Path]:
    """Write the files ``names`` into folder ``out`` through a staging folder (see the module's
    docstring); returns their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".legopt-staging-", dir=out))
    try:
        write(staging)
        missing = [n for n in names if not (staging / n).is_file()]
        if missing:
            raise RuntimeError(f"output: staging is missing {missing}")
        _commit(staging, out, names)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return [out / n for n in names]

"""What legopt builds once per structure, kept per process, and a count of every build.

``once(kind, key, make)`` returns what ``make()`` built for ``(kind, key)``, building it on the
first call only (the ``ONCE_SIZE`` most recently used are kept).  Keys are a problem's structure
(``legopt.problem.structure``) and whatever else decides the build (the inputs chosen, IPOPT's
options), never its numbers.

Every build is counted (``counts``), and ``noted`` is called for work done outside this cache (a C
compiler run for a batch kernel), so that tests assert how often things are built, not how long
they take.  With ``LEGOPT_BUILD_LOG`` set to a file, each build also appends a line
``pid kind digest`` to it: the count of a study's workers and of separate processes, which no
single process sees.
"""
from __future__ import annotations

import os
import threading
from collections import Counter, OrderedDict
from collections.abc import Callable, Hashable
from typing import TypeVar

T = TypeVar("T")

ONCE_SIZE = 64          # builds kept per process (an IPOPT solver of a URDF leg holds a few MB)

_built: "OrderedDict[tuple, object]" = OrderedDict()
_counts: Counter = Counter()
_lock = threading.Lock()


def noted(kind: str, digest: str = "", *, log: bool = True) -> None:
    """Count one build of ``kind`` (and log it where ``LEGOPT_BUILD_LOG`` says, unless ``log`` is
    False: a build another process made and logged, ``legopt.solving.compiling``)."""
    _counts[kind] += 1
    log = os.environ.get("LEGOPT_BUILD_LOG") if log else None
    if log:
        # one short write with O_APPEND: lines from processes writing at once do not interleave
        fd = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, f"{os.getpid()} {kind} {digest}\n".encode())
        finally:
            os.close(fd)


def clear() -> None:
    """Forget every build kept (the counts stay): the next ``once`` of each key builds again."""
    with _lock:
        _built.clear()


def counts() -> dict[str, int]:
    """How many builds of each kind this process has made so far."""
    return dict(_counts)


def once(kind: str, key: Hashable, make: Callable[[], T], digest: str | Callable[[], str] = "") -> T:
    """``make()``'s result for ``(kind, key)``, built on the first call (and counted), then kept;
    ``digest`` names it in the build log (a callable is asked only when it is built: hashing a
    structure's text cost a third of a small ``batch_R`` call that found its graph built)."""
    k = (kind, key)
    with _lock:
        if k in _built:
            _built.move_to_end(k)
            return _built[k]          # type: ignore[return-value]
    value = make()
    with _lock:
        _built[k] = value
        while len(_built) > ONCE_SIZE:
            _built.popitem(last=False)
    noted(kind, digest() if callable(digest) else digest)
    return value

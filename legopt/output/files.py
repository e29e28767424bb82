"""The one door through which legopt writes files, and reads back the files it wrote: checked,
exclusive, staged, journalled, recovered.

**Writes.** ``commit_files(out, names, write)`` has ``write(staging)`` produce every named file in a
fresh staging folder inside ``out``; only when all of them exist are they moved into ``out``:

1. a journal ``.legopt-commit.json`` naming the staging folder, the files and the files to remove
   (``remove``: old files of the same set that this commit does not write again) is written atomically;
2. each old file is kept in the staging folder (``.legopt-old/NAME``: the name's length is free) by
   a second link to it (moved there where the file system has no hard links), each old file to
   remove moved there;
3. each new file is moved in, replacing the old in one rename: a program reading ``out`` meanwhile
   finds every file at every instant, old or new;
4. the journal is removed (the commit point), then the staging folder with the old files.

Before any of it: every name must be a plain file name (``check_name``: no folder, no ``..``, none
of legopt's own bookkeeping names, at most ``NAME_MAX`` bytes), and whatever stands at a name in
``out`` must be a regular file (``check_destinations``: legopt replaces files, never a folder, a link
or a FIFO).  A file system that refuses the writing (ENOSPC, EFBIG, EIO) is a ``ProblemError`` with
``out`` unchanged.  Once the command has received SIGINT or SIGTERM nothing is committed, and a
commit under way is finished before the signal takes effect (``legopt._signals``).

**Recovery.** Whatever the instant of a crash, power loss or SIGKILL, ``recover(out)`` — run first by
every legopt run that writes ``out`` or reads a file back from it — finishes the job: with a journal
and every new file moved in it rolls forward, otherwise back (new files out, old ones restored);
stale staging folders go.  So ``out`` always ends with the old set or the new set, never a mix.
Recovery trusts nothing it reads: a journal that is not one legopt wrote (a name outside the folder,
a link, an odd size) is refused, and it only ever moves or removes regular files inside ``out``.

**Reads.** ``read_back(path, limit=)``: a file legopt reads back from a folder (a parameter set, a
study's table, an owner's mark), after that folder's interrupted commit is finished, at most
``limit`` bytes of a regular file (``legopt.problem.loading.read_bytes``).

``exclusive(out)`` holds an advisory lock on the folder itself (``flock`` on its descriptor) for a
whole run, so two runs never write one folder at once: the second is refused in one line, before it
does any work.
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from legopt import _signals as signals
from legopt.errors import NO_VALUE, ProblemError
from legopt.problem.loading import read_file

JOURNAL = ".legopt-commit.json"
STAGING_PREFIX = ".legopt-staging-"
OLD = ".legopt-old"                 # inside a staging folder: the files a commit set aside
BOOKKEEPING = ".legopt-"            # every name legopt keeps for itself in a folder begins so
NAME_MAX = 255                      # bytes in one file name (Linux, macOS)
MAX_JOURNAL = 1 << 20               # a journal names at most the files of one commit
_held: dict[str, int] = {}          # folders this process holds the lock of → their lock file's fd


def _fail(out: Path, why: str) -> ProblemError:
    return ProblemError(str(out)[:200], "output folder", str(out)[:120], why)


def _kind(mode: int) -> str:
    return ("a folder" if stat.S_ISDIR(mode) else "a symbolic link" if stat.S_ISLNK(mode) else
            "a FIFO" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode) else "a device")


def check_name(name: object, folder: Path | str = ".") -> str:
    """``name`` as a file legopt may write in ``folder``: a plain name (no folder, no ``.``/``..``,
    no NUL), none of legopt's own bookkeeping names, at most ``NAME_MAX`` bytes; else ``ProblemError``."""
    where = str(Path(folder) / str(name))[:200]
    if not isinstance(name, str) or not name or name in (".", "..") or "/" in name or "\0" in name:
        raise ProblemError(where, "file name", str(name)[:120], "must be a file's name inside the folder")
    if name.startswith(BOOKKEEPING) or f"{STAGING_PREFIX}" in name:
        raise ProblemError(where, "file name", name, f"is one of legopt's own bookkeeping names ({BOOKKEEPING}…); choose another")
    if len(os.fsencode(name)) > NAME_MAX:
        raise ProblemError(where, "file name", name, f"is {len(os.fsencode(name))} bytes long; a file name has at most {NAME_MAX}")
    return name


def bounded_stem(stem: str, room: int = 40) -> str:
    """``stem`` cut to leave ``room`` bytes of a file name for its suffix, with a digest of the whole
    so that stems cut alike stay apart."""
    if len(os.fsencode(stem)) <= NAME_MAX - room:
        return stem
    digest = hashlib.sha256(os.fsencode(stem)).hexdigest()[:12]
    cut = os.fsencode(stem)[: NAME_MAX - room - 13].decode("utf-8", "ignore")
    return f"{cut}-{digest}"


def check_destinations(out: Path, names: Sequence[str]) -> None:
    """Whatever stands at each name in ``out`` must be a regular file legopt can replace."""
    for n in names:
        p = Path(out) / check_name(n, out)
        try:
            mode = os.lstat(p).st_mode
        except FileNotFoundError:
            continue
        except OSError as err:
            raise ProblemError(str(p)[:200], "file", NO_VALUE, f"cannot be examined: {err.strerror or err}") from None
        if not stat.S_ISREG(mode):
            raise ProblemError(str(p)[:200], "file", NO_VALUE, f"exists and is {_kind(mode)}; legopt replaces only files, "
                               "so it is left alone: move it or choose another name")


def prepare_folder(out: Path | str) -> Path:
    """``out`` as a folder legopt can write: created if missing; a file, a dangling link, an
    unwritable place or an impossible name is a ``ProblemError``, before any work."""
    if not str(out).strip():
        raise ProblemError("out", "output folder", str(out), "is empty; name a folder", argument="out")
    if "\0" in str(out):
        raise _fail(Path(str(out).replace("\0", "\\0")), "is not a folder's name (it holds a NUL)")
    out = Path(out)
    try:
        if out.is_symlink() and not out.exists():
            raise _fail(out, "is a symbolic link to nothing (a dangling or looping link)")
        if out.exists() and not out.is_dir():
            raise _fail(out, "exists and is not a folder")
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=f"{BOOKKEEPING}probe-", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise _fail(out, f"cannot be written: {err.strerror or err}") from None
    return out


def check_writable(out: Path | str, names: Sequence[str]) -> Path:
    """Everything ``commit_files(out, names, …)`` would refuse, refused now, before the work:
    the folder, the names, what stands at them."""
    out = prepare_folder(out)
    check_destinations(out, names)
    return out


def subfolder(out: Path, name: str) -> Path:
    """Folder ``name`` inside ``out`` (created if missing), which must be a real folder, not a link
    out of it."""
    p = Path(out) / check_name(name, out)
    try:
        os.mkdir(p)
    except FileExistsError:
        mode = os.lstat(p).st_mode
        if not stat.S_ISDIR(mode):
            raise ProblemError(str(p)[:200], "folder", NO_VALUE, f"exists and is {_kind(mode)}, not a folder of its own; "
                               "legopt writes only inside the folder, so it is left alone") from None
    except OSError as err:
        raise _fail(p, f"cannot be made: {err.strerror or err}") from None
    return p


@contextlib.contextmanager
def exclusive(out: Path | str) -> Iterator[Path]:
    """Hold ``out``'s lock for the block (re-entrant within a process), after recovering any
    interrupted commit; another legopt run holding it is a ``ProblemError``."""
    out = prepare_folder(out)
    key = str(out.resolve())
    if key in _held:
        yield out
        return
    try:
        fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY)     # the folder itself: no lock file left behind
    except OSError as err:
        raise _fail(out, f"cannot be locked: {err.strerror or err}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as err:
        os.close(fd)
        if err.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
            raise _fail(out, "is being written by another legopt run; try again when it has finished") from None
        raise _fail(out, f"cannot be locked: {err.strerror or err}") from None
    _held[key] = fd
    try:
        recover(out)
        yield out
    finally:
        del _held[key]
        os.close(fd)              # releases the lock


def read_back(path: Path | str, *, limit: int, links: bool = False) -> str:
    """The text of a file legopt reads back from a folder: the folder's interrupted commit finished
    first, then at most ``limit`` bytes of UTF-8 in a regular file (a folder, a FIFO, a device, a
    larger file or, unless ``links``, a symbolic link is a ``ProblemError`` naming it)."""
    path = Path(path)
    if os.path.lexists(path.parent / JOURNAL):
        with exclusive(path.parent):
            pass
    return read_file(path, str(path), limit=limit, links=links)


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _write_journal(out: Path, tag: str, names: Sequence[str], remove: Sequence[str]) -> None:
    tmp = out / f"{JOURNAL}.{tag}.tmp"
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump({"staging": tag, "names": list(names), "remove": list(remove)}, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, out / JOURNAL)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(out)


def _journal(out: Path) -> tuple[str, list[str], list[str]]:
    """The staging folder, the names and the removals of ``out``'s journal, each checked to be what
    legopt writes there; anything else is a ``ProblemError`` (and nothing is touched)."""
    path = out / JOURNAL
    text = read_file(path, str(path), limit=MAX_JOURNAL, links=False)
    try:
        doc = json.loads(text)
        tag, names, remove = doc["staging"], doc["names"], doc.get("remove", [])
        if not (isinstance(tag, str) and tag.startswith(STAGING_PREFIX) and "/" not in tag and "\0" not in tag
                and isinstance(names, list) and isinstance(remove, list)):
            raise TypeError
        for n in (*names, *remove):
            check_name(n, out)
    except (ValueError, KeyError, TypeError, RecursionError, ProblemError):
        raise ProblemError(str(path)[:200], "(journal)", NO_VALUE,
                           "is not a commit journal legopt wrote (it names files outside the folder, or is not its JSON); "
                           "nothing was changed: remove it") from None
    return tag, names, remove


def _is(path: Path, test: Callable[[int], bool]) -> bool:
    try:
        return test(os.lstat(path).st_mode)
    except OSError:
        return False


def _remove_file(path: Path) -> None:
    """Remove a file (or a link) that a commit put there; a folder is never removed."""
    if _is(path, lambda m: not stat.S_ISDIR(m)):
        os.unlink(path)


def _roll_back(out: Path, staging: Path, names: Sequence[str], remove: Sequence[str]) -> None:
    tag = staging.name
    for n in names:
        if not os.path.lexists(staging / n):                   # it was moved in: take it out
            _remove_file(out / n)
    for n in (*names, *remove):
        for old in (staging / OLD / n, out / f".{n}.{tag}.old"):   # (the second: an earlier legopt's journal)
            if _is(old, stat.S_ISREG):
                os.replace(old, out / n)
                break


def recover(out: Path) -> str | None:
    """Finish an interrupted commit in ``out`` (see the module's docstring) and clear what a crash
    left behind; returns 'forward', 'back' or None (nothing to do).  Call it holding the lock."""
    out = Path(out)
    done = None
    if os.path.lexists(out / JOURNAL):
        tag, names, remove = _journal(out)
        staging = out / tag
        if _is(staging, stat.S_ISDIR):
            moved_all = not any(os.path.lexists(staging / n) for n in names)
            if not moved_all:
                _roll_back(out, staging, names, remove)
            done = "forward" if moved_all else "back"
        _fsync_dir(out)
        os.unlink(out / JOURNAL)
        _fsync_dir(out)
    with os.scandir(out) as entries:
        for e in entries:
            if e.name.startswith(STAGING_PREFIX) and e.is_dir(follow_symlinks=False):
                shutil.rmtree(e.path, ignore_errors=True)
            elif e.is_file(follow_symlinks=False) and (
                    (e.name.startswith(f"{JOURNAL}.") and e.name.endswith(".tmp"))
                    or e.name.startswith(f"{BOOKKEEPING}probe-")
                    or (e.name.startswith(".") and e.name.endswith(".old") and STAGING_PREFIX in e.name)):
                os.unlink(e.path)
    return done


def _commit(staging: Path, out: Path, names: Sequence[str], remove: Sequence[str]) -> None:
    """Move the staged files into ``out`` as one journalled transaction.  A file that is replaced is
    kept for a roll-back by a second link to it, then replaced in one rename, so a reader finds it
    at every instant, old or new (moving it aside first left a moment with no file, which a program
    polling a study's computed.log met)."""
    old = staging / OLD
    old.mkdir()
    _write_journal(out, staging.name, names, remove)
    try:
        for name in names:
            if os.path.lexists(out / name):
                _keep(out / name, old / name)
        for name in remove:
            if os.path.lexists(out / name):
                os.replace(out / name, old / name)
        for name in names:
            os.replace(staging / name, out / name)
    except BaseException:
        recover(out)              # back: the journal is still there
        raise
    _fsync_dir(out)
    os.unlink(out / JOURNAL)      # the commit point
    _fsync_dir(out)


NO_LINKS = {errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EMLINK, errno.ENOSYS, errno.EXDEV}


def _keep(path: Path, old: Path) -> None:
    """``old`` a second name of the file ``path`` (a hard link), or, where the folder's file system
    has none (or the file has all the links it may), ``path`` moved there."""
    try:
        os.link(path, old, follow_symlinks=False)
    except OSError as err:
        if err.errno not in NO_LINKS:
            raise
        os.replace(path, old)


def _staged(staging: Path, names: Sequence[str]) -> None:
    missing = [n for n in names if not _is(staging / n, stat.S_ISREG)]
    if missing:
        raise RuntimeError(f"output: staging is missing {missing} (or they are not files)")


def commit_files(out: Path, names: Sequence[str], write: Callable[[Path], None], *,
                 remove: Sequence[str] = ()) -> list[Path]:
    """Write the files ``names`` into folder ``out`` through a staging folder and a journalled commit
    (see the module's docstring), holding ``out``'s lock; ``remove``: files of the same set that this
    commit does not write, removed with it.  Returns the new files' paths."""
    for n in (*names, *remove):
        check_name(n, out)
    with exclusive(Path(out)) as out:
        check_destinations(out, names)
        remove = [n for n in remove if n not in names and _is(out / n, stat.S_ISREG)]
        if signals.received() is not None:
            raise KeyboardInterrupt           # the command was told to stop: nothing more is written
        staging = None
        try:
            with signals.deferred():          # a signal here comes once ``staging`` is known, so it is removed
                try:
                    staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=out))
                except OSError as err:
                    raise _fail(out, f"cannot be written: {err.strerror or err}") from None
            try:
                write(staging)
            except OSError as err:
                raise _fail(out, f"cannot be written: {err.strerror or err}"
                                 f"{f' (writing {Path(err.filename).name})' if err.filename else ''}; it is unchanged") from None
            _staged(staging, names)
            with signals.deferred():
                try:
                    _commit(staging, out, names, remove)
                except OSError as err:
                    raise _fail(out, f"cannot be written: {err.strerror or err}; the commit was rolled back, "
                                     "so it is unchanged") from None
                signals.written(str(out), names)
        finally:
            if staging is not None:
                with signals.deferred():      # (a signal that stopped the commit is already delivered)
                    shutil.rmtree(staging, ignore_errors=True)
    return [out / n for n in names]


def write_new(path: Path, text: str, *, force: bool = False) -> Path:
    """``text`` written as the file ``path`` through the one door (``commit_files``); a file that
    is there already is refused unless ``force`` (``check_new``)."""
    path = check_new(path, force=force)
    commit_files(path.parent, [path.name], lambda staging: (staging / path.name).write_text(text, encoding="utf-8"))
    return path


def check_new(path: Path, *, force: bool = False) -> Path:
    """``path`` as a file legopt may write (``write_new``), checked before any work."""
    path = Path(path)
    if path.is_dir():
        raise ProblemError(str(path)[:200], "file", str(path)[:120], "is a folder; name a file", argument="out")
    if path.exists() and not force:
        raise ProblemError(str(path)[:200], "file", str(path)[:120], "exists; name another file, or overwrite it",
                           argument="out", remedy="force")
    return path

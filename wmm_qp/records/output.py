"""Output files (recordings, a campaign's rows): checked before anything runs, created
exclusively, never written over by accident.

- :func:`check_output` is the pre-flight check a command runs before any simulation: an
  existing file, a symbolic link, a directory, a device or a folder that cannot be written
  is refused with a one-line :class:`~wmm_qp.errors.OutputPathError`.
- :func:`create_exclusive` creates the file with ``O_CREAT | O_EXCL`` (a link is not
  followed), so two runs aimed at one path cannot both write it: the second is refused,
  or, for a default name (``unique``), takes the next free name ``<stem>-2``, ``-3``, ...
- ``overwrite`` replaces an existing file or link (the link itself, never its target).
  The run's own inputs (``protected``: the task file, the robot files) are refused
  whatever the options.
- :func:`safe_stem` turns a name (a task's ``name``) into a file stem that stays in its
  folder; a name longer than the file system takes is refused, not left to fail later.
- A file created here stays locked (``flock``) by its writer until :func:`release`
  (or the process ends): ``overwrite`` of a file another live run writes is refused, and
  so is a second campaign appending to one rows file (:func:`hold`).

A light module (no import beyond the standard library and the package's errors).
"""

from __future__ import annotations

import errno
import os
import re
import stat
import tempfile
from collections.abc import Iterable
from pathlib import Path

from wmm_qp.errors import OutputPathError

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no locks
    fcntl = None

MAX_STEM = 80
MAX_UNIQUE = 10_000
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)
NAME_MAX = 255  # bytes of one file name (ext4, xfs, btrfs, tmpfs); the folder's own if it says
PATH_MAX = 4096
_HELD: dict[str, int] = {}  # path -> the descriptor that holds its lock
BUSY = "is being written by another live run (it holds the file's lock); it is not replaced"


def _lock(fd: int, path: Path, busy: str = BUSY) -> None:
    """Take ``fd``'s file's exclusive lock at once, or refuse ``path`` (OutputPathError)."""
    if fcntl is None:
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise OutputPathError(path, busy) from None
    except OSError:  # a file system without locks (some network mounts): no lock then
        pass


def hold(path: str | Path, busy: str = BUSY) -> int:
    """Lock the existing file ``path`` for this process until :func:`release`; refused
    (OutputPathError with ``busy``) while another process holds it. Returns the held
    descriptor (read-only)."""
    path = Path(path)
    if str(path) in _HELD:
        return _HELD[str(path)]
    try:
        fd = os.open(path, os.O_RDONLY | _NOFOLLOW | _CLOEXEC)
    except OSError as exc:
        raise OutputPathError(path, f"cannot open it: {exc.strerror}") from exc
    _lock(fd, path, busy)
    _HELD[str(path)] = fd
    return fd


def _forget_stale() -> None:
    """Drop the locks of files that are gone or replaced (a failed start removed one)."""
    for name, fd in list(_HELD.items()):
        try:
            same = os.path.samestat(os.stat(name, follow_symlinks=False), os.fstat(fd))
        except OSError:
            same = False
        if not same:
            release(name)


def release(path: str | Path | None) -> None:
    """Give up the lock on ``path`` taken when it was created (or by :func:`hold`)."""
    fd = _HELD.pop(str(path), None) if path is not None else None
    if fd is not None:
        os.close(fd)


def _in_use(path: Path) -> bool:
    """Whether another process holds ``path``'s lock (a live run writing it)."""
    if fcntl is None or str(path) in _HELD:
        return False
    try:
        fd = os.open(path, os.O_RDONLY | _NOFOLLOW | _CLOEXEC)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    finally:
        os.close(fd)
    return False


def check_name(path: Path) -> None:
    """Refuse a path the file system cannot hold: a name longer than NAME_MAX bytes (the
    folder's own limit where it says), a path longer than PATH_MAX, a NUL byte."""
    text = os.fsencode(path)
    if b"\0" in text:
        raise OutputPathError(repr(str(path)), "a file name cannot hold a NUL byte")
    if len(text) > PATH_MAX:
        raise OutputPathError(f"{str(path)[:60]}...", f"a path of {len(text)} bytes is longer"
                              f" than the file system's {PATH_MAX}")  # fmt: skip
    longest = max((len(os.fsencode(part)) for part in path.parts), default=0)
    if longest > NAME_MAX:
        try:  # the folder's file system may say otherwise
            limit = os.pathconf(_existing_ancestor(path.parent), "PC_NAME_MAX")
        except (OSError, ValueError, AttributeError):
            limit = NAME_MAX
        if longest > limit:
            raise OutputPathError(f"{str(path)[:60]}...", f"a file name of {longest} bytes is"
                                  f" longer than the file system's {limit}")  # fmt: skip


def safe_stem(name: str, default: str = "run") -> str:
    """``name`` as a file stem: letters, digits, ``. _ -`` only (every other run of
    characters, path separators included, becomes one ``_``), no leading or trailing
    dots, at most ``MAX_STEM`` characters. ``"../../tmp/x"`` gives ``"tmp_x"``."""
    stem = _UNSAFE.sub("_", str(name)).strip("._-")[:MAX_STEM].strip("._-")
    return stem or default


def _is_protected(path: Path, protected: Iterable[str | Path | None]) -> Path | None:
    """The protected file that ``path`` is (the same file, through links too), if any."""
    if not os.path.lexists(path):
        return None
    for p in protected:
        if p is None or not os.path.exists(p):
            continue
        try:
            if os.path.samefile(path, p) or os.path.samefile(os.path.realpath(path), p):
                return Path(p)
        except OSError:
            continue
    return None


def _refuse_existing(path: Path, overwrite: bool, protected) -> None:
    check_name(path)
    hit = _is_protected(path, protected)
    if hit is not None:
        raise OutputPathError(path, f"is an input of this run ({hit}); it is never written")
    if path.is_symlink():
        if not overwrite:
            target = os.readlink(path)
            raise OutputPathError(
                path, f"is a symbolic link (to {target}); --overwrite replaces the link itself"
            )
        return
    if not path.exists():
        return
    mode = path.stat().st_mode
    if stat.S_ISDIR(mode):
        raise OutputPathError(path, "is a directory; give a file path")
    if not stat.S_ISREG(mode):
        raise OutputPathError(path, "is not a regular file (a device, pipe or socket)")
    if not overwrite:
        raise OutputPathError(path, "exists; --overwrite replaces it, or choose another path")
    if _in_use(path):
        raise OutputPathError(path, BUSY)


def _existing_ancestor(folder: Path) -> Path:
    a = folder
    while not os.path.lexists(a) and a != a.parent:
        a = a.parent
    return a


def check_folder(folder: str | Path) -> Path:
    """``folder`` is a folder this process can create files in, or can be created (a
    probe file is made and removed in the nearest existing one). Nothing is left behind."""
    folder = Path(folder)
    check_name(folder)
    a = _existing_ancestor(folder)
    if not a.is_dir():
        raise OutputPathError(a, "is not a directory")
    try:
        fd, probe = tempfile.mkstemp(prefix=".wmm-qp-probe-", dir=a)
    except OSError as exc:
        raise OutputPathError(a, f"cannot create files here: {exc.strerror}") from exc
    os.close(fd)
    os.unlink(probe)
    try:
        free = os.statvfs(a)
    except (OSError, AttributeError):
        return folder
    if free.f_bavail == 0:
        raise OutputPathError(a, "no space left on device")
    return folder


def check_output(
    path: str | Path,
    *,
    overwrite: bool = False,
    protected: Iterable[str | Path | None] = (),
) -> Path:
    """Pre-flight check of a file a command will create (see the module docstring);
    returns the path. Creates nothing."""
    path = Path(path)
    if not str(path) or path.name in ("", ".", ".."):
        raise OutputPathError(path, "not a file name")
    _refuse_existing(path, overwrite, list(protected))
    check_folder(path.parent)
    return path


def _candidates(path: Path, unique: bool, keep_suffix: bool = True):
    yield path
    if unique:
        stem, suffix = (path.stem, path.suffix) if keep_suffix else (path.name, "")
        for k in range(2, MAX_UNIQUE):
            yield path.with_name(f"{stem}-{k}{suffix}")


def make_folder(path: str | Path) -> Path:
    """Create a new folder ``path`` (or ``<path>-2``, ``-3`` ... if taken) and return it."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(path.parent, f"cannot create the folder: {exc.strerror}") from exc
    for candidate in _candidates(path, True, keep_suffix=False):
        try:
            candidate.mkdir()
            return candidate
        except FileExistsError:
            continue
        except OSError as exc:
            if exc.errno == errno.ENAMETOOLONG:
                raise OutputPathError(candidate, "the name is longer than the file system"
                                      " takes") from exc  # fmt: skip
            raise OutputPathError(candidate, f"cannot create it: {exc.strerror}") from exc
    raise OutputPathError(path, f"no free name among {MAX_UNIQUE} numbered ones")


def create_exclusive(
    path: str | Path,
    *,
    overwrite: bool = False,
    unique: bool = False,
    protected: Iterable[str | Path | None] = (),
) -> Path:
    """Create ``path`` empty, exclusively (its folders too), and return it; with
    ``unique``, the first free name of ``path``, ``<stem>-2<suffix>``, ... instead."""
    path = Path(path)
    check_name(path)
    _forget_stale()
    protected = list(protected)
    if unique:  # whatever is there is skipped, never written
        hit = _is_protected(path, protected)
        if hit is not None:
            raise OutputPathError(path, f"is an input of this run ({hit}); it is never written")
    else:
        _refuse_existing(path, overwrite, protected)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(path.parent, f"cannot create the folder: {exc.strerror}") from exc
    if overwrite and not unique and path.is_symlink():
        path.unlink()  # the link, never its target
    elif overwrite and not unique and path.is_file():
        fd = os.open(path, os.O_RDONLY | _NOFOLLOW | _CLOEXEC)
        _lock(fd, path)  # a live run's file is refused; ours is held while it is removed
        try:
            path.unlink()
        finally:
            os.close(fd)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | _CLOEXEC
    for candidate in _candidates(path, unique):
        try:
            fd = os.open(candidate, flags, 0o644)
            _lock(fd, candidate)
            _HELD[str(candidate)] = fd  # locked until release(): a live run's file
            return candidate
        except FileExistsError:
            if unique:
                continue
            _refuse_existing(candidate, False, protected)  # names what is there now
            raise OutputPathError(candidate, "exists") from None
        except OSError as exc:
            if exc.errno == errno.ENAMETOOLONG:
                raise OutputPathError(candidate, "the name is longer than the file system"
                                      " takes") from exc  # fmt: skip
            raise OutputPathError(candidate, f"cannot create it: {exc.strerror}") from exc
    raise OutputPathError(path, f"no free name among {MAX_UNIQUE} numbered ones")

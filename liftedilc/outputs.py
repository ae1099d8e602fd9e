"""Writing results: an output folder that appears complete or not at all, never overwritten
silently.

:class:`OutputFolder` collects every file in memory, checks *all* planned names before
writing the first one (when one exists and ``force`` is not set, nothing is written), then
writes the whole set into a temporary sibling folder and renames it into place: a reader,
or a run killed with ``kill -9``, sees either no folder or the complete one. With ``force``
the old folder is renamed aside, the new one renamed in and the old one deleted, so old and
new files never mix. Leftovers of a killed run (temporary siblings whose process is gone)
are cleaned by the next run and never taken for results.

Where a folder cannot be swapped as a whole -- it already holds files liftedilc did not
write (``--out .``), it is a symbolic link or a mount point, or its parent is not
writable -- each file is written atomically by itself (temporary file, then
:func:`os.replace`), ``report.html`` last.

Files and folders are created with the user's umask (``0o666 & ~umask``, ``0o777 &
~umask``), as :func:`open` would, so that colleagues and web servers can read reports.

:func:`check_output_folder` refuses, before any computing, a folder that cannot be created
or written (a path under a regular file, a read-only place).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import stat
import tempfile
import threading
import time
from pathlib import Path

from liftedilc.errors import InvalidChoiceError, LiftedILCError, OutputExistsError
from liftedilc.jsonio import dumps


class OutputFolderError(LiftedILCError, OSError):
    """An output folder that cannot be created or written (under a file, read-only).

    Raised by :func:`check_output_folder` and :meth:`OutputFolder.write`; an
    :class:`OSError` and a :class:`~liftedilc.errors.LiftedILCError`.

    Examples
    --------
    >>> from liftedilc.outputs import OutputFolderError
    >>> err = OutputFolderError("cannot write output folder out: / is not writable")
    >>> isinstance(err, OSError), str(err)
    (True, 'cannot write output folder out: / is not writable')
    """


#: Hidden file in an output folder listing the files liftedilc wrote there.
MANIFEST = ".liftedilc-outputs.json"

_TAG = ".liftedilc-"
_umask_lock = threading.Lock()


def current_umask() -> int:
    """The process umask, read without changing it where the system allows.

    Linux reports it in ``/proc/self/status``; elsewhere it is read by setting a
    restrictive mask and restoring it at once (under a lock, so two threads of liftedilc do
    not race; a file another thread creates in between only gets fewer permissions).

    Returns
    -------
    int
        The umask, e.g. ``0o022``.

    Examples
    --------
    >>> from liftedilc.outputs import current_umask
    >>> 0 <= current_umask() <= 0o777
    True
    """
    try:
        with open("/proc/self/status", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _umask_lock:
        mask = os.umask(0o077)
        os.umask(mask)
    return mask


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9]", "_", socket.gethostname())[:40] or "host"


def _temp_prefix(name: str, what: str) -> str:
    """``.NAME.liftedilc-WHAT.HOST.PID.``: the owner of a leftover can be told alive or not."""
    return f".{name}{_TAG}{what}.{_host()}.{os.getpid()}."


_LEFTOVER = re.compile(r"^\.(?P<name>.+)\.liftedilc-(?P<what>tmp|old)\.(?P<host>[^.]+)"
                       r"\.(?P<pid>\d+)\.")

#: Age after which a leftover of another host (whose process cannot be asked) is stale.
STALE_SECONDS = 24 * 3600.0


def _owner_alive(host: str, pid: int, path: Path) -> bool:
    if host != _host() or os.name == "nt":
        try:
            return time.time() - path.lstat().st_mtime < STALE_SECONDS
        except OSError:
            return False
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:     # exists, owned by someone else
        return True
    return True


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def clean_leftovers(folder: str | os.PathLike, name: str | None = None) -> list[Path]:
    """Remove the temporary files and folders of killed runs in ``folder``.

    Only entries named by liftedilc (``.NAME.liftedilc-tmp.HOST.PID.*`` and ``-old``) whose
    process is gone are touched; ``name`` restricts to those of one target. A folder set
    aside by a forced replacement that was killed before the new one arrived is renamed
    back (the last complete results), not deleted.

    Parameters
    ----------
    folder : path
        The folder to clean (a missing or unreadable one is left alone).
    name : str, optional
        Only the leftovers of the target ``folder / name`` (and of write probes).

    Returns
    -------
    list of Path
        The entries removed (a folder renamed back is not listed).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.outputs import clean_leftovers
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / ".out.liftedilc-tmp.otherhost.1.x").write_text("partial")
    >>> _ = (d / "results.txt").write_text("kept")
    >>> import os; os.utime(d / ".out.liftedilc-tmp.otherhost.1.x", (0, 0))  # a day old
    >>> [p.name for p in clean_leftovers(d)]
    ['.out.liftedilc-tmp.otherhost.1.x']
    >>> sorted(p.name for p in d.iterdir())
    ['results.txt']
    """
    folder = Path(folder)
    removed: list[Path] = []
    try:
        entries = list(folder.iterdir())
    except OSError:
        return removed
    for entry in sorted(entries, key=lambda p: p.name):
        m = _LEFTOVER.match(entry.name)
        if not m or (name is not None and m["name"] not in (name, "probe")):
            continue
        if _owner_alive(m["host"], int(m["pid"]), entry):
            continue
        target = folder / m["name"]
        if m["what"] == "old" and entry.is_dir() and not target.exists():
            try:
                os.rename(entry, target)
                continue
            except OSError:
                pass
        _remove(entry)
        removed.append(entry)
    return removed


def _fsync_dir(path: Path) -> None:
    """Make a rename durable (POSIX); folders cannot be opened on Windows."""
    if os.name == "nt":
        return
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _write_new(path: Path, raw: bytes, mode: int) -> None:
    """Create ``path`` (must not exist) with ``mode``, write ``raw`` and sync it."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0),
                 mode)
    with os.fdopen(fd, "wb") as fh:
        if hasattr(os, "fchmod"):
            os.fchmod(fh.fileno(), mode)    # O_CREAT's mode is masked; this is the intent
        fh.write(raw)
        fh.flush()
        os.fsync(fh.fileno())


def _raw(data: bytes | str) -> bytes:
    return data.encode("utf-8") if isinstance(data, str) else bytes(data)


def atomic_write(path: str | os.PathLike, data: bytes | str, *, force: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically; refuse to replace an existing file unless ``force``.

    The file gets ``0o666 & ~umask`` (a temporary file would otherwise keep ``0o600``);
    missing parent folders are created.

    Parameters
    ----------
    path : path
        The file to write.
    data : bytes or str
        Its contents (a str is written as UTF-8).
    force : bool
        Replace an existing file.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputExistsError
        If ``path`` exists and ``force`` is False, or ``path`` is a folder.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from liftedilc.outputs import atomic_write
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> atomic_write(d / "a.txt", "hello").read_text()
    'hello'
    >>> atomic_write(d / "a.txt", "again")
    Traceback (most recent call last):
    ...
    liftedilc.errors.OutputExistsError: ...a.txt exists; pass force=True (CLI: --force) ...
    >>> atomic_write(d / "a.txt", "again", force=True).read_text()
    'again'
    """
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(f"{path} exists; pass force=True (CLI: --force) to replace it")
    if path.exists() and path.is_dir():
        raise OutputExistsError(f"{path} is a directory, not a file")
    path.parent.mkdir(parents=True, exist_ok=True)
    raw = _raw(data)
    mode = 0o666 & ~current_umask()
    fd, tmp = tempfile.mkstemp(prefix=_temp_prefix(path.name, "tmp"), dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            if hasattr(os, "fchmod"):
                os.fchmod(fh.fileno(), mode)
            fh.write(raw)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)
    return path


def _nearest_existing(path: Path) -> Path:
    p = path
    while not os.path.lexists(p) and p != p.parent:
        p = p.parent
    return p


def _probe(folder: Path, target: Path) -> None:
    """Create and remove a temporary folder in ``folder``: the only test a read-only file
    system, an ACL or a root-squashed share cannot fool."""
    try:
        tmp = tempfile.mkdtemp(prefix=_temp_prefix("probe", "tmp"), dir=folder)
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise OutputFolderError(
            f"cannot write output folder {target}: {folder} is not writable ({why})"
        ) from None
    os.rmdir(tmp)


def check_output_folder(path: str | os.PathLike, *, force: bool = False,
                        names=()) -> Path:
    """Refuse, before any computing, an output folder that cannot be written.

    Nothing is created: the nearest existing folder (the folder itself, or the first
    existing parent) is probed by creating and removing a temporary folder in it.

    Parameters
    ----------
    path : path
        The output folder (need not exist).
    force : bool
        Whether planned files may be replaced.
    names : iterable of str
        Planned file names: one that exists in ``path`` is refused unless ``force``.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputFolderError
        ``path`` lies under a regular file, or the place is not writable (read-only).
    OutputExistsError
        ``path`` is a file, or holds one of ``names`` and ``force`` is False.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from liftedilc.outputs import check_output_folder
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "file"
    >>> _ = f.write_text("x")
    >>> check_output_folder(f / "out")
    Traceback (most recent call last):
    ...
    liftedilc.outputs.OutputFolderError: cannot create output folder ...: ... is a file, not a...
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputExistsError(f"output folder {path} exists and is not a folder")
    base = _nearest_existing(path)
    if base != path and not base.is_dir():
        raise OutputFolderError(
            f"cannot create output folder {path}: {base} is a file, not a folder")
    _probe(base, path)
    clash = [n for n in names if (path / n).exists()]
    if clash and not force:
        raise OutputExistsError(
            f"{path} already holds {', '.join(clash)}; nothing was written. Use "
            "--out for another folder or --force to replace them")
    return path


class OutputFolder:
    """A set of files to be written together into one folder.

    Collect contents with :meth:`add`, then :meth:`write` checks every name for conflicts
    first and makes the whole folder appear at once (see the module notes).

    Parameters
    ----------
    folder : path
        The output folder (created on :meth:`write`).
    force : bool
        Replace planned files that exist (the old folder's other liftedilc files go too).

    Raises
    ------
    OutputExistsError
        If ``folder`` exists and is not a folder.

    Examples
    --------
    >>> import tempfile
    >>> from liftedilc.outputs import OutputFolder
    >>> out = OutputFolder(tempfile.mkdtemp())
    >>> out.add("report.html", "<html></html>")
    >>> [p.name for p in out.write()]
    ['report.html']
    """

    def __init__(self, folder: str | os.PathLike, *, force: bool = False):
        self.folder = Path(folder)
        self.force = bool(force)
        self._files: dict[str, bytes | str] = {}
        if self.folder.exists() and not self.folder.is_dir():
            raise OutputExistsError(f"output folder {self.folder} exists and is not a folder")

    def add(self, name: str, data: bytes | str) -> None:
        """Plan the file ``name`` (a plain file name, no folder) with contents ``data``."""
        if (not isinstance(name, str) or not name or Path(name).name != name
                or name in (".", "..", MANIFEST)):
            raise InvalidChoiceError(
                f"output file name must be a plain file name, got {name!r}")
        self._files[name] = data

    def conflicts(self) -> list[Path]:
        """The planned files that exist already."""
        return [self.folder / n for n in self._files if (self.folder / n).exists()]

    def check(self) -> Path:
        """:func:`check_output_folder` for this folder and its planned names."""
        return check_output_folder(self.folder, force=self.force, names=list(self._files))

    def write(self) -> list[Path]:
        """Write every planned file, or none when one exists and not ``force``.

        Returns
        -------
        list of Path
            The files written, in the order they were added.

        Raises
        ------
        OutputExistsError
            Naming every planned file that exists (nothing is written).
        OutputFolderError
            When the folder cannot be created or written.
        """
        clash = self.conflicts()
        if clash and not self.force:
            names = ", ".join(p.name for p in clash)
            raise OutputExistsError(
                f"{self.folder} already holds {names}; nothing was written. Use another "
                "folder or pass --force to replace them")
        check_output_folder(self.folder)
        parent = self.folder.absolute().parent
        parent.mkdir(parents=True, exist_ok=True)
        clean_leftovers(parent, self.folder.name)
        if self._swappable():
            try:
                return self._write_swap(parent)
            except _CannotSwap:
                pass
        return self._write_each()

    def _previous(self) -> set[str]:
        """Names liftedilc wrote into the folder before (its manifest)."""
        try:
            listed = json.loads((self.folder / MANIFEST).read_text(encoding="utf-8"))["files"]
            return {n for n in listed if isinstance(n, str)}
        except (OSError, ValueError, KeyError, TypeError):
            return set()

    def _swappable(self) -> bool:
        """A new folder, an empty one, or (with ``force``) one holding only liftedilc's files."""
        f = self.folder
        if not os.path.lexists(f):
            return True
        if f.is_symlink() or os.path.ismount(f) or _is_cwd(f):
            return False
        present = {p.name for p in f.iterdir() if not _LEFTOVER.match(p.name)}
        if not present:
            return True
        ours = self._previous() | set(self._files) | {MANIFEST}
        return self.force and present <= ours

    def _manifest(self, names) -> str:
        from liftedilc._version import __version__

        return dumps({"writer": f"liftedilc {__version__}", "files": sorted(names)},
                     indent=1) + "\n"

    def _write_swap(self, parent: Path) -> list[Path]:
        umask = current_umask()
        try:
            tmp = Path(tempfile.mkdtemp(prefix=_temp_prefix(self.folder.name, "tmp"),
                                        dir=parent))
        except OSError:
            raise _CannotSwap from None
        try:
            os.chmod(tmp, 0o777 & ~umask)
            for name, data in self._files.items():
                _write_new(tmp / name, _raw(data), 0o666 & ~umask)
            _write_new(tmp / MANIFEST, _raw(self._manifest(self._files)), 0o666 & ~umask)
            _fsync_dir(tmp)
            self._rename_in(tmp, parent)
        except BaseException:
            _remove(tmp)
            raise
        _fsync_dir(parent)
        return [self.folder / n for n in self._files]

    def _rename_in(self, tmp: Path, parent: Path) -> None:
        target = self.folder
        if not os.path.lexists(target):
            try:
                os.rename(tmp, target)
                return
            except OSError:
                if not os.path.lexists(target):
                    raise
        if not any(target.iterdir()):
            os.rmdir(target)    # an empty folder: POSIX rename would replace it, Windows not
            os.rename(tmp, target)
            return
        if not self.force:
            raise OutputExistsError(f"{target} was filled by someone else while writing; "
                                    "nothing was written")
        old = parent / (_temp_prefix(target.name, "old") + os.urandom(4).hex())
        try:
            os.chmod(tmp, stat.S_IMODE(target.stat().st_mode))  # keep a shared folder shared
        except OSError:
            pass
        try:
            os.rename(target, old)
        except OSError:
            raise _CannotSwap from None
        try:
            os.rename(tmp, target)
        except BaseException:
            os.rename(old, target)
            raise
        _remove(old)

    def _write_each(self) -> list[Path]:
        """One atomic file at a time (a folder shared with other files); manifest last."""
        self.folder.mkdir(parents=True, exist_ok=True)
        clean_leftovers(self.folder)
        previous = self._previous()
        written = [atomic_write(self.folder / n, d, force=True) for n, d in self._files.items()]
        if self.force:     # a replaced run's other files go: old and new never mix
            for n in previous - set(self._files):
                if Path(n).name == n and n != MANIFEST:
                    (self.folder / n).unlink(missing_ok=True)
            previous = set()
        names = {n for n in previous if (self.folder / n).exists()} | set(self._files)
        atomic_write(self.folder / MANIFEST, self._manifest(names), force=True)
        return written


def _is_cwd(path: Path) -> bool:
    """Swapping the working folder would leave the user's shell in a deleted folder."""
    try:
        return os.path.samefile(path, os.getcwd())
    except OSError:
        return False


class _CannotSwap(Exception):
    """The folder cannot be replaced as a whole here; write file by file instead."""


__all__ = ["OutputFolderError", "MANIFEST", "STALE_SECONDS", "current_umask", "atomic_write",
           "check_output_folder", "clean_leftovers", "OutputFolder"]

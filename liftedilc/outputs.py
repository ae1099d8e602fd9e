"""Writing results: atomic files in an output folder that never overwrites silently.

Every file is written to a temporary file in the destination folder and then renamed over
its final name (:func:`os.replace` is atomic on POSIX and Windows), so a reader never sees a
half-written file. :class:`OutputFolder` checks *all* planned names before writing the
first one: when one exists and ``force`` is not set, nothing is written at all.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from liftedilc.errors import InvalidChoiceError, OutputExistsError


def atomic_write(path: str | os.PathLike, data: bytes | str, *, force: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically; refuse to replace an existing file unless ``force``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from liftedilc.outputs import atomic_write
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> atomic_write(d / "a.txt", "hello").read_text()
    'hello'
    """
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(f"{path} exists; pass force=True (CLI: --force) to replace it")
    if path.exists() and path.is_dir():
        raise OutputExistsError(f"{path} is a directory, not a file")
    path.parent.mkdir(parents=True, exist_ok=True)
    raw = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(raw)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


class OutputFolder:
    """A set of files to be written together into one folder.

    Collect contents with :meth:`add`, then :meth:`write` checks every name for conflicts
    first and writes each file atomically.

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
        if not isinstance(name, str) or not name or Path(name).name != name:
            raise InvalidChoiceError(
                f"output file name must be a plain file name, got {name!r}")
        self._files[name] = data

    def conflicts(self) -> list[Path]:
        """The planned files that exist already."""
        return [self.folder / n for n in self._files if (self.folder / n).exists()]

    def write(self) -> list[Path]:
        """Write every planned file atomically, or none when one exists and not ``force``.

        Raises
        ------
        OutputExistsError
            Naming every planned file that exists (nothing is written).
        """
        clash = self.conflicts()
        if clash and not self.force:
            names = ", ".join(p.name for p in clash)
            raise OutputExistsError(
                f"{self.folder} already holds {names}; nothing was written. Use another "
                "folder or pass --force to replace them")
        return [atomic_write(self.folder / n, d, force=True) for n, d in self._files.items()]

"""Writing output files: atomically one by one, as a set, and checked before any work is done.

:func:`write_atomic` is the library's one atomic writer (temporary file in the
destination folder, ``fsync``, :func:`os.replace`). :class:`OutputSet` writes
the files of one run together: every payload goes to its temporary file
first, and only when all are complete are they renamed into place, in one
tight loop, so that an interrupted run leaves the previous run's files
untouched (kill during the staging) or, at worst, a mix only within the
microseconds of the rename loop, which the run id recorded in each
machine-readable output makes detectable. :func:`check_output_path` refuses an
output location that cannot be written (a read-only folder, a parent that is a
file, a directory, an empty name) before any planning starts.
"""

from __future__ import annotations

import os
import secrets
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import ConfigError

__all__ = [
    "OutputSet",
    "atomic_path",
    "check_output_path",
    "new_run_id",
    "publish_temporary",
    "temporary_beside",
    "write_atomic",
]


def new_run_id() -> str:
    """A random 16-hex-digit id naming one run, recorded in every output it writes."""
    return secrets.token_hex(8)


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _stage_name(path: Path, tag: str) -> Path:
    # keep the suffix: writers such as matplotlib pick the format from it
    return path.with_name(f".{path.stem}.{tag}.tmp{path.suffix}")


def temporary_beside(path: str | Path) -> Path:
    """A fresh temporary name beside ``path`` (same suffix), its folder created; nothing is written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return _stage_name(path, secrets.token_hex(4))


def publish_temporary(tmp: str | Path, path: str | Path) -> Path:
    """Give ``tmp`` the mode a new file would have, then rename it onto ``path``."""
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, path)
    return Path(path)


def atomic_path(path: str | Path, write: Callable[[Path], Any]) -> Path:
    """Let ``write(tmp)`` create a temporary file beside ``path``, then rename it onto ``path``.

    For writers that want a file name rather than bytes (e.g. a rerun
    recording). The temporary is removed if ``write`` raises.
    """
    path = Path(path)
    tmp = temporary_beside(path)
    try:
        write(tmp)
        publish_temporary(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _write_temp(path: Path, data: str | bytes, tag: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.{tag}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    tmp = Path(name)
    try:
        # mkstemp makes the file private (0600); outputs are ordinary files
        os.chmod(tmp, 0o666 & ~_umask())
        with os.fdopen(fd, "wb" if isinstance(data, bytes) else "w") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return tmp


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    A reader never sees a half-written file, and an existing file is replaced
    only once the new content is complete.
    """
    path = Path(path)
    tmp = _write_temp(path, data, "w")
    try:
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def check_output_path(path: Any, field: str, *, directory: bool = False) -> Path:
    """Refuse, before any work, an output location that cannot be written.

    Parameters
    ----------
    path : str or Path
        The output file (or, with ``directory``, the folder to create/fill).
    field : str
        Named in the message, e.g. ``"--csv"``.

    Raises
    ------
    ConfigError
        For an empty name, a path that is an existing directory (or, with
        ``directory``, an existing non-directory), an ancestor that is a file,
        or a folder that exists but is not writable.
    """
    if not isinstance(path, (str, os.PathLike)) or not str(path):
        raise ConfigError(field, path, "must be a non-empty file name")
    target = Path(path)
    if directory:
        if target.exists() and not target.is_dir():
            raise ConfigError(field, str(path), "exists and is not a folder")
        folder = target
    else:
        if target.is_dir():
            raise ConfigError(field, str(path), "is a folder; give a file name")
        folder = target.parent
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise ConfigError(field, str(path), f"{probe} is a file, not a folder")
    try:  # the real test: permissions, read-only mounts, /proc, quotas
        fd, name = tempfile.mkstemp(prefix=".write-test.", dir=probe)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise ConfigError(field, str(path), f"the folder {probe} is not writable "
                                            f"({exc.strerror or type(exc).__name__})") from None
    return target


class OutputSet:
    """The output files of one run, written as a set.

    :meth:`add` writes each payload to a temporary file beside its
    destination at once (so every expensive step, rendering included, is done
    before anything is replaced); :meth:`publish` renames them all in one
    loop. Used as a context manager, temporaries left by an error are removed.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with OutputSet("run1") as outputs:
    ...     _ = outputs.add(d / "a.txt", "1")
    ...     _ = outputs.add(d / "b.txt", "2")
    ...     written = outputs.publish()
    >>> sorted(p.name for p in d.iterdir())
    ['a.txt', 'b.txt']
    """

    def __init__(self, run_id: str):
        self.run_id = run_id
        self._staged: list[tuple[Path, Path]] = []

    def add(self, path: str | Path, data: str | bytes) -> Path:
        """Stage ``data`` for ``path``; returns the destination."""
        path = Path(path)
        self._staged.append((_write_temp(path, data, self.run_id[:8]), path))
        return path

    def add_file(self, path: str | Path, write: Callable[[Path], Any]) -> Path:
        """Stage a file that ``write(tmp)`` creates under a temporary name (same suffix as ``path``)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = _stage_name(path, f"{self.run_id[:8]}.{secrets.token_hex(3)}")
        try:
            write(tmp)
            os.chmod(tmp, 0o666 & ~_umask())
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        self._staged.append((tmp, path))
        return path

    def publish(self) -> list[Path]:
        """Rename every staged file into place (nothing else happens in between)."""
        done = []
        for tmp, path in self._staged:
            os.replace(tmp, path)
            done.append(path)
        self._staged = []
        return done

    def discard(self) -> None:
        for tmp, _ in self._staged:
            tmp.unlink(missing_ok=True)
        self._staged = []

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, *exc) -> None:
        self.discard()

"""File access rules: atomic writing, and references that stay inside a folder.

A write goes to a temporary file in the destination folder, is flushed and fsynced, and
then renamed over the destination, so a crash mid-write leaves the old file whole. Only a
regular file (or a path that does not exist yet) is ever replaced: a device, a FIFO, a
socket or a folder is refused, and so is a symbolic link unless the caller asks to write
through it (``follow_symlinks=True``, or :func:`writing_through_symlinks` around the calls;
the CLI's ``--follow-symlinks``). The temporary file is named
``.NAME.PID.RANDOM.tmp``; one left behind by a killed process (its PID is gone, or it is
older than :data:`STALE_TEMPORARY_S`) is removed by the next write of the same file. A
failed write (disk full, no permission) raises an :class:`OSError` that names the file.

:func:`resolve_inside` resolves a path that a file refers to (a smart object's mesh, an
analysis's source mesh) relative to that file's folder and refuses one that leaves it (by
``..``, an absolute path, or a symbolic link) unless ``allow_outside`` is given.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import re
import stat
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

__all__ = [
    "STALE_TEMPORARY_S",
    "FileTooLargeError",
    "OutsideFolderError",
    "UnsafeDestinationError",
    "atomic_write_bytes",
    "atomic_write_text",
    "read_capped",
    "resolve_inside",
    "size_text",
    "writing_through_symlinks",
]

#: A temporary file of ours older than this is stale whatever its PID says (a PID can be
#: reused); no Handhold write takes an hour.
STALE_TEMPORARY_S = 3600.0

_FOLLOW_SYMLINKS: contextvars.ContextVar[bool] = contextvars.ContextVar(
    "handhold_follow_symlinks", default=False
)


class UnsafeDestinationError(OSError):
    """The destination is not a regular file (or is a link the caller did not ask to
    write through); nothing was written."""


class OutsideFolderError(ValueError):
    """A file refers to a path outside its own folder; nothing was opened."""


class FileTooLargeError(ValueError):
    """A file is larger than the reader's limit; it was not read (or not to its end).

    Attributes
    ----------
    size : str
        The file's size in words (``"17.0 MiB"``), or ``"more than 16.0 MiB"`` for a file
        whose size its ``stat`` does not tell (a pipe).
    limit : str
        The limit in words.
    """

    def __init__(self, size: str, limit: str) -> None:
        super().__init__(f"the file is {size}, over the {limit} limit")
        self.size = size
        self.limit = limit


#: Bytes read at a time by :func:`read_capped`.
_READ_CHUNK = 1 << 20


def size_text(n: int) -> str:
    """A byte count in words.

    Examples
    --------
    >>> size_text(16 * 2**20), size_text(1536), size_text(7)
    ('16.0 MiB', '1.5 KiB', '7 bytes')
    """
    for unit, size in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{n} bytes"


def read_capped(path: Path, max_bytes: int) -> bytes:
    """The bytes of ``path``, refusing more than ``max_bytes`` without reading them all:
    a regular file from its ``stat`` size, anything else (a pipe) as soon as the read
    passes the cap.

    Raises
    ------
    FileTooLargeError
        Over the cap.
    OSError
        The file cannot be opened or read.
    """
    st = path.stat()
    if stat.S_ISREG(st.st_mode) and st.st_size > max_bytes:
        raise FileTooLargeError(size_text(st.st_size), size_text(max_bytes))
    chunks: list[bytes] = []
    total = 0
    with path.open("rb") as handle:
        while chunk := handle.read(min(_READ_CHUNK, max_bytes + 1 - total)):
            chunks.append(chunk)
            total += len(chunk)
            if total > max_bytes:
                raise FileTooLargeError(f"more than {size_text(max_bytes)}", size_text(max_bytes))
    return b"".join(chunks)


@contextlib.contextmanager
def writing_through_symlinks(enabled: bool = True) -> Iterator[None]:
    """Within the block, writes to a symbolic link replace the file it points to (the
    link stays) instead of being refused.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "real.txt").write_text("old")
    >>> (d / "link.txt").symlink_to("real.txt")
    >>> with writing_through_symlinks():
    ...     _ = atomic_write_text(d / "link.txt", "new")
    >>> (d / "real.txt").read_text(), (d / "link.txt").is_symlink()
    ('new', True)
    """
    token = _FOLLOW_SYMLINKS.set(enabled)
    try:
        yield
    finally:
        _FOLLOW_SYMLINKS.reset(token)


_KINDS = (
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISDIR, "a folder"),
)


def _not_regular(mode: int) -> str | None:
    for test, name in _KINDS:
        if test(mode):
            return name
    return None if stat.S_ISREG(mode) else "not a regular file"


def _destination(dest: Path, follow_symlinks: bool) -> Path:
    """The file to replace: ``dest`` itself, or a link's target when following links.

    Raises
    ------
    UnsafeDestinationError
        If it is not a regular file, or is a link and ``follow_symlinks`` is false.
    """
    try:
        st = os.lstat(dest)
    except FileNotFoundError:
        return dest
    if stat.S_ISLNK(st.st_mode):
        target = Path(os.path.realpath(dest))
        if not follow_symlinks:
            raise UnsafeDestinationError(
                f"cannot write {dest}: it is a symbolic link (to {target}); Handhold does not "
                "replace links: write to the target itself, or pass --follow-symlinks "
                "(follow_symlinks=True) to write through the link"
            )
        try:
            st = os.stat(target)
        except FileNotFoundError:
            return target
        dest = target
    kind = _not_regular(st.st_mode)
    if kind is not None:
        raise UnsafeDestinationError(
            f"cannot write {dest}: it is {kind}, not a regular file; Handhold only replaces "
            "regular files (it would put a new file where that one is): choose a file path"
        )
    return dest


_TEMPORARY = r"\.{name}\.(?:(\d+)\.)?[A-Za-z0-9_]+\.tmp\Z"


def _remove_stale_temporaries(folder: Path, name: str) -> None:
    """Delete temporaries of ``name`` left in ``folder`` by a killed write."""
    pattern = re.compile(_TEMPORARY.format(name=re.escape(name)))
    now = time.time()
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    for entry in entries:
        m = pattern.match(entry.name)
        if m is None:
            continue
        try:
            st = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if not stat.S_ISREG(st.st_mode):
            continue
        old = now - st.st_mtime > STALE_TEMPORARY_S
        pid = int(m.group(1)) if m.group(1) else None
        if old or (pid is not None and pid != os.getpid() and not _alive(pid)):
            with contextlib.suppress(OSError):
                os.unlink(entry.path)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # another user's process (or a PID we cannot ask about): keep its file
    return True


def atomic_write_bytes(
    path: str | os.PathLike[str], data: bytes, *, follow_symlinks: bool | None = None
) -> Path:
    """Write ``data`` to ``path`` atomically and return the resolved path.

    Parameters
    ----------
    path : path-like
        Destination file. Its folder must exist. It must be a regular file or not exist.
    data : bytes
        The whole new content.
    follow_symlinks : bool, optional
        Write through a symbolic link (replace its target). Default: refuse links, unless
        inside :func:`writing_through_symlinks`.

    Raises
    ------
    FileNotFoundError
        If the destination folder does not exist.
    UnsafeDestinationError
        If the destination is a device, a FIFO, a socket, a folder, or a symbolic link
        (without ``follow_symlinks``). Nothing is written.
    OSError
        If writing fails (disk full, no permission); the message names the file, and the
        old file (if any) is left whole.
    """
    follow = _FOLLOW_SYMLINKS.get() if follow_symlinks is None else follow_symlinks
    dest = _destination(Path(path), follow)
    folder = dest.parent if str(dest.parent) else Path(".")
    if not folder.is_dir():
        raise FileNotFoundError(f"cannot write {dest}: folder {folder} does not exist")
    _remove_stale_temporaries(folder, dest.name)
    try:
        fd, tmp_name = tempfile.mkstemp(
            prefix=f".{dest.name}.{os.getpid()}.", suffix=".tmp", dir=folder
        )
    except OSError as exc:
        raise _named(exc, dest) from exc
    try:
        # mkstemp makes the file 0600: give it the replaced file's mode, or the mode a
        # plain open() would give (0666 less the umask).
        try:
            mode = dest.stat().st_mode & 0o7777
        except FileNotFoundError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp_name, mode)
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp_name, dest)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_name)
        if isinstance(exc, OSError) and not isinstance(exc, UnsafeDestinationError):
            raise _named(exc, dest) from exc
        raise
    return dest.resolve()


def _named(exc: OSError, dest: Path) -> OSError:
    """``exc`` again, with a message that names the file being written."""
    reason = exc.strerror or str(exc)
    out = OSError(exc.errno, f"cannot write {dest}: {reason}")
    return out


def atomic_write_text(
    path: str | os.PathLike[str], text: str, *, follow_symlinks: bool | None = None
) -> Path:
    """Write ``text`` as UTF-8 to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode("utf-8"), follow_symlinks=follow_symlinks)


def resolve_inside(
    folder: str | os.PathLike[str],
    reference: str | os.PathLike[str],
    *,
    what: str,
    allow_outside: bool = False,
) -> Path:
    """The path ``reference`` names, relative to ``folder``, checked to stay inside it.

    Parameters
    ----------
    folder : path-like
        The folder of the file that holds the reference.
    reference : path-like
        The path as written in that file.
    what : str
        How messages name the reference, e.g. ``"wheel.xml: geometry mesh"``.
    allow_outside : bool, default False
        Accept a reference that leaves ``folder`` (the CLI's ``--allow-outside``).

    Returns
    -------
    pathlib.Path
        ``folder / reference`` (not resolved, so messages show the path as written).

    Raises
    ------
    OutsideFolderError
        If the reference is absolute, climbs out with ``..``, or reaches outside through
        a symbolic link, and ``allow_outside`` is false.

    Examples
    --------
    >>> resolve_inside("objects", "meshes/wheel.obj", what="wheel.xml: mesh").as_posix()
    'objects/meshes/wheel.obj'
    >>> resolve_inside("objects", "../secret.obj", what="wheel.xml: mesh")
    Traceback (most recent call last):
    ...
    handhold._io.OutsideFolderError: wheel.xml: mesh '../secret.obj' is outside the folder \
objects (it climbs out with '..'); Handhold only opens files inside the folder of the file \
that names them: move the file there, or pass --allow-outside (allow_outside=True) if you \
trust this file
    """
    base = Path(folder)
    ref = Path(reference)
    path = base / ref
    if allow_outside:
        return path
    why = None
    if ref.is_absolute() or ref.drive:
        why = "it is an absolute path"
    elif ".." in ref.parts:
        why = "it climbs out with '..'"
    else:
        real_base = Path(os.path.realpath(base))
        real = Path(os.path.realpath(path))
        if not real.is_relative_to(real_base):
            why = f"a symbolic link leads to {real}"
    if why is not None:
        raise OutsideFolderError(
            f"{what} {os.fspath(reference)!r} is outside the folder {base} ({why}); Handhold "
            "only opens files inside the folder of the file that names them: move the file "
            "there, or pass --allow-outside (allow_outside=True) if you trust this file"
        )
    return path

"""Atomic writes: whole files or nothing, with ordinary permissions."""

from __future__ import annotations

import errno
import os
import re
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from handhold._io import (
    STALE_TEMPORARY_S,
    OutsideFolderError,
    UnsafeDestinationError,
    atomic_write_bytes,
    atomic_write_text,
    resolve_inside,
    writing_through_symlinks,
)


def test_new_file_gets_umask_mode(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        p = atomic_write_text(tmp_path / "a.txt", "hello")
    finally:
        os.umask(old)
    assert p.read_text() == "hello"
    assert stat.S_IMODE(p.stat().st_mode) == 0o644


def test_replacing_keeps_mode_and_leaves_no_temp(tmp_path: Path) -> None:
    p = tmp_path / "b.bin"
    p.write_bytes(b"old")
    os.chmod(p, 0o640)
    atomic_write_bytes(p, b"new")
    assert p.read_bytes() == b"new"
    assert stat.S_IMODE(p.stat().st_mode) == 0o640
    assert sorted(x.name for x in tmp_path.iterdir()) == ["b.bin"]


def test_missing_folder_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"folder .* does not exist"):
        atomic_write_bytes(tmp_path / "nope" / "c.bin", b"x")


def test_failed_write_keeps_the_old_file(tmp_path: Path) -> None:
    p = tmp_path / "d.txt"
    p.write_text("whole")

    with pytest.raises(TypeError):
        atomic_write_bytes(p, "not bytes")  # type: ignore[arg-type]
    assert p.read_text() == "whole"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["d.txt"]


# ---- files the user did not name --------------------------------------------------------


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_fifo_is_not_replaced(tmp_path: Path) -> None:
    p = tmp_path / "pipe"
    os.mkfifo(p)
    with pytest.raises(
        UnsafeDestinationError,
        match=r"cannot write .*pipe: it is a FIFO \(named pipe\), not a regular file; Handhold "
        r"only replaces regular files",
    ):
        atomic_write_text(p, "x")
    assert stat.S_ISFIFO(os.lstat(p).st_mode)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["pipe"]


@pytest.mark.skipif(os.geteuid() != 0, reason="making a device node needs root")
def test_character_device_is_not_replaced(tmp_path: Path) -> None:
    p = tmp_path / "null"
    os.mknod(p, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    with pytest.raises(UnsafeDestinationError, match="it is a character device"):
        atomic_write_bytes(p, b"x")
    assert stat.S_ISCHR(os.lstat(p).st_mode)


def test_folder_is_not_replaced(tmp_path: Path) -> None:
    (tmp_path / "d").mkdir()
    with pytest.raises(UnsafeDestinationError, match="it is a folder, not a regular file"):
        atomic_write_bytes(tmp_path / "d", b"x")


def test_symlink_is_refused_unless_asked(tmp_path: Path) -> None:
    real = tmp_path / "real.txt"
    real.write_text("old")
    link = tmp_path / "link.txt"
    link.symlink_to(real)
    with pytest.raises(
        UnsafeDestinationError,
        match=r"it is a symbolic link \(to .*real.txt\); Handhold does not replace links: .*"
        r"--follow-symlinks",
    ):
        atomic_write_text(link, "new")
    assert link.is_symlink() and real.read_text() == "old"
    assert atomic_write_text(link, "new", follow_symlinks=True) == real.resolve()
    assert link.is_symlink() and real.read_text() == "new"
    with writing_through_symlinks():
        atomic_write_text(link, "newer")
    assert link.is_symlink() and real.read_text() == "newer"
    # A link to a device is still refused when following it.
    if hasattr(os, "mkfifo"):
        os.mkfifo(tmp_path / "fifo")
        (tmp_path / "to_fifo").symlink_to(tmp_path / "fifo")
        with pytest.raises(UnsafeDestinationError, match="it is a FIFO"):
            atomic_write_text(tmp_path / "to_fifo", "x", follow_symlinks=True)


def test_stale_temporaries_of_a_killed_write_are_removed(tmp_path: Path) -> None:
    p = tmp_path / "big.json"
    # A dead PID's temporary, an old one from before PIDs were in the name, a live
    # writer's (our parent's PID: alive), and someone else's file that only looks alike.
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    names = {
        "dead": f".big.json.{dead.pid}.abc123.tmp",
        "old": ".big.json.xyz789.tmp",
        "live": f".big.json.{os.getppid()}.def456.tmp",
        "other": ".other.json.1.abc.tmp",
    }
    for n in names.values():
        (tmp_path / n).write_bytes(b"partial")
    aged = time.time() - 2 * STALE_TEMPORARY_S
    os.utime(tmp_path / names["old"], (aged, aged))
    atomic_write_text(p, "{}")
    left = sorted(x.name for x in tmp_path.iterdir())
    assert left == sorted(["big.json", names["live"], names["other"]])


def test_disk_full_names_the_file(tmp_path: Path) -> None:
    # A file-size limit is a real, unprivileged way to make write() fail like a full disk.
    script = (
        "import resource, signal, sys\n"
        "from handhold._io import atomic_write_bytes\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))\n"
        "try:\n"
        "    atomic_write_bytes(sys.argv[1], b'x' * 100000)\n"
        "except OSError as exc:\n"
        "    print(exc)\n"
    )
    out = tmp_path / "out.bin"
    out.write_bytes(b"old")
    res = subprocess.run(
        [sys.executable, "-c", script, str(out)], capture_output=True, text=True, check=True
    )
    assert res.stdout.strip() == f"[Errno 27] cannot write {out}: File too large"
    assert out.read_bytes() == b"old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["out.bin"]


def test_no_space_left_names_the_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError, match=r"cannot write .*x.json: No space left on device") as info:
        atomic_write_text(tmp_path / "x.json", "{}")
    assert info.value.errno == errno.ENOSPC
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("reference", "why"),
    [
        ("../secret/secret.obj", "it climbs out with '..'"),
        ("a/../../secret.obj", "it climbs out with '..'"),
        ("/etc/passwd", "it is an absolute path"),
        ("x.obj", "a symbolic link leads to /etc/passwd"),
        ("sub/y.obj", "a symbolic link leads to /etc"),
    ],
)
def test_references_stay_inside_their_folder(tmp_path: Path, reference: str, why: str) -> None:
    (tmp_path / "x.obj").symlink_to("/etc/passwd")
    (tmp_path / "sub").symlink_to("/etc")
    with pytest.raises(OutsideFolderError, match=re.escape(why)):
        resolve_inside(tmp_path, reference, what="o.xml: mesh")
    assert resolve_inside(tmp_path, reference, what="m", allow_outside=True) == (
        tmp_path / reference
    )


def test_reference_inside_through_a_link_inside_is_fine(tmp_path: Path) -> None:
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "m.obj").write_text("v 0 0 0\n")
    (tmp_path / "alias.obj").symlink_to("meshes/m.obj")
    assert resolve_inside(tmp_path, "alias.obj", what="m") == tmp_path / "alias.obj"

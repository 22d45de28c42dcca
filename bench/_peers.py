"""Peer baselines for Handhold benchmarks, and a machine description for their headers.

The only peer so far is CGAL's SDF segmentation (Shapira, Shamir and Cohen-Or 2008),
run through the small C++ driver ``bench/cgal/sdf_segment.cpp`` with CGAL's default
parameters. ``bench/cgal/build.sh`` installs its Debian build dependencies if they
are missing and compiles it into ``bench/cgal/build/sdf_segment``.

This module is not part of the ``handhold`` package; benchmarks import it by path.
"""

from __future__ import annotations

import functools
import json
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

__all__ = ["CGAL_BINARY", "CGAL_BUILD_SCRIPT", "cgal_sdf", "machine_description"]

_CGAL_DIR = Path(__file__).resolve().parent / "cgal"

#: Build script for the CGAL driver (idempotent).
CGAL_BUILD_SCRIPT: Path = _CGAL_DIR / "build.sh"

#: The compiled CGAL driver.
CGAL_BINARY: Path = _CGAL_DIR / "build" / "sdf_segment"

#: Keys the CGAL driver prints in its JSON line.
_CGAL_KEYS = ("vertices", "faces", "sdf_s", "segmentation_s", "segments", "peak_rss_mb")


@functools.cache
def _ensure_cgal_built() -> None:
    """Run ``build.sh`` once per process (it skips compiling when up to date).

    Cached: after one successful run it is not run again in this process. A failed
    run raises and is not cached, so a later call tries again.

    Raises
    ------
    RuntimeError
        If the build script fails; the message carries its stderr.
    """
    proc = subprocess.run(
        ["bash", str(CGAL_BUILD_SCRIPT)],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0 or not CGAL_BINARY.is_file():
        raise RuntimeError(
            f"{CGAL_BUILD_SCRIPT} failed with exit code {proc.returncode}:\n{proc.stderr.strip()}"
        )


def cgal_sdf(
    off_path: str | os.PathLike[str],
    seg_out: str | os.PathLike[str] | None = None,
    timeout: float | None = None,
) -> dict[str, Any]:
    """Run CGAL SDF segmentation with default parameters on an OFF mesh.

    Runs ``CGAL::sdf_values`` (cone angle 2 pi / 3, 25 rays, postprocessing) and
    ``CGAL::segmentation_from_sdf_values`` (5 clusters, smoothing lambda 0.26).
    Runs ``build.sh`` first, once per process (it compiles only when needed).

    Parameters
    ----------
    off_path : str or os.PathLike
        Closed triangle mesh in OFF format.
    seg_out : str or os.PathLike, optional
        If given, the per-face segment ids are written there, one per line in
        face order (PSB ``.seg`` format).
    timeout : float, optional
        Seconds to wait for the driver before giving up; ``None`` waits forever.

    Returns
    -------
    dict
        The driver's JSON line: ``vertices`` (int), ``faces`` (int), ``sdf_s``
        (float, wall seconds of ``sdf_values``), ``segmentation_s`` (float, wall
        seconds of ``segmentation_from_sdf_values``), ``segments`` (int, number of
        segments) and ``peak_rss_mb`` (float, peak resident set size of the
        driver process in MiB, file reading included). Timings exclude reading
        the file.

    Raises
    ------
    RuntimeError
        If building fails, or the driver exits non-zero (unreadable file,
        non-triangle mesh, ...) or prints no valid JSON; the message carries
        its stderr.
    subprocess.TimeoutExpired
        If ``timeout`` elapses.
    """
    _ensure_cgal_built()
    cmd = [str(CGAL_BINARY), os.fspath(off_path)]
    if seg_out is not None:
        cmd.append(os.fspath(seg_out))
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(
            f"CGAL sdf_segment failed on {off_path} with exit code {proc.returncode}:\n"
            f"{proc.stderr.strip()}"
        )
    lines = proc.stdout.strip().splitlines()
    try:
        result: dict[str, Any] = json.loads(lines[-1])
    except (IndexError, json.JSONDecodeError) as exc:
        raise RuntimeError(
            f"CGAL sdf_segment printed no JSON for {off_path}:\n"
            f"stdout: {proc.stdout!r}\nstderr: {proc.stderr.strip()}"
        ) from exc
    missing = [k for k in _CGAL_KEYS if k not in result]
    if missing:
        raise RuntimeError(f"CGAL sdf_segment output lacks {missing}: {lines[-1]!r}")
    return result


def _cpu_model() -> str:
    """Return the CPU model name from ``/proc/cpuinfo``, or a fallback."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, sep, value = line.partition(":")
            if sep and key.strip() == "model name":
                return value.strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def _total_memory_gib() -> float | None:
    """Return total physical memory in GiB from ``/proc/meminfo``, if available."""
    kib_per_gib = 1024**2  # /proc/meminfo reports kB (KiB)
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) / kib_per_gib
    except (OSError, ValueError, IndexError):
        pass
    return None


def _os_name() -> str:
    """Return the OS pretty name (``/etc/os-release``) and kernel release."""
    name = platform.system()
    try:
        for line in Path("/etc/os-release").read_text().splitlines():
            if line.startswith("PRETTY_NAME="):
                name = line.partition("=")[2].strip().strip('"')
                break
    except OSError:
        pass
    return f"{name}, {platform.system()} {platform.release()}"


def machine_description() -> str:
    """Describe this machine in one line, for benchmark headers.

    Returns
    -------
    str
        CPU model, number of usable CPUs (as ``nproc`` counts them), total memory,
        OS and kernel, and Python version, separated by ``" | "``.

    Examples
    --------
    >>> "Python" in machine_description()
    True
    """
    try:
        ncpu = len(os.sched_getaffinity(0))  # what nproc reports
    except AttributeError:  # not on Linux
        ncpu = os.cpu_count() or 0
    mem = _total_memory_gib()
    mem_text = f"{mem:.1f} GiB RAM" if mem is not None else "unknown RAM"
    return " | ".join(
        [
            _cpu_model(),
            f"{ncpu} CPUs",
            mem_text,
            _os_name(),
            f"Python {platform.python_version()} ({platform.python_implementation()})",
        ]
    )

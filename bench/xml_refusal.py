"""How long a smart object file takes to be accepted or refused, for hostile shapes of file
up to the 16 MiB cap (issue 10's goal: every one under 2 s, at most 100 problems listed).

Prints one row per case: file size, wall and CPU seconds (medians of 3 runs; on a shared
machine the CPU seconds are what a quiet one takes), problems listed, and the last line
(the count of the rest, or why the file was refused whole).
Run: ``.venv/bin/python bench/xml_refusal.py`` (``--quick`` for the small sizes only).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from handhold.smartobject.xmlio import (
    MAX_ELEMENTS,
    MAX_ELEMENTS_OF_ONE_NAME,
    MAX_FILE_BYTES,
    check_bytes,
)

MUG = Path(__file__).resolve().parent.parent / "examples" / "mug" / "mug.xml"


def _mug() -> str:
    return MUG.read_text(encoding="utf-8")


def many_attributes(size: int) -> bytes:
    """One element with as many unknown attributes as fit (each a schema error)."""
    attr = 'a{}="1" '
    n = size // (len(attr) + 4)
    attrs = "".join(attr.format(i) for i in range(n))
    return _mug().replace('<geometry mesh="mug.obj"', f'<geometry {attrs}mesh="mug.obj"').encode()


def many_bad_values(size: int) -> bytes:
    """As many sections as fit, each with a radius that is not a number (schema errors)."""
    section = '      <section index="{i}" centre="0 0 0" radius="x" perimeter="1" axis="1 0 0"/>\n'
    n = size // len(section.format(i=100000))
    body = "".join(section.format(i=i) for i in range(n))
    text = _mug()
    at = text.index("    </tube>")
    return (text[:at] + body + text[at:]).encode()


def _into_positions(body: str) -> bytes:
    text = _mug()
    at = text.index("  <positions>\n") + len("  <positions>\n")
    return (text[:at] + body + text[at:]).encode()


def many_model_errors(size: int) -> bytes:
    """Schema-valid positions whose facing is zero (each a model error after the schema)."""
    pos = '    <position name="P{i}" position="0 0 0" facing="0 0 0"/>\n'
    n = size // len(pos.format(i=100000))
    body = "".join(pos.format(i=i) for i in range(n))
    return _into_positions(body)


def many_duplicates(size: int) -> bytes:
    """Schema-valid positions that all have the same name (cross-item problems)."""
    pos = '    <position name="Same" position="0 0 0" facing="0 0 1"/>\n'
    n = size // len(pos)
    return _into_positions(pos * n)


def valid_large(size: int) -> bytes:
    """A valid file: many tubes of valid sections (accepted)."""
    text = _mug()
    start = text.index('    <tube id="0"')
    stop = text.index("    </tube>") + len("    </tube>\n")
    tube = text[start:stop]
    n = max(1, size // len(tube))
    tubes = "".join(tube.replace('<tube id="0"', f'<tube id="{i}"') for i in range(n))
    return (text[:start] + tubes + text[stop:]).encode()


def at_the_limits(size: int) -> bytes:
    """As many elements as the element limits allow, every one an error after the schema:
    sections with a zero axis, keys with a zero rotation, positions of one name (``size``
    is ignored: the limits, not the byte cap, bound this file)."""
    text = _mug()
    section = (
        '      <section index="{i}" centre="0 0 0" radius="0.01" perimeter="1" axis="0 0 0"/>\n'
    )
    at = text.index("    </tube>")
    sections = "".join(section.format(i=i + 11) for i in range(MAX_ELEMENTS["section"] - 11))
    text = text[:at] + sections + text[at:]
    key = '        <key time="{t}" position="0 0 0" rotation="0 0 0 0"/>\n'
    keys = "".join(key.format(t=i) for i in range(MAX_ELEMENTS["key"] - 10))
    animation = (
        '  <animations>\n    <animation name="Hostile" node="none" duration="1">\n'
        "      <keyframes>\n"
        f"{keys}      </keyframes>\n    </animation>\n  </animations>\n"
    )
    pos = '    <position name="Same" position="0 0 0" facing="0 0 1"/>\n'
    text = text.replace(
        "  <positions>\n", "  <positions>\n" + pos * (MAX_ELEMENTS_OF_ONE_NAME - 10)
    )
    at = text.index("  <properties>")
    return (text[:at] + animation + text[at:]).encode()


CASES: dict[str, Callable[[int], bytes]] = {
    "many attributes": many_attributes,
    "many bad values": many_bad_values,
    "many model errors": many_model_errors,
    "many duplicate names": many_duplicates,
    "valid, large": valid_large,
    "at the element limits": at_the_limits,
}


def run(case: str, size: int, repeats: int = 3) -> tuple[int, float, float, int, str]:
    """Bytes, median wall and CPU seconds, problems listed, the last line."""
    data = CASES[case](size)
    times, cpu = [], []
    problems: list = []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        _, problems = check_bytes(data, where="bench.xml")
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    last = problems[-1].message if problems else "accepted"
    return len(data), statistics.median(times), statistics.median(cpu), len(problems), last


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes only")
    args = ap.parse_args()
    sizes = [170_000, 2_100_000] + ([] if args.quick else [9_500_000, MAX_FILE_BYTES - 65_536])
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}")  # fmt: skip
    print(f"load average {os.getloadavg()[0]:.1f} (CPU seconds are what a quiet machine takes)")
    print(f"{'case':22} {'bytes':>10} {'seconds':>8} {'CPU s':>6} {'listed':>7}  last line")
    for case in CASES:
        for size in sizes if case != "at the element limits" else sizes[:1]:
            n, sec, cpu, listed, last = run(case, size)
            print(f"{case:22} {n:>10} {sec:8.3f} {cpu:6.3f} {listed:>7}  {last[:70]}")


if __name__ == "__main__":
    main()

"""How long reading and writing a smart object takes: the four bundled examples and a
valid file of many tubes (``xml_refusal.valid_large``) at 170 kB and 2.1 MB.

Per file: bytes, the median of ``--repeat`` runs of ``handhold.smartobject.from_xml``
(every gate: prolog, parse, schema, model, cross-item checks) and of
``handhold.smartobject.to_xml`` (the canonical writer, schema-validated before it returns),
and whether the written bytes equal the file (the examples are stored in canonical form).

Run: ``.venv/bin/python bench/smartobject_io.py [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _peers
from handhold import smartobject
from xml_refusal import valid_large

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _median_s(work: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        work()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs per file and direction")
    args = ap.parse_args()
    files = {p.stem: p.read_bytes() for p in sorted(EXAMPLES.glob("*/*.xml"))}
    files |= {f"valid_large {n // 1000} kB": valid_large(n) for n in (170_000, 2_100_000)}
    print(f"# Smart object read/write — {_peers.machine_description()}")
    print(f"# median of {args.repeat} runs\n")
    print(f"{'file':<24}{'bytes':>10}{'read s':>9}{'write s':>9}  canonical")
    print("-" * 63)
    for name, data in files.items():
        obj = smartobject.from_xml(data, where=name)
        read_s = _median_s(functools.partial(smartobject.from_xml, data, where=name), args.repeat)
        write_s = _median_s(functools.partial(smartobject.to_xml, obj), args.repeat)
        same = "yes" if smartobject.to_xml(obj) == data else "no"
        print(f"{name:<24}{len(data):>10}{read_s:>9.4f}{write_s:>9.4f}  {same}")


if __name__ == "__main__":
    main()

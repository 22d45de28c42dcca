"""Hostile smart object files are refused quickly, with at most the first 100 problems
listed and a count of the rest (bench/xml_refusal.py measures the times)."""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path

import pytest
from handhold.smartobject.xmlio import MAX_PROBLEMS, check_bytes

BENCH = Path(__file__).resolve().parents[2] / "bench" / "xml_refusal.py"
_spec = importlib.util.spec_from_file_location("xml_refusal", BENCH)
assert _spec is not None and _spec.loader is not None
cases = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases)


@pytest.mark.parametrize(
    ("case", "first", "rest"),
    [
        ("many bad values", "<section> attribute radius: 'x' is not a positive number.", 900),
        ("many model errors", "position 'P0': facing (0.0, 0.0, 0.0) is zero", 2598),
        ("many duplicate names", "duplicate name 'Same': the position 'Same' already has it", 2732),
    ],
)
def test_problems_are_capped_and_counted(case: str, first: str, rest: int) -> None:
    data = cases.CASES[case](170_000)
    t0 = time.perf_counter()
    obj, problems = check_bytes(data, where="h.xml")
    seconds = time.perf_counter() - t0
    assert obj is None
    assert len(problems) == MAX_PROBLEMS + 1
    assert first in problems[0].message and problems[0].line > 0 and problems[0].column > 0
    assert [(p.line, p.column) for p in problems[:-1]] == sorted(
        (p.line, p.column) for p in problems[:-1]
    )
    assert str(problems[-1]) == (
        f"h.xml: ... and {rest} more problems not listed (only the first 100 are): fix these "
        "and check the file again"
    )
    # Was 101 s for the attributes case (quadratic); the goal is < 2 s at 16 MiB, see
    # bench/xml_refusal.py. The bound here is only generous enough for a loaded CI box.
    assert seconds < 10


def test_a_tag_with_thousands_of_attributes_is_one_problem() -> None:
    # Was 101 s: the schema reported each of the 14,166 attributes and the locator
    # rescanned the tag for each.
    data = cases.CASES["many attributes"](170_000)
    t0 = time.perf_counter()
    _, problems = check_bytes(data, where="h.xml")
    assert time.perf_counter() - t0 < 10
    assert [str(p) for p in problems] == [
        "h.xml:4:3: <geometry> has 14169 attributes; no element of the format has more than "
        "32: the file is damaged or hostile"
    ]


def test_every_attribute_problem_points_at_its_own_attribute() -> None:
    data = cases.CASES["many attributes"](240)
    _, problems = check_bytes(data, where="h.xml")
    text = data.decode()
    line = text.splitlines()[problems[0].line - 1]
    for p in problems[:5]:
        name = p.message.split("'")[1]
        assert line[p.column - 1 :].startswith(f'{name}="1"')


def test_a_gigantic_start_tag_is_refused_in_words() -> None:
    data = cases._mug().replace('name="Mug"', 'name="' + "a" * 11_000_000 + '"', 1).encode()
    _, [problem] = check_bytes(data, where="h.xml")
    assert "larger than the parser's limit (10 MB)" in problem.message
    assert "XML_PARSE_HUGE" not in problem.message

"""Hostile smart object files are refused quickly, with at most the first 100 problems
listed and a count of the rest (bench/xml_refusal.py measures the times)."""

from __future__ import annotations

import importlib.util
import re
import time
from pathlib import Path

import pytest
from handhold.smartobject.xmlio import (
    MAX_ELEMENTS,
    MAX_ELEMENTS_OF_ONE_NAME,
    MAX_ELEMENTS_TOTAL,
    MAX_PROBLEMS,
    check_bytes,
)

BENCH = Path(__file__).resolve().parents[2] / "bench" / "xml_refusal.py"
_spec = importlib.util.spec_from_file_location("xml_refusal", BENCH)
assert _spec is not None and _spec.loader is not None
cases = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases)


@pytest.mark.parametrize(
    ("case", "first", "rest"),
    [
        ("many bad values", "<section> attribute radius: 'x' is not a positive number.", 488),
        ("many model errors", "position 'P0': facing (0.0, 0.0, 0.0) is zero", 1487),
        ("many duplicate names", "duplicate name 'Same': the position 'Same' already has it", 1565),
    ],
)
def test_problems_are_capped_and_counted(case: str, first: str, rest: int) -> None:
    data = cases.CASES[case](100_000)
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


def test_more_elements_of_one_name_than_the_limit_are_refused_whole() -> None:
    # A 16 MiB file of 266,000 positions took 9 s to check one by one (issue 10).
    over = cases.CASES["many duplicate names"](170_000)
    _, problems = check_bytes(over, where="h.xml")
    assert [str(p) for p in problems] == [
        f"h.xml: the file has 2834 <position> elements; a smart object may have at most "
        f"{MAX_ELEMENTS_OF_ONE_NAME}: the file is damaged or hostile"
    ]
    # One under the limit is checked element by element.
    text = cases._mug()
    pos = '    <position name="P{}" position="0 0 0" facing="0 0 1"/>\n'
    at_limit = "".join(pos.format(i) for i in range(MAX_ELEMENTS_OF_ONE_NAME - 1))
    obj, problems = check_bytes(
        text.replace("  <positions>\n", "  <positions>\n" + at_limit).encode(), where="h.xml"
    )
    assert problems == [] and obj is not None and len(obj.positions) == MAX_ELEMENTS_OF_ONE_NAME


def test_sections_and_keys_have_their_own_limits_and_all_elements_one() -> None:
    text = cases._mug()
    section = (
        '      <section index="{}" centre="0 0 0" radius="0.01" perimeter="1" axis="1 0 0"/>\n'
    )
    at = text.index("    </tube>")
    n = MAX_ELEMENTS["section"] - 11 + 1  # the mug has 11
    over = text[:at] + "".join(section.format(i + 11) for i in range(n)) + text[at:]
    _, problems = check_bytes(over.encode(), where="h.xml")
    assert [p.message for p in problems] == [
        f"the file has {MAX_ELEMENTS['section'] + 1} <section> elements; a smart object may "
        f"have at most {MAX_ELEMENTS['section']}: the file is damaged or hostile"
    ]
    # Many names each under its limit, too many in all.
    k = MAX_ELEMENTS_TOTAL // 1_500 + 1
    blocks = "".join(f"<x{j}/>" * 1_500 for j in range(k))
    data = text.replace("</smartObject>", blocks + "</smartObject>").encode()
    _, problems = check_bytes(data, where="h.xml")
    total = len(re.findall(r"<[A-Za-z_]", text)) + 1_500 * k
    assert [p.message for p in problems] == [
        f"the file has {total} elements; a smart object may have at most "
        f"{MAX_ELEMENTS_TOTAL}: the file is damaged or hostile"
    ]


def test_a_file_at_every_limit_is_checked_in_seconds() -> None:
    data = cases.CASES["at the element limits"](0)
    t0 = time.process_time()
    _, problems = check_bytes(data, where="h.xml")
    assert time.process_time() - t0 < 10  # 0.8 s of CPU here; bench/xml_refusal.py measures
    assert len(problems) == MAX_PROBLEMS + 1


def test_the_writer_refuses_what_the_reader_would() -> None:
    from dataclasses import replace

    from handhold.smartobject import SmartObjectError, load
    from handhold.smartobject.xmlio import to_xml

    obj = load(cases.MUG)
    extra = (replace(obj.positions[0], name=f"P{i}") for i in range(2_001 - len(obj.positions)))
    many = (*obj.positions, *extra)
    with pytest.raises(SmartObjectError) as exc:
        to_xml(replace(obj, positions=many))
    assert str(exc.value).endswith(
        "cannot write 'Mug': it has 2001 <position> elements; a smart object may have at most "
        "2000: the file is damaged or hostile"
    )

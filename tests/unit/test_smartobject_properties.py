"""Property-based tests: random valid smart objects round-trip; random damage never crashes."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

from handhold import smartobject
from handhold.grasp import (
    MAX_POSTURES_LIMIT,
    ROLL_BOUNDS_RAD,
    SPREAD_BOUNDS_RAD,
    TILT_BOUNDS_RAD,
    TOLERANCE_MAX_M,
    GraspParams,
)
from handhold.kinds import NEIGHBOUR_KINDS, STOP_RULES, TUBE_KINDS
from handhold.smartobject import (
    Features,
    FeatureSection,
    FeatureTube,
    Geometry,
    GraspParamSet,
    Key,
    Keyframes,
    Rotate,
    SmartObject,
    Translate,
    TubeEndInfo,
    xmlio,
)
from handhold.smartobject.model import PROPERTY_UNITS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

NAMES = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,12}", fullmatch=True)
FINITE = st.floats(allow_nan=False, allow_infinity=False)
POSITIVE = st.floats(min_value=5e-324, allow_nan=False, allow_infinity=False)
NON_NEGATIVE = st.floats(min_value=0.0, allow_nan=False, allow_infinity=False)
VEC3 = st.tuples(FINITE, FINITE, FINITE)
# XML 1.0 text, with the characters that need escaping or care (CR, "]]>", markup).
TEXT = st.text(
    alphabet=st.one_of(
        st.characters(min_codepoint=0x20, max_codepoint=0xD7FF),
        st.sampled_from(["\t", "\n", "\r", "<", ">", "&", "]", '"', "'", "\U0001f600"]),
    ),
    max_size=30,
)
DIGITS = ("thumb", "index", "middle", "ring", "little")


@st.composite
def directions(draw: st.DrawFn) -> tuple[float, float, float]:
    v = draw(st.tuples(*[st.floats(-10, 10, allow_nan=False)] * 3))
    return v if math.hypot(*v) > 1e-3 else (0.0, 0.0, 1.0)


@st.composite
def quaternions(draw: st.DrawFn) -> tuple[float, float, float, float]:
    q = draw(st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4))
    n = math.sqrt(sum(c * c for c in q))
    if n < 0.1:
        return (0.0, 0.0, 0.0, 1.0)
    x, y, z, w = (c / n for c in q)
    return (x, y, z, w)


def value_or_range(lo: float = -10.0, hi: float = 10.0) -> st.SearchStrategy[object]:
    one = st.floats(lo, hi, allow_nan=False)
    return st.one_of(one, st.tuples(one, one).map(lambda t: (min(t), max(t))))


@st.composite
def param_sets(draw: st.DrawFn, name: str) -> GraspParamSet:
    hands = draw(st.sampled_from([("right",), ("left",), ("left", "right"), ("right", "left")]))
    fingers = draw(st.lists(st.sampled_from(DIGITS), min_size=1, max_size=5, unique=True))
    return GraspParamSet(
        name,
        hands=hands,
        params=GraspParams(
            wrist_position=draw(value_or_range(0.0, 1.0)),  # type: ignore[arg-type]
            wrist_roll_rad=draw(value_or_range(*ROLL_BOUNDS_RAD)),  # type: ignore[arg-type]
            wrist_tilt_rad=draw(value_or_range(*TILT_BOUNDS_RAD)),  # type: ignore[arg-type]
            spread_rad=draw(value_or_range(*SPREAD_BOUNDS_RAD)),  # type: ignore[arg-type]
            touch_tolerance_m=draw(st.floats(5e-324, TOLERANCE_MAX_M)),
            thumb=draw(st.sampled_from(["closed", "side"])),
            fingers=tuple(fingers),
            max_postures=draw(st.integers(1, MAX_POSTURES_LIMIT)),
            seed=draw(st.integers(0, 2**32 - 1)),
        ),
    )


@st.composite
def smart_objects(draw: st.DrawFn) -> SmartObject:
    pool = iter(draw(st.lists(NAMES, min_size=40, max_size=40, unique=True)))
    tube_ids = draw(st.lists(st.integers(0, 10_000), max_size=3, unique=True))
    tubes = []
    for tid in tube_ids:
        n = draw(st.integers(1, 6))
        sections = tuple(
            FeatureSection(
                i, draw(VEC3), draw(POSITIVE), draw(NON_NEGATIVE), draw(VEC3), draw(st.booleans())
            )
            for i in range(n)
        )
        end = st.builds(
            TubeEndInfo,
            st.sampled_from(STOP_RULES),
            st.sampled_from(NEIGHBOUR_KINDS),
            st.integers(-1, 99),
        )
        tubes.append(
            FeatureTube(
                tid,
                draw(st.sampled_from(TUBE_KINDS)),
                draw(POSITIVE),
                draw(FINITE),
                (draw(end), draw(end)),
                sections,
            )
        )
    n_faces = draw(st.integers(0, 10**6))
    features = Features(
        draw(st.integers(0, 10**6)),
        n_faces,
        draw(NON_NEGATIVE),
        tuple(draw(st.lists(POSITIVE, max_size=4))),
        tuple(tubes),
    )
    mesh = draw(st.from_regex(r"[a-z][a-z0-9_.-]{0,8}(/[a-z0-9_.-]{1,8}){0,2}", fullmatch=True))
    geometry = Geometry(
        mesh, draw(st.sampled_from(["m", "cm", "mm", "in"])), draw(st.sampled_from(["+Y", "+Z"]))
    )
    so = SmartObject(next(pool), geometry, features, draw(st.none() | TEXT))

    cuts = sorted(set(draw(st.lists(st.integers(0, n_faces), max_size=6))))
    ranges = [(a, b) for a, b in itertools.pairwise(cuts) if a < b]
    for _ in range(draw(st.integers(0, 4))):
        names = [n.name for n in so.nodes]
        parent = draw(st.none() | st.sampled_from(names)) if names else None
        faces = [ranges.pop()] if ranges and draw(st.booleans()) else []
        so.add_node(
            next(pool),
            parent=parent,
            position=draw(VEC3),
            rotation=draw(quaternions()),
            faces=faces,
        )
    nodes = [n.name for n in so.nodes]
    maybe_node = (st.none() | st.sampled_from(nodes)) if nodes else st.none()

    for _ in range(draw(st.integers(0, 2))):
        usable = [t for t in tubes if len(t.sections) >= 2]
        if not usable:
            break
        tube = draw(st.sampled_from(usable))
        n = len(tube.sections)
        start = draw(st.integers(0, n - 2))
        stop = draw(st.integers(start + 2, n))
        psets = [draw(param_sets(f"p{i}")) for i in range(draw(st.integers(1, 2)))]
        so.add_grasp_region(
            next(pool),
            tube=tube.id,
            sections=(start, stop),
            params=psets,
            node=draw(maybe_node),
            activities=draw(st.lists(NAMES, max_size=3, unique=True)),
        )
    for _ in range(draw(st.integers(0, 2))):
        so.add_position(
            next(pool), position=draw(VEC3), facing=draw(directions()), node=draw(maybe_node)
        )
    for _ in range(draw(st.integers(0, 2))):
        hand = draw(st.sampled_from(["left", "right"]))
        region = params = None
        fitting = [(r.name, p.name) for r in so.grasp_regions for p in r.params if hand in p.hands]
        if fitting and draw(st.booleans()):
            region, params = draw(st.sampled_from(fitting))
            if draw(st.booleans()):
                params = None
        so.add_hand_target(
            next(pool),
            hand=hand,
            position=draw(VEC3),  # type: ignore[arg-type]
            rotation=draw(quaternions()),
            node=draw(maybe_node),
            region=region,
            params=params,
        )
    for _ in range(draw(st.integers(0, 2)) if nodes else 0):
        duration = draw(st.floats(1e-3, 1e3))
        kind = draw(st.sampled_from(["rotate", "translate", "keyframes"]))
        motion: Rotate | Translate | Keyframes
        if kind == "rotate":
            motion = Rotate(draw(directions()), draw(FINITE))
        elif kind == "translate":
            motion = Translate(draw(directions()), draw(FINITE))
        else:
            times = sorted(set(draw(st.lists(st.floats(0, duration), min_size=1, max_size=4))))
            motion = Keyframes(tuple(Key(t, draw(VEC3), draw(quaternions())) for t in times))
        so.add_animation(
            next(pool), node=draw(st.sampled_from(nodes)), duration_s=duration, motion=motion
        )
    if draw(st.booleans()):
        so.set_property("mass", draw(POSITIVE))
    if draw(st.booleans()):
        so.set_property("material", draw(TEXT.filter(bool)))
    if draw(st.booleans()):
        so.set_property("centerOfMass", draw(VEC3))
    for _ in range(draw(st.integers(0, 4))):
        kind = draw(st.sampled_from(["string", "float", "integer", "boolean", "vec3"]))
        numeric = kind in ("float", "integer", "vec3")
        unit = draw(st.none() | st.sampled_from(PROPERTY_UNITS)) if numeric else None
        value = {
            "string": TEXT,
            "float": FINITE,
            "integer": st.integers(-(2**63), 2**63 - 1),
            "boolean": st.booleans(),
            "vec3": VEC3,
        }[kind]
        so.set_property(next(pool), draw(value), type=kind, unit=unit)  # type: ignore[arg-type]
    positions = [p.name for p in so.positions]
    targets = [h.name for h in so.hand_targets]
    for _ in range(draw(st.integers(0, 2))):
        so.add_slot(
            next(pool),
            positions=draw(st.lists(st.sampled_from(positions), unique=True)) if positions else [],
            hand_targets=draw(st.lists(st.sampled_from(targets), unique=True)) if targets else [],
            activities=draw(st.lists(NAMES, max_size=2, unique=True)),
        )
    for _ in range(draw(st.integers(0, 2))):
        so.add_behaviour(next(pool), draw(TEXT), activity=draw(st.none() | NAMES))
    return so


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(smart_objects())
def test_random_valid_objects_round_trip(so: SmartObject) -> None:
    data = smartobject.to_xml(so)
    back = smartobject.from_xml(data)
    assert back == so
    assert smartobject.to_xml(back) == data


@settings(
    max_examples=5,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(so=smart_objects())
def test_random_objects_round_trip_through_files(so: SmartObject, tmp_path: Path) -> None:
    path = smartobject.save(so, tmp_path / "so.xml")
    first = path.read_bytes()
    again = smartobject.load(path)
    assert again == so
    assert smartobject.save(again, path).read_bytes() == first


BASE = (
    Path(__file__)
    .with_name("test_smartobject.py")
    .read_text(encoding="utf-8")
    .split('BASE = """\\\n', 1)[1]
    .split('"""', 1)[0]
    .encode("utf-8")
)


@settings(max_examples=200, deadline=None)
@given(st.data())
def test_damaged_files_give_problems_never_exceptions(data: st.DataObject) -> None:
    text = bytearray(BASE)
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(text) - 1))
        op = data.draw(st.sampled_from(["delete", "replace", "insert"]))
        byte = data.draw(st.sampled_from(list(b'<>/="&; :0-9aZ\n\x00\xff')))
        if op == "delete":
            del text[i]
        elif op == "replace":
            text[i] = byte
        else:
            text.insert(i, byte)
    obj, problems = xmlio.check_bytes(bytes(text), where="x.xml")
    assert (obj is None) == bool(problems)
    for p in problems:
        assert str(p).startswith("x.xml:") and p.message


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=300))
def test_random_bytes_give_problems_never_exceptions(blob: bytes) -> None:
    obj, problems = xmlio.check_bytes(blob, where="x.xml")
    assert obj is None and problems

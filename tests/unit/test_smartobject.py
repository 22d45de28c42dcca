"""Smart objects: the schema, the data model, round trips and every error with its location."""

from __future__ import annotations

import contextlib
import math
import os
import time
from pathlib import Path

import numpy as np
import pytest
from handhold import Mesh, analyze, smartobject, synthetic
from handhold.grasp import GraspParams, GraspRegion
from handhold.hand import DIGITS
from handhold.smartobject import (
    NAMESPACE,
    Animation,
    Behaviour,
    Features,
    FeatureSection,
    FeatureTube,
    FieldError,
    Geometry,
    GraspParamSet,
    HandTarget,
    Key,
    Keyframes,
    Node,
    Position,
    Property,
    Rotate,
    Slot,
    SmartObject,
    SmartObjectError,
    Translate,
    TubeEndInfo,
    check_file,
    schema,
    schema_path,
    xmlio,
)

# The canonical form of a small object with every element. Line and column numbers in
# the error table below refer to this text.
BASE = """\
<?xml version="1.0" encoding="UTF-8"?>
<smartObject xmlns="urn:handhold:smartobject:1" name="Crank">
  <description>A test crank.</description>
  <geometry mesh="crank.obj" unit="m" up="+Y">
    <node name="arm" position="0.0 0.05 0.0" rotation="0.0 0.0 0.0 1.0" faces="0:150">
      <node name="grip" position="0.0 0.0 0.0" rotation="0.0 0.0 0.0 1.0" faces="150:196"/>
    </node>
  </geometry>
  <features nVertices="100" nFaces="196" diagonal="0.3" radii="0.02 0.03">
    <tube id="0" kind="handle" scaleRadius="0.02" convexity="0.8">
      <end stop="body" touches="body" touchesId="0"/>
      <end stop="body" touches="body" touchesId="0"/>
      <section index="0" centre="0.1 0.0 0.0" radius="0.01" perimeter="0.0628" axis="0.0 1.0 0.0"/>
      <section index="1" centre="0.1 0.02 0.0" radius="0.01" perimeter="0.0628" axis="0.0 1.0 0.0"/>
      <section index="2" centre="0.1 0.04 0.0" radius="0.01" perimeter="0.0628" axis="0.0 1.0 0.0"/>
      <section index="3" centre="0.1 0.06 0.0" radius="0.01" perimeter="0.0628" axis="0.0 1.0 0.0"/>
      <section index="4" centre="0.1 0.08 0.0" radius="0.01" perimeter="0.0628" axis="0.0 1.0 0.0"/>
    </tube>
  </features>
  <graspRegions>
    <graspRegion name="Grip" tube="0" sections="1:4" node="grip" activities="turn">
      <graspParams name="power" hands="right" thumb="closed" maxPostures="64" seed="0">
        <wristPosition min="0.3" max="0.7"/>
        <wristRoll unit="rad" min="-0.5" max="0.5"/>
        <wristTilt unit="rad" value="0.0"/>
        <spread unit="rad" value="0.08726646259971647"/>
        <touchTolerance unit="m" value="0.002"/>
        <fingers>thumb index middle ring little</fingers>
      </graspParams>
    </graspRegion>
  </graspRegions>
  <positions>
    <position name="Front" position="0.0 0.0 0.5" facing="0.0 0.0 -1.0"/>
  </positions>
  <handTargets>
    <handTarget name="RightHand" hand="right" position="0.1 0.04 0.05" rotation="0.0 0.0 0.0 1.0" node="grip" region="Grip" params="power"/>
  </handTargets>
  <animations>
    <animation name="Crank" node="arm" duration="2.0">
      <rotate axis="0.0 0.0 1.0" angle="6.283185307179586" unit="rad"/>
    </animation>
  </animations>
  <properties>
    <mass unit="kg">1.5</mass>
    <material>steel</material>
    <property name="Cranked" type="boolean">false</property>
  </properties>
  <slots>
    <slot name="user" positions="Front" handTargets="RightHand" activities="turn"/>
  </slots>
  <behaviours>
    <behaviour name="Use" activity="turn"><![CDATA[Human.Reach(Crank.RightHand)
]]></behaviour>
  </behaviours>
</smartObject>
"""  # noqa: E501

SI = (
    "; Handhold files are in SI units (metres, radians, seconds, kilograms): convert the value "
    "(degrees x pi/180, millimetres / 1000, grams / 1000)"
)


def crank() -> SmartObject:
    """BASE built through the Python API."""
    sections = tuple(
        FeatureSection(i, (0.1, 0.02 * i, 0.0), 0.01, 0.0628, (0.0, 1.0, 0.0)) for i in range(5)
    )
    ends = (TubeEndInfo("body", "body", 0), TubeEndInfo("body", "body", 0))
    tube = FeatureTube(0, "handle", 0.02, 0.8, ends, sections)
    so = SmartObject(
        "Crank",
        Geometry("crank.obj"),
        Features(100, 196, 0.3, (0.02, 0.03), (tube,)),
        description="A test crank.",
    )
    so.add_node("arm", position=(0.0, 0.05, 0.0), faces=[(0, 150)])
    so.add_node("grip", parent="arm", faces=[(150, 196)])
    so.add_grasp_region(
        "Grip",
        tube=0,
        sections=(1, 4),
        node="grip",
        activities=["turn"],
        params=[
            GraspParamSet.of("power", hands=("right",), wrist_roll_rad=(-0.5, 0.5), fingers=DIGITS)
        ],
    )
    so.add_position("Front", position=(0.0, 0.0, 0.5), facing=(0.0, 0.0, -1.0))
    so.add_hand_target(
        "RightHand",
        hand="right",
        position=(0.1, 0.04, 0.05),
        node="grip",
        region="Grip",
        params="power",
    )
    so.add_animation("Crank", node="arm", duration_s=2.0, motion=Rotate((0, 0, 1), 2 * math.pi))
    so.set_property("Cranked", False)
    so.set_property("material", "steel")
    so.set_property("mass", 1.5)
    so.add_slot("user", positions=["Front"], hand_targets=["RightHand"], activities=["turn"])
    so.add_behaviour("Use", "Human.Reach(Crank.RightHand)\n", activity="turn")
    return so


def problems(text: str) -> list[str]:
    obj, found = xmlio.check_bytes(text.encode("utf-8"), where="crank.xml")
    assert (obj is None) == bool(found)
    return [str(p) for p in found]


# ---- the schema and the canonical writer ------------------------------------------------


def test_schema_ships_with_the_package() -> None:
    path = schema_path()
    assert path.name == "smartobject-1.xsd" and path.is_file()
    assert f'targetNamespace="{NAMESPACE}"' in path.read_text(encoding="utf-8")
    assert NAMESPACE == "urn:handhold:smartobject:1"
    assert schema() is schema()  # compiled once


def test_api_object_writes_the_canonical_text() -> None:
    assert smartobject.to_xml(crank()).decode("utf-8") == BASE


def test_base_reads_back_to_the_api_object() -> None:
    assert smartobject.from_xml(BASE.encode()) == crank()
    assert problems(BASE) == []


def test_save_load_save_is_lossless_and_byte_identical(tmp_path: Path) -> None:
    so = crank()
    first = smartobject.save(so, tmp_path / "a.xml")
    loaded = smartobject.load(first)
    assert loaded == so and loaded.source == first
    second = smartobject.save(loaded, tmp_path / "b.xml")
    assert second.read_bytes() == first.read_bytes() == BASE.encode()


def test_hand_written_file_is_canonical_after_the_first_save(tmp_path: Path) -> None:
    # Non-canonical but valid: attribute order, number spellings, omitted defaults,
    # children of graspParams in another order, comments, no XML declaration.
    text = (
        BASE.replace('<?xml version="1.0" encoding="UTF-8"?>\n', "<!-- by hand -->\n")
        .replace('position="0.0 0.05 0.0" rotation="0.0 0.0 0.0 1.0"', 'position="0 .05 0"')
        .replace(
            '<position name="Front" position="0.0 0.0 0.5" facing="0.0 0.0 -1.0"/>',
            '<position facing="0 0 -1E0" name="Front" position="0 0 5e-1"/>',
        )
        .replace(
            '<wristPosition min="0.3" max="0.7"/>\n        <wristRoll unit="rad" min="-0.5"'
            ' max="0.5"/>',
            '<wristRoll max="+0.50" min="-0.5" unit="rad"/>\n        <wristPosition min="0.3"'
            ' max="0.7"/>',
        )
        .replace(' thumb="closed" maxPostures="64" seed="0"', "")
        .replace('        <touchTolerance unit="m" value="0.002"/>\n', "")
    )
    assert text != BASE
    path = tmp_path / "hand.xml"
    path.write_text(text, encoding="utf-8")
    once = smartobject.load(path)
    assert once == crank()
    smartobject.save(once, path)
    assert path.read_text(encoding="utf-8") == BASE
    smartobject.save(smartobject.load(path), path)
    assert path.read_text(encoding="utf-8") == BASE


def test_scripts_with_cdata_terminator_and_carriage_returns_round_trip() -> None:
    so = crank()
    for script in ["a ]]> b < c & d", "line\r\nnext\r", "", "  leading and trailing  \n\n"]:
        so.behaviours[0] = Behaviour("Use", script, "turn")
        data = smartobject.to_xml(so)
        back = smartobject.from_xml(data)
        assert back.behaviours[0].script == script
        assert smartobject.to_xml(back) == data


def test_description_and_strings_keep_whitespace_and_markup() -> None:
    so = crank()
    so.description = " two\n  lines <b>&amp; </b>\t"
    so.set_property("note", "")
    so.set_property("label", " x ]]> <y/> ")
    back = smartobject.from_xml(smartobject.to_xml(so))
    assert back == so
    assert back.get_property("note").value == ""


def test_every_grasp_param_round_trips_and_maps_to_grasp_params() -> None:
    params = GraspParams(
        wrist_position=0.25,
        wrist_roll_rad=(-1.0, 2.0),
        wrist_tilt_rad=(0.0, 0.1),
        touch_tolerance_m=0.003,
        thumb="side",
        spread_rad=0.2,
        fingers=("thumb", "index"),
        max_postures=12,
        seed=7,
        depth=0.4,
        grasp_type="power",
    )
    p = GraspParamSet("side", hands=("left", "right"), params=params)
    so = crank()
    so.add_grasp_params("Grip", p)
    back = smartobject.from_xml(smartobject.to_xml(so)).grasp_region("Grip").param_set("side")
    assert back == p
    assert back.to_grasp_params() == params
    assert GraspParamSet.from_grasp_params("d", GraspParams()) == GraspParamSet("d")
    assert GraspParamSet("d").params == GraspParams()


def test_grasp_type_depth_and_auto_fingers_round_trip() -> None:
    """``graspType`` and ``depth`` are stored; ``fingers='auto'`` is the absent element."""
    hook = GraspParamSet.of("hook", grasp_type="hook", depth=(0.8, 1.0))
    so = crank()
    so.add_grasp_params("Grip", hook)
    text = smartobject.to_xml(so)
    assert b'graspType="hook"' in text and b'<depth min="0.8" max="1.0"/>' in text
    back = smartobject.from_xml(text).grasp_region("Grip").param_set("hook")
    assert back == hook and back.params.fingers == "auto"
    assert back.to_grasp_params() == GraspParams(grasp_type="hook", depth=(0.8, 1.0))
    with pytest.raises(FieldError, match="graspType must be one of auto, power, hook, pinch"):
        GraspParamSet.of("bad", grasp_type="grip")


@pytest.mark.parametrize(
    ("kwargs", "attribute", "message"),
    [
        (
            {"wrist_roll_rad": (-7.0, 0.0)},
            "wristRoll",
            "graspParams 'g': wristRoll must lie in [-6.28319, 6.28319] rad, got (-7.0, 0.0)",
        ),
        (
            {"spread_rad": 1.0},
            "spread",
            "graspParams 'g': spread must lie in [0, 0.523599] rad, got 1.0",
        ),
        (
            {"touch_tolerance_m": 0.05},
            "touchTolerance",
            "graspParams 'g': touchTolerance must be in (0, 0.02] m, got 0.05",
        ),
        (
            {"max_postures": 200_000},
            "maxPostures",
            "graspParams 'g': maxPostures must be an integer from 1 to 100000, got 200000",
        ),
        (
            {"fingers": ("thumb", "thumb")},
            "fingers",
            "graspParams 'g': fingers must be 'auto' or name each of some of thumb, index, "
            "middle, ring, little once; got ('thumb', 'thumb')",
        ),
    ],
)
def test_param_set_refusals_are_grasp_params_own(
    kwargs: dict[str, object], attribute: str, message: str
) -> None:
    """One validator: a set refuses exactly what GraspParams refuses (bounds the set's own
    copy of the checks used to miss: a roll of 7 rad, a 5 cm tolerance), naming the XML
    attribute."""
    with pytest.raises(ValueError):
        GraspParams(**kwargs)  # type: ignore[arg-type]
    with pytest.raises(FieldError) as info:
        GraspParamSet.of("g", **kwargs)
    assert (info.value.attribute, str(info.value)) == (attribute, message)


def test_every_motion_round_trips() -> None:
    so = crank()
    so.add_animation("Slide", node="grip", duration_s=0.5, motion=Translate((1, 0, 0), 0.1))
    keys = (Key(0.0), Key(0.25, (0.0, 0.01, 0.0), (0.0, 0.0, math.sin(0.1), math.cos(0.1))))
    so.add_animation("Wobble", node="grip", duration_s=0.25, motion=Keyframes(keys))
    back = smartobject.from_xml(smartobject.to_xml(so))
    assert back.animations == so.animations
    assert isinstance(back.animation("Slide").motion, Translate)


def test_written_files_are_validated_against_the_schema() -> None:
    doc = schema()
    from lxml import etree

    assert doc.validate(etree.fromstring(smartobject.to_xml(crank())).getroottree())


# ---- from an analysis -------------------------------------------------------------------


@pytest.fixture(scope="module")
def mug_analysis() -> object:
    s = synthetic.mug()
    return analyze(Mesh(s.vertices, s.faces))


def test_from_analysis_keeps_every_tube_and_section(mug_analysis: object) -> None:
    a = mug_analysis
    so = SmartObject.from_analysis(a, name="Mug", mesh="mug.obj")  # type: ignore[arg-type]
    assert so.features.radii_m == tuple(a.radii_m)  # type: ignore[attr-defined]
    assert (so.features.n_vertices, so.features.n_faces) == (a.n_vertices, a.n_faces)  # type: ignore[attr-defined]
    [tube] = a.tubes  # type: ignore[attr-defined]
    [kept] = so.features.tubes
    assert (kept.id, kept.kind, len(kept.sections)) == (tube.id, "handle", len(tube.sections))
    for s, k in zip(tube.sections, kept.sections, strict=True):
        assert k.centre == tuple(s.centre) and k.radius_m == s.radius_m
        assert k.axis == tuple(s.axis) and k.is_medial == s.is_medial
    so.add_grasp_region("Handle", tube=0, sections=(2, 9))
    mine = so.region_capsules("Handle")
    theirs = GraspRegion.from_analysis(a, 0, (2, 9))  # type: ignore[arg-type]
    np.testing.assert_array_equal(mine.segments, theirs.segments)
    np.testing.assert_array_equal(mine.radii, theirs.radii)
    assert (mine.tube, mine.sections) == (0, (2, 9))
    assert smartobject.from_xml(smartobject.to_xml(so)) == so


def test_mesh_in_object_space_applies_unit_and_up_axis(tmp_path: Path) -> None:
    (tmp_path / "m.obj").write_text("v 0 0 1000\nv 1000 0 0\nv 0 1000 0\nf 1 2 3\n")
    so = SmartObject("M", Geometry("m.obj", unit="mm", up="+Z"), Features(3, 1, 1.0, ()))
    mesh = so.load_mesh(tmp_path)
    np.testing.assert_allclose(mesh.vertices, [[0, 1, 0], [1, 0, 0], [0, 0, -1]], atol=1e-15)
    saved = smartobject.save(so, tmp_path / "m.xml")
    assert smartobject.load(saved).mesh_path == tmp_path / "m.obj"


# ---- errors in files: (change to BASE, every problem printed) ----------------------------

CASES = [
    (
        "unit in degrees",
        ('<wristRoll unit="rad"', '<wristRoll unit="deg"'),
        [
            "crank.xml:24:20: <wristRoll> attribute unit: The value 'deg' is not an element of"
            " the set {'rad'}" + SI
        ],
    ),
    (
        "mass in grams",
        ('<mass unit="kg">1.5', '<mass unit="g">1500'),
        [
            "crank.xml:44:11: <mass> attribute unit: The value 'g' is not an element of the set"
            " {'kg'}" + SI
        ],
    ),
    (
        "mesh in feet",
        ('unit="m" up="+Y"', 'unit="ft" up="+Y"'),
        [
            "crank.xml:4:30: <geometry> attribute unit: The value 'ft' is not an element of the"
            " set {'m', 'cm', 'mm', 'in'}" + SI
        ],
    ),
    (
        "infinite number",
        ('<wristTilt unit="rad" value="0.0"/>', '<wristTilt unit="rad" value="INF"/>'),
        [
            "crank.xml:25:31: <wristTilt> attribute value: The value 'INF' is not a finite "
            "number (such as 0.25 or -1e-3; INF and NaN are not allowed)."
        ],
    ),
    (
        "a word for a number",
        (
            'radius="0.01" perimeter="0.0628" axis="0.0 1.0 0.0"/>\n      <section index="1"',
            'radius="ten" perimeter="0.0628" axis="0.0 1.0 0.0"/>\n      <section index="1"',
        ),
        ["crank.xml:13:47: <section> attribute radius: 'ten' is not a positive number."],
    ),
    (
        "negative radius",
        (
            'radius="0.01" perimeter="0.0628" axis="0.0 1.0 0.0"/>\n      <section index="1"',
            'radius="-0.01" perimeter="0.0628" axis="0.0 1.0 0.0"/>\n      <section index="1"',
        ),
        [
            "crank.xml:13:47: <section> attribute radius: The value '-0.01' must be greater than"
            " '0'."
        ],
    ),
    (
        "short quaternion",
        ('rotation="0.0 0.0 0.0 1.0" node="grip"', 'rotation="0.0 0.0 1.0" node="grip"'),
        [
            "crank.xml:36:72: <handTarget> attribute rotation: The value '0.0 0.0 1.0' has a "
            "length of '3'; this differs from the allowed length of '4'."
        ],
    ),
    (
        "quaternion not unit",
        ('rotation="0.0 0.0 0.0 1.0" node="grip"', 'rotation="0.0 0.0 0.0 2.0" node="grip"'),
        [
            "crank.xml:36:72: handTarget 'RightHand': rotation (0.0, 0.0, 0.0, 2.0) is not a "
            "unit quaternion (its norm is 2); expected x y z w with norm 1 (within 1e-06)"
        ],
    ),
    (
        "region on a missing tube",
        ('tube="0" sections="1:4"', 'tube="7" sections="1:4"'),
        [
            "crank.xml:21:30: graspRegion 'Grip': tube 7 does not exist; expected one of the "
            "tube ids in <features>: 0"
        ],
    ),
    (
        "section range out of bounds",
        ('sections="1:4"', 'sections="3:9"'),
        [
            "crank.xml:21:39: graspRegion 'Grip': sections 3:9 are out of bounds for tube 0, "
            "which has 5 sections; expected START:STOP with 0 <= START < STOP <= 5 and at "
            "least 2 sections"
        ],
    ),
    (
        "a one-section region",
        ('sections="1:4"', 'sections="1:2"'),
        [
            "crank.xml:21:39: graspRegion 'Grip': sections 1:2 are out of bounds for tube 0, "
            "which has 5 sections; expected START:STOP with 0 <= START < STOP <= 5 and at "
            "least 2 sections"
        ],
    ),
    (
        "hand target on a missing node",
        ('node="grip" region="Grip"', 'node="hand" region="Grip"'),
        [
            "crank.xml:36:99: handTarget 'RightHand': node 'hand' does not exist; expected "
            "one of the nodes in <geometry>: arm, grip"
        ],
    ),
    (
        "animation of a missing node",
        ('node="arm" duration', 'node="wheel" duration'),
        [
            "crank.xml:39:29: animation 'Crank': node 'wheel' does not exist; expected one of "
            "the nodes in <geometry>: arm, grip"
        ],
    ),
    (
        "duplicate name across kinds",
        ('<position name="Front"', '<position name="Grip"'),
        [
            "crank.xml:33:15: duplicate name 'Grip': the grasp region 'Grip' already has it; "
            "nodes, grasp regions, positions, hand targets, animations, properties, slots and "
            "behaviours share one namespace (a script says Object.Name); the first is on line 21",
            "crank.xml:49:23: slot 'user': position 'Front' does not exist; expected one of the "
            "object's positions: Grip",
        ],
    ),
    (
        "hand target for a missing parameter set",
        ('params="power"/>', 'params="gentle"/>'),
        [
            "crank.xml:36:125: handTarget 'RightHand': region 'Grip' has no graspParams "
            "'gentle'; expected one of its sets: power"
        ],
    ),
    (
        "left hand on a right-hand parameter set",
        ('hand="right"', 'hand="left"'),
        [
            "crank.xml:36:34: handTarget 'RightHand': it is a left hand target but graspParams "
            "'power' of region 'Grip' is for hands right; expected a set that includes left"
        ],
    ),
    (
        "slot with a missing hand target",
        ('handTargets="RightHand" activities', 'handTargets="LeftHand" activities'),
        [
            "crank.xml:49:41: slot 'user': hand target 'LeftHand' does not exist; expected one "
            "of the object's hand targets: RightHand"
        ],
    ),
    (
        "value and range together",
        ('<wristTilt unit="rad" value="0.0"/>', '<wristTilt unit="rad" value="0.0" min="0.1"/>'),
        [
            "crank.xml:25:9: <wristTilt> needs either value=..., or both min=... and max=... "
            "(a range); got value, min"
        ],
    ),
    (
        "range upside down",
        ('min="-0.5" max="0.5"', 'min="0.5" max="-0.5"'),
        [
            "crank.xml:24:9: graspParams 'power': wristRoll must be a finite value or a range "
            "(lo <= hi), got (0.5, -0.5)"
        ],
    ),
    (
        "faces beyond the mesh",
        ('faces="150:196"', 'faces="150:300"'),
        [
            "crank.xml:6:75: node 'grip': face range 150:300 is out of bounds; the mesh has 196"
            " faces (features nFaces), expected STOP <= 196"
        ],
    ),
    (
        "faces of two nodes",
        ('faces="0:150"', 'faces="0:160"'),
        [
            "crank.xml:6:75: node 'grip': faces 150:196 overlap faces 0:160 of node 'arm'; a "
            "face belongs to one node"
        ],
    ),
    (
        "sections out of order",
        ('<section index="2"', '<section index="7"'),
        [
            "crank.xml:15:16: tube 0: section number 2 has index 7; expected sections numbered "
            "0, 1, 2 ... in order (expected 2)"
        ],
    ),
    (
        "keyframes out of order and too late",
        (
            '<rotate axis="0.0 0.0 1.0" angle="6.283185307179586" unit="rad"/>',
            '<keyframes>\n        <key time="1.0"/>\n        <key time="0.5"/>\n'
            '        <key time="3.0"/>\n      </keyframes>',
        ),
        [
            "crank.xml:42:14: animation 'Crank': key 1 at time 0.5 s does not come after the "
            "previous key (1.0 s); expected increasing times",
            "crank.xml:43:14: animation 'Crank': key 2 at time 3.0 s is after the end of the "
            "animation; expected a time within the duration (2.0 s)",
        ],
    ),
    (
        "zero facing",
        ('facing="0.0 0.0 -1.0"', 'facing="0.0 0.0 0.0"'),
        ["crank.xml:33:51: position 'Front': facing (0.0, 0.0, 0.0) is zero; expected a direction"],
    ),
    (
        "a name with a space",
        ('name="Front"', 'name="Front door"'),
        [
            "crank.xml:33:15: <position> attribute name: The value 'Front door' is not a name: "
            "a letter or _ then letters, digits or _."
        ],
    ),
    (
        "an absolute mesh path",
        ('mesh="crank.obj"', 'mesh="/etc/passwd"'),
        [
            "crank.xml:4:13: <geometry> attribute mesh: The value '/etc/passwd' is not a path "
            "relative to the smart object file, with / separators (no leading /, drive letter "
            "or URL scheme)."
        ],
    ),
    (
        "a property that is not of its type",
        ('type="boolean">false', 'type="integer">1.5'),
        [
            "crank.xml:46:5: property 'Cranked' is of type integer but its value '1.5' is not an "
            "integer"
        ],
    ),
    (
        "a digit twice",
        ("<fingers>thumb index middle ring little</fingers>", "<fingers>thumb thumb</fingers>"),
        [
            "crank.xml:28:9: graspParams 'power': fingers must be 'auto' or name each of some "
            "of thumb, index, middle, ring, little once; got ('thumb', 'thumb')"
        ],
    ),
    (
        "an unknown digit",
        ("<fingers>thumb index middle ring little</fingers>", "<fingers>thumb toe</fingers>"),
        [
            "crank.xml:28:9: <fingers>: The value 'toe' is not an element of the set {'thumb',"
            " 'index', 'middle', 'ring', 'little'}."
        ],
    ),
    (
        "no posture to try",
        ('maxPostures="64"', 'maxPostures="0"'),
        [
            "crank.xml:22:62: <graspParams> attribute maxPostures: '0' is not an integer in "
            "[1, 100000]."
        ],
    ),
    (
        "an unknown attribute",
        ('faces="0:150"', 'faces="0:150" colour="red"'),
        ["crank.xml:5:87: <node> attribute colour: The attribute 'colour' is not allowed."],
    ),
    (
        "a missing attribute",
        (' facing="0.0 0.0 -1.0"', ""),
        ["crank.xml:33:5: <position>: The attribute 'facing' is required but missing."],
    ),
    (
        "elements out of order",
        ("  <positions>", "  <slots/>\n  <positions>"),
        [
            "crank.xml:32:3: <slots>: Missing child element(s). Expected is ( slot ).",
            "crank.xml:33:3: <positions>: This element is not expected. Expected is ( "
            "behaviours ).",
        ],
    ),
    (
        "no namespace",
        ('xmlns="urn:handhold:smartobject:1" ', ""),
        [
            "crank.xml:2:1: the root element <smartObject> has no namespace; expected "
            '<smartObject xmlns="urn:handhold:smartobject:1" ...>'
        ],
    ),
    (
        "a newer format version",
        ("urn:handhold:smartobject:1", "urn:handhold:smartobject:2"),
        [
            "crank.xml:2:1: the file is smart object format version 2 (urn:handhold:smartobject"
            ":2); this Handhold reads version 1 (urn:handhold:smartobject:1): update Handhold or"
            " convert the file"
        ],
    ),
    (
        "not well-formed",
        ("</positions>", "</position>"),
        [
            "crank.xml:34:14: not well-formed XML: Opening and ending tag mismatch: positions "
            "line 32 and position"
        ],
    ),
    (
        "an undeclared entity",
        ("<description>A test crank.", "<description>A test &crank;"),
        ["crank.xml:3:30: not well-formed XML: Entity 'crank' not defined"],
    ),
]


@pytest.mark.parametrize(("change", "expected"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_every_mistake_is_reported_with_its_place(
    change: tuple[str, str], expected: list[str]
) -> None:
    old, new = change
    assert old in BASE
    assert problems(BASE.replace(old, new, 1)) == expected


def test_several_mistakes_are_all_reported_in_file_order() -> None:
    text = BASE.replace('node="arm" duration', 'node="wheel" duration').replace(
        'tube="0" sections="1:4"', 'tube="7" sections="1:4"'
    )
    found = problems(text)
    assert [p.split(": ")[0] for p in found] == ["crank.xml:21:30", "crank.xml:39:29"]


def test_another_root_element_is_refused() -> None:
    text = BASE.replace("<smartObject xmlns", "<thing xmlns").replace("</smartObject>", "</thing>")
    assert problems(text) == [
        'crank.xml:2:1: the root element is <thing>; expected <smartObject xmlns="urn:handhold:'
        'smartobject:1" ...>'
    ]


def test_attribute_on_a_continuation_line_is_located_there() -> None:
    text = BASE.replace(
        '<handTarget name="RightHand" hand="right" position="0.1 0.04 0.05"',
        '<handTarget name="RightHand"\n                hand="right" position="0.1 0.04 0.05"',
    ).replace('node="grip" region="Grip"', 'node="hand" region="Grip"')
    [found] = problems(text)
    assert found.startswith("crank.xml:37:82: handTarget 'RightHand': node 'hand'")


def test_load_raises_with_every_problem(tmp_path: Path) -> None:
    path = tmp_path / "crank.xml"
    path.write_text(BASE.replace('hand="right"', 'hand="left"').replace('"1:4"', '"1:9"'))
    with pytest.raises(SmartObjectError) as err:
        smartobject.load(path)
    assert [(p.line, p.column) for p in err.value.problems] == [(21, 39), (36, 34)]
    assert str(err.value).startswith(f"{path}:21:39: graspRegion 'Grip': sections 1:9")
    assert isinstance(err.value, ValueError)


# ---- hostile and broken files ------------------------------------------------------------

XXE = b"""<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE smartObject [<!ENTITY secret SYSTEM "file:///etc/passwd">]>
<smartObject xmlns="urn:handhold:smartobject:1" name="X"><description>&secret;</description>
</smartObject>
"""
LAUGHS = b"""<?xml version="1.0"?>
<!DOCTYPE lolz [
 <!ENTITY lol "lol">
 <!ENTITY lol1 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
 <!ENTITY lol2 "&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;">
 <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
 <!ENTITY lol4 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
 <!ENTITY lol5 "&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;">
 <!ENTITY lol6 "&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;">
 <!ENTITY lol7 "&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;">
 <!ENTITY lol8 "&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;">
 <!ENTITY lol9 "&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;">
]>
<smartObject xmlns="urn:handhold:smartobject:1" name="X"><description>&lol9;</description>
</smartObject>
"""
EXTERNAL_DTD = (
    b'<?xml version="1.0"?>\n<!-- a comment first -->\n'
    b'<!DOCTYPE smartObject SYSTEM "http://example.com/evil.dtd">\n'
    b'<smartObject xmlns="urn:handhold:smartobject:1" name="X"/>\n'
)
DOCTYPE_MESSAGE = (
    "a DOCTYPE is not allowed in a smart object file: a DTD can declare entities that read "
    "local files or the network (XXE) or expand to gigabytes (billion laughs), and the format "
    "needs none; remove the <!DOCTYPE ...> declaration"
)


@pytest.mark.parametrize(
    ("data", "where"),
    [(XXE, "x.xml:2:1"), (LAUGHS, "x.xml:2:1"), (EXTERNAL_DTD, "x.xml:3:1")],
    ids=["xxe", "billion-laughs", "external-dtd"],
)
def test_any_doctype_is_refused_before_parsing(data: bytes, where: str, tmp_path: Path) -> None:
    path = tmp_path / "x.xml"
    path.write_bytes(data)
    t0 = time.perf_counter()
    found = check_file(path)
    assert time.perf_counter() - t0 < 1.0
    assert [str(p) for p in found] == [f"{tmp_path / where}: {DOCTYPE_MESSAGE}"]


def test_the_parser_itself_expands_no_entity() -> None:
    # Defence in depth: were the DOCTYPE check bypassed, the parser resolves nothing.
    from lxml import etree

    try:
        root = etree.fromstring(LAUGHS, xmlio._parser())
    except etree.XMLSyntaxError as exc:  # libxml2 >= 2.13 also caps amplification
        assert "amplification" in str(exc)
    else:
        assert len(etree.tostring(root)) < 500
    root = etree.fromstring(XXE, xmlio._parser())
    assert b"root:" not in etree.tostring(root)


def test_a_one_gigabyte_file_is_refused_without_reading_it(tmp_path: Path) -> None:
    path = tmp_path / "huge.xml"
    with path.open("wb") as f:
        f.truncate(2**30)  # sparse: no gigabyte is written
    t0 = time.perf_counter()
    with pytest.raises(SmartObjectError) as err:
        smartobject.load(path)
    assert time.perf_counter() - t0 < 1.0
    assert str(err.value) == (
        f"{path}: the file is 1.0 GiB, over the 16.0 MiB limit for a smart object file; it is "
        "not read (if you trust it, pass a larger max_bytes)"
    )


def test_the_cap_holds_while_streaming(tmp_path: Path) -> None:
    path = tmp_path / "crank.xml"
    path.write_text(BASE)
    assert check_file(path, max_bytes=len(BASE)) == []
    [found] = check_file(path, max_bytes=1000)
    assert found.message.startswith("the file is 2.5 KiB, over the 1000 bytes limit")
    # A pipe has no size to stat: the streaming read stops at the cap.
    fifo = tmp_path / "pipe.xml"
    if hasattr(os, "mkfifo"):
        os.mkfifo(fifo)
        import threading

        def feed() -> None:
            with contextlib.suppress(BrokenPipeError), fifo.open("wb") as w:
                for _ in range(64):
                    w.write(b" " * 65536)

        thread = threading.Thread(target=feed)
        thread.start()
        [found] = check_file(fifo, max_bytes=100_000)
        thread.join(timeout=5)
        assert found.message == (
            "the file is more than 97.7 KiB, over the 97.7 KiB limit for a smart object file; "
            "it is not read (if you trust it, pass a larger max_bytes)"
        )


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (
            "<x/>".encode("utf-16"),
            "x.xml:1:1: the file is UTF-16 or UTF-32; expected UTF-8",
        ),
        (
            b'<?xml version="1.0" encoding="ISO-8859-1"?><smartObject/>',
            "x.xml:1:31: encoding 'ISO-8859-1' is not supported; expected UTF-8",
        ),
        (b"", "x.xml:1:1: not well-formed XML: Document is empty"),
    ],
    ids=["utf-16", "latin-1", "empty"],
)
def test_broken_files_are_refused(data: bytes, message: str, tmp_path: Path) -> None:
    path = tmp_path / "x.xml"
    path.write_bytes(data)
    assert [str(p) for p in check_file(path)] == [f"{tmp_path}/{message}"]


def test_a_too_deep_document_is_refused_by_the_parser_limits(tmp_path: Path) -> None:
    path = tmp_path / "x.xml"
    path.write_bytes(b"<a>" * 1_000 + b"</a>" * 1_000)  # (100,000 hit the element limit)
    t0 = time.perf_counter()
    [found] = check_file(path)
    assert time.perf_counter() - t0 < 1.0
    assert found.line == 1 and found.message.startswith(
        "not well-formed XML: Excessive depth in document: 256"
    )


def test_missing_file_and_folder(tmp_path: Path) -> None:
    assert [str(p) for p in check_file(tmp_path / "no.xml")] == [f"{tmp_path}/no.xml: no such file"]
    assert [str(p) for p in check_file(tmp_path)] == [
        f"{tmp_path}: is a folder, not a smart object file"
    ]


# ---- the Python API refuses what the file would refuse ----------------------------------


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (
            lambda so: so.add_grasp_region("R", tube=3, sections=(0, 2)),
            "graspRegion 'R': tube 3 does not exist; expected one of the tube ids in <features>: 0",
        ),
        (
            lambda so: so.add_grasp_region("R", tube=3),
            "graspRegion 'R': no tube 3; the features have tubes 0",
        ),
        (
            lambda so: so.add_position("Grip", position=(0, 0, 0), facing=(1, 0, 0)),
            "duplicate name 'Grip': the grasp region 'Grip' already has it; nodes, grasp "
            "regions, positions, hand targets, animations, properties, slots and behaviours "
            "share one namespace (a script says Object.Name)",
        ),
        (
            lambda so: so.add_hand_target("L", hand="left", position=(0, 0, 0), node="x"),
            "handTarget 'L': node 'x' does not exist; expected one of the nodes in <geometry>: "
            "arm, grip",
        ),
        (
            lambda so: so.add_node("tip", parent="hand"),
            "node 'tip': parent 'hand' does not exist; expected one of the object's nodes: "
            "arm, grip",
        ),
        (
            lambda so: so.add_slot("s", hand_targets=["LeftHand"]),
            "slot 's': hand target 'LeftHand' does not exist; expected one of the object's hand"
            " targets: RightHand",
        ),
        (
            lambda so: so.add_animation(
                "Spin", node="base", duration_s=1.0, motion=Rotate((0, 1, 0), 1.0)
            ),
            "animation 'Spin': node 'base' does not exist; expected one of the nodes in "
            "<geometry>: arm, grip",
        ),
    ],
)
def test_builder_refuses_and_leaves_the_object_unchanged(build: object, message: str) -> None:
    so = crank()
    before = smartobject.to_xml(so)
    with pytest.raises(SmartObjectError) as err:
        build(so)  # type: ignore[operator]
    assert str(err.value) == message
    assert smartobject.to_xml(so) == before


@pytest.mark.parametrize(
    ("make", "attribute", "message"),
    [
        (
            lambda: Node("a b"),
            "name",
            "node: name 'a b' is not a valid name; expected a letter or"
            " _ then letters, digits or _ (a name a script can use, like LeftHand)",
        ),
        (
            lambda: Node("n", rotation=(0, 0, 0, 0)),
            "rotation",
            "node 'n': rotation (0.0, 0.0, "
            "0.0, 0.0) is not a unit quaternion (its norm is 0); expected x y z w with norm 1 "
            "(within 1e-06)",
        ),
        (
            lambda: Node("n", faces=((5, 5),)),
            "faces",
            "node 'n': face range 5:5 is empty or "
            "negative; expected START:STOP with 0 <= START < STOP",
        ),
        (
            lambda: Position("p", (0, 0, math.nan), (1, 0, 0)),
            "position",
            "position 'p': position must be finite, got nan",
        ),
        (
            lambda: HandTarget("h", "right", (0, 0, 0), params="x"),
            "params",
            "handTarget 'h': params 'x' needs a region; add region=...",
        ),
        (
            lambda: GraspParamSet.of("g", wrist_position=(0.2, 1.5)),
            "wristPosition",
            "graspParams 'g': wristPosition must lie in [0, 1] (fraction of the region), "
            "got (0.2, 1.5)",
        ),
        (
            lambda: GraspParamSet.of("g", touch_tolerance_m=0),
            "touchTolerance",
            "graspParams 'g': touchTolerance must be in (0, 0.02] m, got 0",
        ),
        (
            lambda: GraspParamSet("g", hands=()),
            "hands",
            "graspParams 'g': hands is empty; expected left, right or both",
        ),
        (
            lambda: Property("mass", 2, unit="g"),
            "unit",
            "property 'mass': unit must be kg, got "
            "'g' (Handhold files are in SI units: metres, radians, seconds, kilograms)",
        ),
        (
            lambda: Property("mass", "heavy"),
            "type",
            "property 'mass': must be of type float, got string ('heavy')",
        ),
        (
            lambda: Property("colour", "red", unit="m"),
            "unit",
            "property 'colour': a string property has no unit",
        ),
        (
            lambda: Property("speed", 2.0, unit="km/h"),
            "unit",
            "property 'speed': unit 'km/h' is"
            " not allowed; expected one of 1, m, m2, m3, kg, kg/m3, s, rad, m/s, m/s2, rad/s, N, "
            "N.m, Pa, J, W, K",
        ),
        (
            lambda: Behaviour("b", "bad \x00 byte"),
            "script",
            "behaviour 'b': script holds the character U+0000, which an XML file cannot carry",
        ),
        (
            lambda: Animation("a", "n", 0.0, Rotate((0, 0, 1), 1.0)),
            "duration",
            "animation 'a': duration must be positive, got 0.0",
        ),
        (
            lambda: Rotate((0, 0, 0), 1.0),
            "axis",
            "rotate: axis (0.0, 0.0, 0.0) is zero; expected a direction",
        ),
        (
            lambda: Slot("s", positions=("A", "A")),
            "positions",
            "slot 's': positions lists 'A' twice",
        ),
        (
            lambda: Geometry("C:/meshes/a.obj"),
            "mesh",
            "geometry: mesh 'C:/meshes/a.obj' is not a"
            " relative path; expected a path relative to the smart object file with / separators "
            "(no leading /, drive letter or URL scheme), e.g. meshes/wheel.obj",
        ),
    ],
)
def test_values_are_checked_when_built(make: object, attribute: str, message: str) -> None:
    with pytest.raises(FieldError) as err:
        make()  # type: ignore[operator]
    assert (err.value.attribute, str(err.value)) == (attribute, message)


def test_property_types_are_inferred_and_kept_in_canonical_order() -> None:
    so = crank()
    so.set_property("count", 3)
    so.set_property("where", (1.0, 2.0, 3.0), unit="m")
    so.set_property("centerOfMass", (0.0, 0.1, 0.0))
    assert [p.name for p in so.properties] == [
        "mass", "material", "centerOfMass", "Cranked", "count", "where",
    ]  # fmt: skip
    assert [(p.type, p.unit) for p in so.properties[2:]] == [
        ("vec3", "m"), ("boolean", None), ("integer", None), ("vec3", "m"),
    ]  # fmt: skip
    so.set_property("mass", 2)  # replaced in place, an int mass becomes a float
    assert so.get_property("mass") == Property("mass", 2.0, "float", "kg")
    assert smartobject.from_xml(smartobject.to_xml(so)) == so


def test_nodes_stay_depth_first_whatever_the_order_they_are_added_in() -> None:
    so = crank()
    so.add_node("base")
    so.add_node("knob", parent="arm")
    so.add_node("cap", parent="grip")
    assert [(n.name, n.parent) for n in so.nodes] == [
        ("arm", None), ("grip", "arm"), ("cap", "grip"), ("knob", "arm"), ("base", None),
    ]  # fmt: skip
    assert smartobject.from_xml(smartobject.to_xml(so)) == so
    assert [n.name for n in so.node_chain("cap")] == ["arm", "grip", "cap"]


def test_an_invalid_object_is_not_written_and_the_old_file_survives(tmp_path: Path) -> None:
    path = smartobject.save(crank(), tmp_path / "crank.xml")
    bad = crank()
    bad.hand_targets[0] = HandTarget("RightHand", "right", (0, 0, 0), node="nowhere")
    with pytest.raises(SmartObjectError, match="node 'nowhere' does not exist"):
        smartobject.save(bad, path)
    assert path.read_text() == BASE
    assert sorted(p.name for p in tmp_path.iterdir()) == ["crank.xml"]


def test_a_crash_mid_write_leaves_the_old_file_whole(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = smartobject.save(crank(), tmp_path / "crank.xml")

    def crash(src: object, dst: object) -> None:
        raise OSError("disk pulled out")

    monkeypatch.setattr(os, "replace", crash)
    changed = crank()
    changed.set_property("mass", 9.0)
    with pytest.raises(OSError, match="disk pulled out"):
        smartobject.save(changed, path)
    assert path.read_text() == BASE
    assert sorted(p.name for p in tmp_path.iterdir()) == ["crank.xml"]


def test_look_ups_name_what_exists() -> None:
    so = crank()
    with pytest.raises(KeyError, match="no hand target 'Left'; expected one of the object's "
                       "hand targets: RightHand"):  # fmt: skip
        so.hand_target("Left")
    with pytest.raises(KeyError, match=r"grasp region 'Grip' has no parameter set 'x' \(it has"):
        so.grasp_region("Grip").param_set("x")
    assert [k for k, _ in so.iter_named()] == [
        "node", "node", "graspRegion", "position", "handTarget", "animation", "property",
        "property", "property", "slot", "behaviour",
    ]  # fmt: skip


def test_the_model_does_not_import_the_reader_or_writer() -> None:
    """model.py <- xmlio.py only: load/save live with the reader and writer."""
    import ast

    from handhold.smartobject import model

    tree = ast.parse(Path(model.__file__).read_text(encoding="utf-8"))
    imported = {
        (node.module or "") + "." + alias.name if isinstance(node, ast.ImportFrom) else alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.Import | ast.ImportFrom)
        for alias in node.names
    }
    assert not [name for name in imported if "xmlio" in name]
    assert not hasattr(model.SmartObject, "load") and not hasattr(model.SmartObject, "save")

"""Reading and writing smart object XML: hardened against hostile files, canonical on output.

Reading (:func:`load`, :func:`from_xml`, :func:`check_file`) goes through these gates, in
order, and reports every problem as ``file:line:column: message``:

1. **Size**: a file larger than ``max_bytes`` (default :data:`MAX_FILE_BYTES`) is refused
   from its ``stat`` size, and the read itself streams in chunks and stops as soon as the
   cap is passed, so a 1 GB file (or an endless pipe) is never held in memory.
2. **Prolog**: the file must be UTF-8, and a ``<!DOCTYPE`` is refused outright, before
   parsing: a DTD is how XXE (external entities reading local files or the network) and
   billion-laughs (nested entity expansion) attacks are written, and the format needs none.
3. **Parse** with lxml and a hardened parser: no entity resolution, no DTD loading or
   validation, no network, no huge-tree mode (libxml2's own depth and size limits stay on).
4. **Namespace**: the root must be ``<smartObject xmlns="urn:handhold:smartobject:1">``; a
   newer version says so.
5. **Schema**: the shipped XSD (:func:`schema_path`), validated while parsing (linear in
   the number of errors, where validating the built tree is quadratic).

Every stage lists at most :data:`MAX_PROBLEMS` problems, in file order, and counts the rest
in a last line; locating a problem costs the same however many there are (each start tag
is scanned once), so a hostile file is refused in time linear in its size
(``bench/xml_refusal.py``).
6. **Model**: values the schema cannot check (a unit quaternion, min <= max ...), then the
   cross-item checks of :meth:`SmartObject.check` (references, names, bounds).

Columns: lxml gives line numbers for elements and for schema errors but no columns, so the
reader finds each element's start tag in the source text itself; a problem with an
attribute points at the attribute's name. Syntax errors carry libxml2's own column.

Writing (:func:`to_xml`, :func:`save`) is canonical: fixed element and attribute order,
floats as ``repr`` (shortest round-trip form), two-space indentation, scripts in CDATA when
they can be, UTF-8; the result is validated against the schema before it is written, and
it is written atomically (:func:`handhold._io.atomic_write_bytes`). So load -> save ->
load gives an equal object, and every save of an equal object gives the same bytes.
"""

from __future__ import annotations

import bisect
import functools
import importlib.resources
import math
import os
import re
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, Final, TypeVar, cast

from lxml import etree

from handhold._io import (
    FileTooLargeError,
    OutsideFolderError,
    atomic_write_bytes,
    read_capped,
    resolve_inside,
)
from handhold.smartobject.errors import FieldError, Problem, SmartObjectError
from handhold.smartobject.model import (
    GRASP_PARAM_XML,
    WELL_KNOWN_PROPERTIES,
    Animation,
    Behaviour,
    Features,
    FeatureSection,
    FeatureTube,
    Geometry,
    GraspParamSet,
    GraspRegionSpec,
    HandTarget,
    Issue,
    Key,
    Keyframes,
    Node,
    Position,
    Property,
    PropertyValue,
    Rotate,
    Slot,
    SmartObject,
    Translate,
    TubeEndInfo,
    ValueOrRange,
    _property_rank,
    property_element,
)

__all__ = [
    "MAX_ATTRIBUTES",
    "MAX_ELEMENTS",
    "MAX_ELEMENTS_OF_ONE_NAME",
    "MAX_ELEMENTS_TOTAL",
    "MAX_FILE_BYTES",
    "MAX_PROBLEMS",
    "NAMESPACE",
    "SCHEMA_FILE",
    "check_bytes",
    "check_file",
    "from_xml",
    "load",
    "save",
    "schema",
    "schema_path",
    "to_xml",
]

#: The format's namespace; a new major version gets a new one.
NAMESPACE: Final = "urn:handhold:smartobject:1"
_NAMESPACE_STEM: Final = "urn:handhold:smartobject:"
#: The schema file shipped in this package.
SCHEMA_FILE: Final = "smartobject-1.xsd"
#: Default size cap: the largest example is ~18 kB; a file at the element limits
#: (:data:`MAX_ELEMENTS`: 20,000 sections) is ~5 MB, so 16 MiB leaves room for any object
#: a designer makes while refusing blobs. ``max_bytes`` raises it.
MAX_FILE_BYTES: Final = 16 * 1024 * 1024

_Q = "{" + NAMESPACE + "}"
#: XML name -> GraspParams field.
_GRASP_FIELD: Final = {xml: name for name, xml in GRASP_PARAM_XML.items()}
_T = TypeVar("_T")
_PATTERN_TEXT: Final = {
    r"[+\-]?(\d+(\.\d*)?|\.\d+)([eE][+\-]?\d+)?": "a finite number (such as 0.25 or -1e-3; "
    "INF and NaN are not allowed)",
    r"[A-Za-z_][A-Za-z0-9_]*": "a name: a letter or _ then letters, digits or _",
    r"[^/\\:\s][^\\:]*": "a path relative to the smart object file, with / separators (no "
    "leading /, drive letter or URL scheme)",
    r"\d{1,9}:\d{1,9}": "a range START:STOP such as 2:7",
}
_TYPE_TEXT: Final = {
    "Finite": "a finite number",
    "NonNegative": "a number >= 0",
    "Positive": "a positive number",
    "Fraction": "a number in [0, 1]",
    "FiniteList": "a list of finite numbers",
    "PositiveList": "a list of positive numbers",
    "Vec3": "three numbers x y z",
    "Quaternion": "four numbers x y z w",
    "Identifier": "a name",
    "IdentifierList": "a list of names",
    "IndexRange": "a range START:STOP",
    "IndexRangeList": "a list of ranges START:STOP",
    "HandList": "one or two hands (left, right)",
    "DigitList": "a list of digits (thumb, index, middle, ring, little)",
    "PostureCount": "an integer in [1, 100000]",
    "xs:nonNegativeInteger": "an integer >= 0",
    "xs:positiveInteger": "an integer >= 1",
    "xs:integer": "an integer",
    "xs:unsignedInt": "an integer in [0, 4294967295]",
    "xs:boolean": "true or false",
}
_NOT_VALID = re.compile(
    r"'(.*)' is not a valid value of the (?:atomic|list|union) type '([^']+)'\.$"
)
_SI_HINT: Final = (
    "; Handhold files are in SI units (metres, radians, seconds, kilograms): convert the "
    "value (degrees x pi/180, millimetres / 1000, grams / 1000)"
)


# ---- the schema ------------------------------------------------------------------------


def schema_path() -> Path:
    """The shipped XSD file.

    Examples
    --------
    >>> schema_path().read_text(encoding="utf-8").count(NAMESPACE) >= 2
    True
    """
    return Path(str(importlib.resources.files("handhold.smartobject").joinpath(SCHEMA_FILE)))


def _parser(schema: etree.XMLSchema | None = None) -> etree.XMLParser:
    """A parser that never resolves entities, loads DTDs or touches the network (and that
    validates against ``schema`` while parsing, when given)."""
    return etree.XMLParser(
        schema=schema,
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        dtd_validation=False,
        huge_tree=False,
        attribute_defaults=False,
        collect_ids=False,
        remove_pis=False,
    )


@functools.cache
def schema() -> etree.XMLSchema:
    """The compiled XSD (cached)."""
    doc = etree.parse(str(schema_path()), _parser())
    return etree.XMLSchema(doc)


# ---- reading ---------------------------------------------------------------------------


def load(path: str | os.PathLike[str], *, max_bytes: int | None = None) -> SmartObject:
    """Read, validate and check a smart object file.

    Parameters
    ----------
    path : path-like
    max_bytes : int, optional
        Refuse larger files (default :data:`MAX_FILE_BYTES`).

    Returns
    -------
    SmartObject
        With :attr:`~SmartObject.source` set to ``path``.

    Raises
    ------
    SmartObjectError
        Listing every problem as ``file:line:column: message``.
    """
    obj, problems, _ = _check_path(path, max_bytes)
    if problems or obj is None:
        raise SmartObjectError(problems)
    return obj


def check_file(
    path: str | os.PathLike[str],
    *,
    max_bytes: int | None = None,
    check_mesh: bool = False,
    allow_outside: bool = False,
) -> list[Problem]:
    """Every problem of a smart object file (an empty list when it is valid).

    Parameters
    ----------
    path : path-like
    max_bytes : int, optional
        Refuse larger files (default :data:`MAX_FILE_BYTES`).
    check_mesh : bool, default False
        Also check that the mesh file exists next to the file and has the vertex and face
        counts of ``<features>`` (as :func:`handhold.load_mesh` reads it).
    allow_outside : bool, default False
        Open a mesh outside the file's folder (by ``..``, an absolute path or a symbolic
        link); by default such a mesh path is a problem and the mesh is not opened.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.xml"
    >>> _ = p.write_text('<smartObject xmlns="urn:handhold:smartobject:1" name="X"/>')
    >>> for problem in check_file(p):
    ...     print(problem.line, problem.column, problem.message)
    1 1 <smartObject>: Missing child element(s). Expected is one of ( description, geometry ).
    """
    obj, problems, builder = _check_path(path, max_bytes)
    if obj is not None and builder is not None:
        problems = problems + _behaviour_problems(obj, builder)
    if check_mesh and obj is not None and builder is not None and not problems:
        problems = _mesh_problems(obj, Path(path), builder, allow_outside)
    return problems


def _behaviour_problems(obj: SmartObject, builder: _Builder) -> list[Problem]:
    """A problem for every behaviour whose Lua script does not parse, at its file line."""
    from handhold.script import check_syntax

    out = []
    for b in obj.behaviours:
        err = check_syntax(b.script, name=b.name)
        if err is None:
            continue
        el = builder.elements[("behaviour", (b.name,))][0]
        line, _ = builder.loc.at(el)
        m = re.match(rf"{re.escape(b.name)}:(\d+): (.*)", err, re.S)
        script_line, message = (int(m.group(1)), m.group(2)) if m else (1, err)
        out.append(
            Problem(
                f"behaviour {b.name!r}: the Lua script does not parse (script line "
                f"{script_line}): {message}",
                builder.loc.where,
                line + script_line - 1,
                0,
            )
        )
    return out


def _mesh_problems(
    obj: SmartObject, path: Path, builder: _Builder, allow_outside: bool
) -> list[Problem]:
    from handhold.mesh import MeshError, load_mesh

    geometry_el = builder.elements[("geometry", ())][0]
    try:
        mesh_path = resolve_inside(
            path.parent, obj.geometry.mesh, what="geometry: mesh", allow_outside=allow_outside
        )
    except OutsideFolderError as exc:
        return [builder.loc.problem(geometry_el, str(exc), "mesh")]
    if not mesh_path.is_file():
        return [
            builder.loc.problem(
                geometry_el,
                f"geometry: mesh file {obj.geometry.mesh!r} not found (looked for {mesh_path}); "
                "expected a path relative to this file",
                "mesh",
            )
        ]
    try:
        mesh = load_mesh(mesh_path)
    except MeshError as exc:
        return [builder.loc.problem(geometry_el, f"geometry: {exc}", "mesh")]
    f = obj.features
    if (len(mesh.vertices), len(mesh.faces)) != (f.n_vertices, f.n_faces):
        features_el = builder.elements[("features", ())][0]
        return [
            builder.loc.problem(
                features_el,
                f"features: the mesh {obj.geometry.mesh!r} has {len(mesh.vertices)} vertices "
                f"and {len(mesh.faces)} faces, but the features were found on {f.n_vertices} "
                f"and {f.n_faces}; the mesh changed since: run handhold new again",
            )
        ]
    return []


def _check_path(
    path: str | os.PathLike[str], max_bytes: int | None
) -> tuple[SmartObject | None, list[Problem], _Builder | None]:
    where = os.fspath(path)
    try:
        data = _read_capped(Path(path), where, MAX_FILE_BYTES if max_bytes is None else max_bytes)
    except SmartObjectError as exc:
        return None, list(exc.problems), None
    obj, problems, builder = _check(data, where)
    if obj is not None:
        obj.source = Path(path)
    return obj, problems, builder


def from_xml(data: bytes, *, where: str = "<bytes>") -> SmartObject:
    """Parse, validate and check an XML document held in memory.

    Parameters
    ----------
    data : bytes
        The document (UTF-8). Its size is not capped here: :func:`load` caps files.
    where : str
        How messages name the document.

    Raises
    ------
    SmartObjectError
    """
    obj, problems = check_bytes(data, where=where)
    if problems or obj is None:
        raise SmartObjectError(problems)
    return obj


def check_bytes(
    data: bytes, *, where: str = "<bytes>", scripts: bool = False
) -> tuple[SmartObject | None, list[Problem]]:
    """The object (None when it cannot be built) and every problem of a document; with
    ``scripts``, also a problem for every behaviour whose Lua script does not parse (as
    :func:`check_file` reports them)."""
    obj, problems, builder = _check(data, where)
    if scripts and obj is not None and builder is not None:
        problems = problems + _behaviour_problems(obj, builder)
    return obj, problems


def _check(data: bytes, where: str) -> tuple[SmartObject | None, list[Problem], _Builder | None]:
    try:
        _check_prolog(data, where)
        _check_attribute_counts(data, where)
        _check_element_counts(data, where)
        root, schema_errors = _parse_valid(data, where)
        _check_root(root, where)
    except SmartObjectError as exc:
        return None, list(exc.problems), None
    loc = _Locator(data, root, where)
    if schema_errors:
        return None, _schema_problems(schema_errors, root, loc), None
    builder = _Builder(loc)
    obj = builder.build(root)
    if builder.problems or obj is None:
        return None, _capped(builder.problems, where), builder
    problems = [builder.issue_problem(i) for i in obj.check()]
    if problems:
        return None, _capped(problems, where), builder
    return obj, [], builder


def _order(p: Problem) -> tuple[int, int]:
    return (p.line, p.column)


#: At most this many problems are listed for one file, in file order; the rest are counted
#: in one last line (a file with 40,000 bad values needs the first few fixed, not a
#: 40,000-line report, and listing them all cost minutes).
MAX_PROBLEMS: Final = 100


def _capped(problems: Iterable[Problem], where: str, extra: int = 0) -> list[Problem]:
    """The first :data:`MAX_PROBLEMS` problems in file order, then a count of the rest."""
    ordered = sorted(problems, key=_order)
    rest = len(ordered) - MAX_PROBLEMS + extra
    out = ordered[:MAX_PROBLEMS]
    if rest > 0:
        out.append(
            Problem(
                f"... and {rest} more problem{'s' if rest != 1 else ''} not listed (only the "
                f"first {MAX_PROBLEMS} are): fix these and check the file again",
                where,
            )
        )
    return out


def _read_capped(path: Path, where: str, max_bytes: int) -> bytes:
    """The file's bytes, refusing more than ``max_bytes`` without reading them all."""
    try:
        if path.is_dir():
            raise SmartObjectError([Problem("is a folder, not a smart object file", where)])
        return read_capped(path, max_bytes)
    except FileTooLargeError as exc:
        raise SmartObjectError(
            [
                Problem(
                    f"the file is {exc.size}, over the {exc.limit} limit for a smart "
                    "object file; it is not read (if you trust it, pass a larger max_bytes)",
                    where,
                )
            ]
        ) from None
    except FileNotFoundError:
        raise SmartObjectError([Problem("no such file", where)]) from None
    except OSError as exc:
        raise SmartObjectError([Problem(f"cannot read it: {exc.strerror}", where)]) from None


def _line_col(data: bytes, offset: int) -> tuple[int, int]:
    line = data.count(b"\n", 0, offset) + 1
    start = data.rfind(b"\n", 0, offset) + 1
    return line, len(data[start:offset].decode("utf-8", errors="replace")) + 1


_ENCODING = re.compile(rb"<\?xml[^>]*?\sencoding\s*=\s*[\"']([^\"']*)[\"']")


def _check_prolog(data: bytes, where: str) -> None:
    """Refuse a non-UTF-8 file and any DOCTYPE, before the parser sees them."""
    if data.startswith((b"\xff\xfe", b"\xfe\xff", b"\x00\x00\xfe\xff")):
        raise SmartObjectError(
            [Problem("the file is UTF-16 or UTF-32; expected UTF-8", where, 1, 1)]
        )
    i = 3 if data.startswith(b"\xef\xbb\xbf") else 0
    m = _ENCODING.match(data, i)
    if m and m.group(1).lower() not in (b"utf-8", b"utf8"):
        line, col = _line_col(data, m.start(1))
        enc = m.group(1).decode("ascii", errors="replace")
        raise SmartObjectError(
            [Problem(f"encoding {enc!r} is not supported; expected UTF-8", where, line, col)]
        )
    n = len(data)
    while i < n:
        if data[i : i + 1].isspace():
            i += 1
        elif data.startswith(b"<?", i):
            j = data.find(b"?>", i + 2)
            i = n if j < 0 else j + 2
        elif data.startswith(b"<!--", i):
            j = data.find(b"-->", i + 4)
            i = n if j < 0 else j + 3
        elif data[i : i + 9].upper() == b"<!DOCTYPE":
            line, col = _line_col(data, i)
            raise SmartObjectError(
                [
                    Problem(
                        "a DOCTYPE is not allowed in a smart object file: a DTD can declare "
                        "entities that read local files or the network (XXE) or expand to "
                        "gigabytes (billion laughs), and the format needs none; remove the "
                        "<!DOCTYPE ...> declaration",
                        where,
                        line,
                        col,
                    )
                ]
            )
        else:
            return


#: No element of the format has more attributes than this (a section has 6, a hand target
#: 7); a start tag with more is refused before the schema, which would report each one.
MAX_ATTRIBUTES: Final = 32
_LONG_TAG = re.compile(rb"<[^<>]{2048,}")
_ATTRIBUTE_START = re.compile(rb"""\s[^\s=<>/]+\s*=\s*["']""")


#: How many elements of one name a file may hold, and in all. A smart object describes one
#: object: the largest example has 57 sections and 3 hand targets, a Plumber analysis of a
#: 200k-face mesh a few thousand sections. The bounds are far above any real object and
#: keep checking a hostile file, every element of it an error, under 2 s.
MAX_ELEMENTS: Final = {"section": 20_000, "key": 10_000, "end": 4_000}
#: The bound for every element name not in :data:`MAX_ELEMENTS`.
MAX_ELEMENTS_OF_ONE_NAME: Final = 2_000
#: The bound on all elements of a file together.
MAX_ELEMENTS_TOTAL: Final = 40_000
_START_TAG = re.compile(rb"<(?:[A-Za-z_][\w.-]*:)?([A-Za-z_][\w.-]*)")


def _check_element_counts(data: bytes, where: str) -> None:
    """Refuse a file with more elements of one name than :data:`MAX_ELEMENTS` allows, or
    more than :data:`MAX_ELEMENTS_TOTAL` in all, before parsing it (start tags are counted
    as written, in one pass over the bytes)."""
    counts = Counter(_START_TAG.findall(data))
    problems = []
    for name, n in counts.most_common():
        text = name.decode("utf-8", "replace")[:40]
        limit = MAX_ELEMENTS.get(text, MAX_ELEMENTS_OF_ONE_NAME)
        if n > limit:
            problems.append(
                Problem(
                    f"the file has {n} <{text}> elements; a smart object may have at most "
                    f"{limit}: the file is damaged or hostile",
                    where,
                )
            )
    total = sum(counts.values())
    if total > MAX_ELEMENTS_TOTAL:
        problems.append(
            Problem(
                f"the file has {total} elements; a smart object may have at most "
                f"{MAX_ELEMENTS_TOTAL}: the file is damaged or hostile",
                where,
            )
        )
    if problems:
        raise SmartObjectError(problems)


def _check_attribute_counts(data: bytes, where: str) -> None:
    """Refuse start tags with more than :data:`MAX_ATTRIBUTES` attributes (only tags of
    2 kB or more are counted: a shorter one cannot hold that many)."""
    problems = []
    for m in _LONG_TAG.finditer(data):
        n = len(_ATTRIBUTE_START.findall(m.group()))
        if n > MAX_ATTRIBUTES:
            line, col = _line_col(data, m.start())
            name = re.match(rb"<([^\s/>]*)", m.group())
            tag = (name.group(1) if name else b"").decode("utf-8", "replace")[:40]
            problems.append(
                Problem(
                    f"<{tag}> has {n} attributes; no element of the format has more than "
                    f"{MAX_ATTRIBUTES}: the file is damaged or hostile",
                    where,
                    line,
                    col,
                )
            )
    if problems:
        raise SmartObjectError(_capped(problems, where))


_SYNTAX_SUFFIX = re.compile(r", line \d+, column \d+$")


def _parse(data: bytes, where: str) -> Any:
    try:
        root = etree.fromstring(data, _parser())
    except etree.XMLSyntaxError as exc:
        line, col = exc.position
        msg = _SYNTAX_SUFFIX.sub("", str(exc.msg or exc))
        if "Excessive depth" in msg:
            msg = re.sub(r",?\s*use XML_PARSE_HUGE option\s*", "", msg) + (
                " levels of nested elements (the parser's limit; a smart object needs 6)"
            )
        elif "Resource limit exceeded" in msg or "XML_PARSE_HUGE" in msg:
            msg = (
                "one start tag, text or attribute value is larger than the parser's limit "
                "(10 MB); no smart object needs that: the file is damaged or hostile"
            )
        raise SmartObjectError(
            [Problem(f"not well-formed XML: {msg}", where, line or 1, col)]
        ) from None
    if root.getroottree().docinfo.internalDTD is not None:  # never: the prolog check refuses
        raise SmartObjectError([Problem("a DTD is not allowed", where, 1, 1)])
    return root


def _check_root(root: Any, where: str) -> None:
    qn = etree.QName(root)
    line = root.sourceline or 1
    expected = f'expected <smartObject xmlns="{NAMESPACE}" ...>'
    if qn.namespace != NAMESPACE:
        if qn.namespace is None:
            msg = f"the root element <{qn.localname}> has no namespace; {expected}"
        elif qn.namespace.startswith(_NAMESPACE_STEM):
            version = qn.namespace[len(_NAMESPACE_STEM) :]
            msg = (
                f"the file is smart object format version {version} ({qn.namespace}); this "
                f"Handhold reads version 1 ({NAMESPACE}): update Handhold or convert the file"
            )
        else:
            msg = f"the root element is in namespace {qn.namespace!r}; {expected}"
        raise SmartObjectError([Problem(msg, where, line, 1)])
    if qn.localname != "smartObject":
        raise SmartObjectError(
            [Problem(f"the root element is <{qn.localname}>; {expected}", where, line, 1)]
        )


# ---- locations -------------------------------------------------------------------------


_TAG_NAME = re.compile(r"[^\s/>]+")
_ATTRIBUTE_AT = re.compile(r"\s+([^\s=/>]+)\s*=\s*(?:\"[^\"]*\"|'[^']*')")


class _Locator:
    """Line and column of elements and attributes in the source text, each found in time
    linear in the file (start tags found in one pass, each tag's attributes in one scan)."""

    def __init__(self, data: bytes, root: Any, where: str) -> None:
        self.text = data.decode("utf-8", errors="replace")
        self.root = root
        self.where = where
        self._offsets: dict[Any, int] | None = None
        self._attributes: dict[int, dict[str, int]] = {}
        self._line_starts = [0] + [m.end() for m in re.finditer("\n", self.text)]

    def _start_tags(self) -> dict[Any, int]:
        if self._offsets is None:
            text, out, i = self.text, [], 0
            while (i := text.find("<", i)) >= 0:
                for opener, closer in (("<!--", "-->"), ("<![CDATA[", "]]>"), ("<?", "?>")):
                    if text.startswith(opener, i):
                        j = text.find(closer, i + len(opener))
                        i = len(text) if j < 0 else j + len(closer)
                        break
                else:
                    if not text.startswith(("</", "<!"), i):
                        out.append(i)
                    i += 1
            elements = list(self.root.iter(tag=etree.Element))
            # Start tags and elements are both in document order; they pair up exactly
            # unless the text was not what lxml parsed (then columns are unknown).
            self._offsets = (
                dict(zip(elements, out, strict=True)) if len(out) == len(elements) else {}
            )
        return self._offsets

    def _position(self, offset: int) -> tuple[int, int]:
        line = bisect.bisect_right(self._line_starts, offset)
        return line, offset - self._line_starts[line - 1] + 1

    def at(self, element: Any, attribute: str | None = None) -> tuple[int, int]:
        """(line, column) of ``element``'s start tag, or of its ``attribute`` (or of its
        child element of that name) when there is one."""
        offset = self._start_tags().get(element)
        if offset is None:
            return (element.sourceline or 0), 0
        if attribute is not None:
            a = self._attribute_offset(offset, attribute)
            if a is not None:
                return self._position(a)
            for child in element.iterchildren(tag=etree.Element):
                if etree.QName(child).localname == attribute:
                    return self.at(child)
        return self._position(offset)

    def _attribute_offset(self, offset: int, name: str) -> int | None:
        attributes = self._attributes.get(offset)
        if attributes is None:
            # Each start tag is scanned once, however many problems point into it (a tag
            # with 100k attributes would otherwise be rescanned per problem: quadratic).
            attributes = {}
            tag_name = _TAG_NAME.match(self.text, offset + 1)
            i = tag_name.end() if tag_name else offset + 1
            while (m := _ATTRIBUTE_AT.match(self.text, i)) is not None:
                attributes.setdefault(m.group(1), m.start(1))
                i = m.end()
            self._attributes[offset] = attributes
        return attributes.get(name)

    def problem(self, element: Any, message: str, attribute: str | None = None) -> Problem:
        line, col = self.at(element, attribute)
        return Problem(message, self.where, line, col)


# ---- schema errors ---------------------------------------------------------------------

_ATTRIBUTE = re.compile(r"attribute '([^']+)'")
_ELEMENT_PREFIX = re.compile(r"^Element '([^']+)'(?:, attribute '([^']+)')?: ")
_PATTERN = re.compile(r"is not accepted by the pattern '(.*)'\.$")


def _schema_message(raw: str) -> str:
    msg = raw.strip().replace(_Q, "")
    m = _ELEMENT_PREFIX.match(msg)
    if m:
        head = f"<{m.group(1)}>" + (f" attribute {m.group(2)}" if m.group(2) else "")
        msg = f"{head}: {msg[m.end() :]}"
        is_unit = m.group(2) == "unit"
    else:
        is_unit = False
    msg = re.sub(r"\[facet '[^']+'\] ", "", msg)
    p = _PATTERN.search(msg)
    if p and p.group(1) in _PATTERN_TEXT:
        msg = msg[: p.start()] + f"is not {_PATTERN_TEXT[p.group(1)]}."
    v = _NOT_VALID.search(msg)
    if v and v.group(2) in _TYPE_TEXT:
        msg = msg[: v.start()] + f"{v.group(1)!r} is not {_TYPE_TEXT[v.group(2)]}."
    if is_unit and "unit" in msg and ("set" in msg or "fixed" in msg):
        msg = msg.rstrip(".") + _SI_HINT
    return msg


def _parse_valid(data: bytes, where: str) -> tuple[Any, list[Any]]:
    """The parsed root and the schema's errors (empty when the file is valid).

    The document is validated while it is parsed (lxml's streaming validation): validating
    a built tree costs time quadratic in the number of errors (35 s for 66,000 bad
    values), the streaming validation is linear. An invalid file is parsed again without
    the schema to get its tree.
    """
    parser = _parser(schema())
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError:
        root = _parse(data, where)  # raises for a file that is not well-formed
        errors = [
            e
            for e in cast(Iterable[Any], parser.error_log)
            if e.domain == etree.ErrorDomains.SCHEMASV
        ]
        return root, errors or [None]
    if root.getroottree().docinfo.internalDTD is not None:  # never: the prolog check refuses
        raise SmartObjectError([Problem("a DTD is not allowed", where, 1, 1)])
    return root, []


_VALUE = re.compile(r"attribute '[^']+': '([^']*)'")


def _schema_problems(errors: list[Any], root: Any, loc: _Locator) -> list[Problem]:
    """The schema's errors as problems: the first :data:`MAX_PROBLEMS` located, the rest
    counted.

    Streaming validation gives no line numbers, but it reports in document order and
    names the element (and the attribute and its value), so each error is matched to the
    next element of that name (with that value) in one walk over the tree.
    """
    if errors == [None]:
        return [Problem("the file does not follow the schema", loc.where, 1, 1)]
    messages: list[tuple[str, str | None, str | None, str | None]] = []
    previous: tuple[str, str] | None = None
    for entry in errors:
        raw = entry.message.strip().replace(_Q, "")
        attr_match = _ATTRIBUTE.search(raw)
        attribute = attr_match.group(1) if attr_match else None
        element_match = _ELEMENT_PREFIX.match(raw)
        element = element_match.group(1) if element_match else None
        value_match = _VALUE.search(raw)
        value = value_match.group(1) if value_match else None
        # A bad list item gets two messages (the item's facet, then "not a valid value of
        # the list type"), one after the other; the first says it.
        key = (element or "", attribute or "")
        if "is not a valid value of the" in raw and key == previous:
            previous = None
            continue
        previous = key
        messages.append((entry.message, element, attribute, value))
    by_name: dict[str, list[Any]] = {}
    for el in root.iter(tag=etree.Element):
        by_name.setdefault(etree.QName(el).localname, []).append(el)
    cursor: dict[str, int] = {}
    located = []
    for message, element, attribute, value in messages[: MAX_PROBLEMS + 1]:
        el = _next_match(by_name, cursor, element, attribute, value)
        text = _schema_message(message)
        located.append(
            loc.problem(el, text, attribute) if el is not None else Problem(text, loc.where)
        )
    return _capped(located, loc.where, extra=max(0, len(messages) - MAX_PROBLEMS - 1))


def _next_match(
    by_name: dict[str, list[Any]],
    cursor: dict[str, int],
    element: str | None,
    attribute: str | None,
    value: str | None,
) -> Any:
    """The next element named ``element`` (whose ``attribute`` is ``value`` when both are
    given) after the last one matched, else the first such element of the file."""
    if element is None or element not in by_name:
        return None
    els = by_name[element]

    def fits(el: Any) -> bool:
        return attribute is None or value is None or el.get(attribute) == value

    start = cursor.get(element, 0)
    for i in range(start, len(els)):
        if fits(els[i]):
            cursor[element] = i + 1
            return els[i]
    for i in range(min(start, len(els))):
        if fits(els[i]):
            return els[i]
    return els[min(start, len(els) - 1)]


# ---- building the model ----------------------------------------------------------------


def _local(el: Any) -> str:
    return str(etree.QName(el).localname)


def _children(el: Any, name: str) -> Iterator[Any]:
    return iter(el.iterchildren(_Q + name))


def _child(el: Any, name: str) -> Any:
    return el.find(_Q + name)


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(x) for x in text.split())


def _vec3(text: str) -> tuple[float, float, float]:
    x, y, z = _floats(text)
    return (x, y, z)


def _quat(text: str) -> tuple[float, float, float, float]:
    x, y, z, w = _floats(text)
    return (x, y, z, w)


def _range(text: str) -> tuple[int, int]:
    a, b = text.split(":")
    return (int(a), int(b))


def _bool(text: str) -> bool:
    return text.strip() in ("true", "1")


def _opt(el: Any, name: str) -> str | None:
    v = el.get(name)
    return None if v is None else str(v)


class _Builder:
    """Turns a schema-valid tree into a :class:`SmartObject`, collecting problems, and a
    :class:`SmartObject` back into a tree.

    Each element's reader (the method named after it) stands right before its writer
    (``write_<element>``, a static method), so a change to one shows the other: a new
    attribute is read and written in one place.
    """

    def __init__(self, loc: _Locator) -> None:
        self.loc = loc
        self.problems: list[Problem] = []
        self.elements: dict[tuple[str, tuple[str, ...]], list[Any]] = {}

    def register(self, el: Any, key: tuple[str, ...]) -> None:
        self.elements.setdefault((_local(el), key), []).append(el)

    def make(self, el: Any, factory: Callable[[], _T]) -> _T | None:
        """Build one item; a value error becomes a problem at the element (or attribute)."""
        try:
            return factory()
        except FieldError as exc:
            self.problems.append(self.loc.problem(el, str(exc), exc.attribute))
        except ValueError as exc:
            self.problems.append(self.loc.problem(el, str(exc)))
        return None

    def issue_problem(self, issue: Issue) -> Problem:
        els = self.elements.get((issue.element, issue.key), [])
        el = els[min(issue.occurrence, len(els) - 1)] if els else self.loc.root
        message = issue.message
        if issue.first is not None:
            first = self.elements.get(issue.first, [])
            if first:
                message += f"; the first is on line {self.loc.at(first[0])[0]}"
        return self.loc.problem(el, message, issue.attribute)

    def build(self, root: Any) -> SmartObject | None:
        self.register(root, ())
        desc_el = _child(root, "description")
        description = None if desc_el is None else (desc_el.text or "")
        geo_el = _child(root, "geometry")
        self.register(geo_el, ())
        geometry = self.make(
            geo_el, lambda: Geometry(geo_el.get("mesh"), geo_el.get("unit"), geo_el.get("up"))
        )
        nodes: list[Node | None] = []
        self.nodes(geo_el, None, nodes)
        features = self.features(_child(root, "features"))
        regions = [self.region(el) for el in root.iterfind(f"{_Q}graspRegions/{_Q}graspRegion")]
        positions = [self.position(el) for el in root.iterfind(f"{_Q}positions/{_Q}position")]
        targets = [self.hand_target(el) for el in root.iterfind(f"{_Q}handTargets/{_Q}handTarget")]
        animations = [self.animation(el) for el in root.iterfind(f"{_Q}animations/{_Q}animation")]
        props_el = _child(root, "properties")
        properties = [] if props_el is None else [self.prop(el) for el in props_el]
        slots = [self.slot(el) for el in root.iterfind(f"{_Q}slots/{_Q}slot")]
        behaviours = [self.behaviour(el) for el in root.iterfind(f"{_Q}behaviours/{_Q}behaviour")]
        if self.problems or geometry is None or features is None:
            return None
        obj = self.make(
            root,
            lambda: SmartObject(
                name=root.get("name"),
                geometry=geometry,
                features=features,
                description=description,
            ),
        )
        if self.problems or obj is None:
            return None
        obj.nodes = _present(nodes)
        obj.grasp_regions = _present(regions)
        obj.positions = _present(positions)
        obj.hand_targets = _present(targets)
        obj.animations = _present(animations)
        obj.properties = _present(properties)
        obj.slots = _present(slots)
        obj.behaviours = _present(behaviours)
        return obj

    @staticmethod
    def write(obj: SmartObject) -> Any:
        """The ``<smartObject>`` tree of ``obj`` (the writer of :meth:`build`)."""
        root = etree.Element(_Q + "smartObject", nsmap={None: NAMESPACE})  # type: ignore[dict-item]
        root.set("name", obj.name)
        if obj.description is not None:
            _sub(root, "description").text = obj.description
        g = obj.geometry
        geo = _sub(root, "geometry", ("mesh", g.mesh), ("unit", g.unit), ("up", g.up))
        _Builder.write_nodes(geo, obj.nodes)
        _Builder.write_features(root, obj.features)
        _write_all(root, "graspRegions", obj.grasp_regions, _Builder.write_region)
        _write_all(root, "positions", obj.positions, _Builder.write_position)
        _write_all(root, "handTargets", obj.hand_targets, _Builder.write_hand_target)
        _write_all(root, "animations", obj.animations, _Builder.write_animation)
        ordered = sorted(obj.properties, key=lambda p: _property_rank(p.name))
        _write_all(root, "properties", ordered, _Builder.write_prop)
        _write_all(root, "slots", obj.slots, _Builder.write_slot)
        _write_all(root, "behaviours", obj.behaviours, _Builder.write_behaviour)
        return root

    def nodes(self, parent_el: Any, parent: str | None, out: list[Node | None]) -> None:
        for el in _children(parent_el, "node"):
            out.append(self.node(el, parent))
            self.nodes(el, str(el.get("name")), out)

    def node(self, el: Any, parent: str | None) -> Node | None:
        self.register(el, (str(el.get("name")),))
        faces = el.get("faces")
        return self.make(
            el,
            lambda: Node(
                name=el.get("name"),
                parent=parent,
                position=_vec3(el.get("position", "0 0 0")),
                rotation=_quat(el.get("rotation", "0 0 0 1")),
                faces=tuple(_range(r) for r in faces.split()) if faces else (),
            ),
        )

    @staticmethod
    def write_nodes(geometry: Any, nodes: Iterable[Node]) -> None:
        """Each node nested under its parent (nodes come parents first)."""
        parents: dict[str | None, Any] = {None: geometry}
        for n in nodes:
            faces = " ".join(f"{a}:{b}" for a, b in n.faces) or None
            parents[n.name] = _sub(
                parents[n.parent],
                "node",
                ("name", n.name),
                ("position", _nums(n.position)),
                ("rotation", _nums(n.rotation)),
                ("faces", faces),
            )

    def end(self, el: Any) -> TubeEndInfo | None:
        return self.make(
            el, lambda: TubeEndInfo(el.get("stop"), el.get("touches"), int(el.get("touchesId")))
        )

    @staticmethod
    def write_end(tube: Any, e: TubeEndInfo) -> None:
        _sub(
            tube, "end", ("stop", e.stop), ("touches", e.touches), ("touchesId", str(e.touches_id))
        )

    def section(self, el: Any, key: tuple[str, str]) -> FeatureSection | None:
        self.register(el, key)
        return self.make(
            el,
            lambda: FeatureSection(
                index=int(el.get("index")),
                centre=_vec3(el.get("centre")),
                radius_m=float(el.get("radius")),
                perimeter_m=float(el.get("perimeter")),
                axis=_vec3(el.get("axis")),
                is_medial=_bool(el.get("medial", "false")),
            ),
        )

    @staticmethod
    def write_section(tube: Any, s: FeatureSection) -> None:
        _sub(
            tube,
            "section",
            ("index", str(s.index)),
            ("centre", _nums(s.centre)),
            ("radius", _num(s.radius_m)),
            ("perimeter", _num(s.perimeter_m)),
            ("axis", _nums(s.axis)),
            ("medial", "true" if s.is_medial else None),
        )

    def tube(self, el: Any) -> FeatureTube | None:
        tid = str(el.get("id"))
        self.register(el, (tid,))
        ends = [self.end(e) for e in _children(el, "end")]
        sections = [self.section(s, (tid, str(i))) for i, s in enumerate(_children(el, "section"))]
        e0, e1 = ends
        if e0 is None or e1 is None or None in sections:
            return None
        return self.make(
            el,
            lambda: FeatureTube(
                id=int(el.get("id")),
                kind=el.get("kind"),
                scale_radius_m=float(el.get("scaleRadius")),
                convexity=float(el.get("convexity")),
                ends=(e0, e1),
                sections=tuple(_present(sections)),
            ),
        )

    @staticmethod
    def write_tube(features: Any, t: FeatureTube) -> None:
        te = _sub(
            features,
            "tube",
            ("id", str(t.id)),
            ("kind", t.kind),
            ("scaleRadius", _num(t.scale_radius_m)),
            ("convexity", _num(t.convexity)),
        )
        for e in t.ends:
            _Builder.write_end(te, e)
        for s in t.sections:
            _Builder.write_section(te, s)

    def features(self, el: Any) -> Features | None:
        self.register(el, ())
        tubes = [self.tube(t) for t in _children(el, "tube")]
        return self.make(
            el,
            lambda: Features(
                n_vertices=int(el.get("nVertices")),
                n_faces=int(el.get("nFaces")),
                diagonal_m=float(el.get("diagonal")),
                radii_m=_floats(el.get("radii")),
                tubes=tuple(_present(tubes)),
            ),
        )

    @staticmethod
    def write_features(root: Any, f: Features) -> None:
        fe = _sub(
            root,
            "features",
            ("nVertices", str(f.n_vertices)),
            ("nFaces", str(f.n_faces)),
            ("diagonal", _num(f.diagonal_m)),
            ("radii", _nums(f.radii_m)),
        )
        for t in f.tubes:
            _Builder.write_tube(fe, t)

    def value_or_range(self, el: Any, name: str) -> ValueOrRange:
        child = _child(el, name)
        value, lo, hi = child.get("value"), child.get("min"), child.get("max")
        if value is not None and lo is None and hi is None:
            return float(value)
        if value is None and lo is not None and hi is not None:
            return (float(lo), float(hi))
        got = ", ".join(a for a in ("value", "min", "max") if child.get(a) is not None)
        raise FieldError(
            name,
            f"<{name}> needs either value=..., or both min=... and max=... (a range); "
            f"got {got or 'none of them'}",
        )

    def param_set(self, el: Any, region: str) -> GraspParamSet | None:
        self.register(el, (region, str(el.get("name"))))

        def build() -> GraspParamSet:
            # Only what the file gives: GraspParams holds the defaults and the checks.
            given: dict[str, Any] = {}
            for name in ("wristPosition", "wristRoll", "wristTilt", "spread", "depth"):
                if _child(el, name) is not None:
                    given[_GRASP_FIELD[name]] = self.value_or_range(el, name)
            tol = _child(el, "touchTolerance")
            if tol is not None:
                given["touch_tolerance_m"] = float(tol.get("value"))
            fingers = _child(el, "fingers")
            if fingers is not None:
                given["fingers"] = tuple((fingers.text or "").split())
            for name in ("thumb", "graspType"):
                if el.get(name) is not None:
                    given[_GRASP_FIELD[name]] = el.get(name)
            for name in ("maxPostures", "seed"):
                if el.get(name) is not None:
                    given[_GRASP_FIELD[name]] = int(el.get(name))
            hands = tuple(el.get("hands").split())
            return GraspParamSet.of(el.get("name"), hands=hands, **given)

        return self.make(el, build)

    @staticmethod
    def write_param_set(region: Any, ps: GraspParamSet) -> None:
        p = ps.params
        pe = _sub(
            region,
            "graspParams",
            ("name", ps.name),
            ("hands", " ".join(ps.hands)),
            ("thumb", p.thumb),
            ("maxPostures", str(p.max_postures)),
            ("seed", str(p.seed)),
        )
        if p.grasp_type != "auto":
            pe.set("graspType", p.grasp_type)
        _value_or_range_el(pe, "wristPosition", p.wrist_position, None)
        _value_or_range_el(pe, "wristRoll", p.wrist_roll_rad, "rad")
        _value_or_range_el(pe, "wristTilt", p.wrist_tilt_rad, "rad")
        _value_or_range_el(pe, "spread", p.spread_rad, "rad")
        _sub(pe, "touchTolerance", ("unit", "m"), ("value", _num(p.touch_tolerance_m)))
        if p.depth is not None:
            _value_or_range_el(pe, "depth", p.depth, None)
        if p.fingers != "auto":
            _sub(pe, "fingers").text = " ".join(p.fingers)

    def region(self, el: Any) -> GraspRegionSpec | None:
        name = str(el.get("name"))
        self.register(el, (name,))
        params = [self.param_set(p, name) for p in _children(el, "graspParams")]
        if None in params:
            return None
        activities = el.get("activities")
        return self.make(
            el,
            lambda: GraspRegionSpec(
                name=name,
                tube=int(el.get("tube")),
                sections=_range(el.get("sections")),
                params=tuple(_present(params)),
                node=_opt(el, "node"),
                activities=tuple(activities.split()) if activities else (),
                regrip_rad=float(el.get("regrip")) if el.get("regrip") is not None else None,
                regrip_phase=float(el.get("regripPhase", "0")),
            ),
        )

    @staticmethod
    def write_region(regions: Any, r: GraspRegionSpec) -> None:
        re_ = _sub(
            regions,
            "graspRegion",
            ("name", r.name),
            ("tube", str(r.tube)),
            ("sections", f"{r.sections[0]}:{r.sections[1]}"),
            ("node", r.node),
            ("activities", _words(r.activities)),
            ("regrip", None if r.regrip_rad is None else _num(r.regrip_rad)),
            ("regripPhase", _num(r.regrip_phase) if r.regrip_phase else None),
        )
        for ps in r.params:
            _Builder.write_param_set(re_, ps)

    def position(self, el: Any) -> Position | None:
        self.register(el, (str(el.get("name")),))
        return self.make(
            el,
            lambda: Position(
                name=el.get("name"),
                position=_vec3(el.get("position")),
                facing=_vec3(el.get("facing")),
                node=_opt(el, "node"),
            ),
        )

    @staticmethod
    def write_position(positions: Any, pos: Position) -> None:
        _sub(
            positions,
            "position",
            ("name", pos.name),
            ("position", _nums(pos.position)),
            ("facing", _nums(pos.facing)),
            ("node", pos.node),
        )

    def hand_target(self, el: Any) -> HandTarget | None:
        self.register(el, (str(el.get("name")),))
        return self.make(
            el,
            lambda: HandTarget(
                name=el.get("name"),
                hand=el.get("hand"),
                position=_vec3(el.get("position")),
                rotation=_quat(el.get("rotation")),
                node=_opt(el, "node"),
                region=_opt(el, "region"),
                params=_opt(el, "params"),
            ),
        )

    @staticmethod
    def write_hand_target(targets: Any, h: HandTarget) -> None:
        _sub(
            targets,
            "handTarget",
            ("name", h.name),
            ("hand", h.hand),
            ("position", _nums(h.position)),
            ("rotation", _nums(h.rotation)),
            ("node", h.node),
            ("region", h.region),
            ("params", h.params),
        )

    def key(self, el: Any, key: tuple[str, str]) -> Key | None:
        self.register(el, key)
        return self.make(
            el,
            lambda: Key(
                float(el.get("time")),
                _vec3(el.get("position", "0 0 0")),
                _quat(el.get("rotation", "0 0 0 1")),
            ),
        )

    @staticmethod
    def write_key(keyframes: Any, k: Key) -> None:
        _sub(
            keyframes,
            "key",
            ("time", _num(k.time_s)),
            ("position", _nums(k.position)),
            ("rotation", _nums(k.rotation)),
        )

    def motion(self, el: Any, name: str) -> Rotate | Translate | Keyframes | None:
        kind = _local(el)
        if kind == "rotate":
            return self.make(el, lambda: Rotate(_vec3(el.get("axis")), float(el.get("angle"))))
        if kind == "translate":
            return self.make(
                el, lambda: Translate(_vec3(el.get("axis")), float(el.get("distance")))
            )
        keys = [self.key(k, (name, str(i))) for i, k in enumerate(_children(el, "key"))]
        if None in keys:
            return None
        return self.make(el, lambda: Keyframes(tuple(_present(keys))))

    @staticmethod
    def write_motion(animation: Any, m: Rotate | Translate | Keyframes) -> None:
        if isinstance(m, Rotate):
            _sub(animation, "rotate", ("axis", _nums(m.axis)), ("angle", _num(m.angle_rad)),
                 ("unit", "rad"))  # fmt: skip
        elif isinstance(m, Translate):
            _sub(animation, "translate", ("axis", _nums(m.axis)),
                 ("distance", _num(m.distance_m)), ("unit", "m"))  # fmt: skip
        else:
            ke = _sub(animation, "keyframes")
            for k in m.keys:
                _Builder.write_key(ke, k)

    def animation(self, el: Any) -> Animation | None:
        name = str(el.get("name"))
        self.register(el, (name,))
        motion = self.motion(next(iter(el.iterchildren(tag=etree.Element))), name)
        if motion is None:
            return None
        return self.make(
            el,
            lambda: Animation(
                name=name, node=el.get("node"), duration_s=float(el.get("duration")), motion=motion
            ),
        )

    @staticmethod
    def write_animation(animations: Any, a: Animation) -> None:
        ae = _sub(
            animations,
            "animation",
            ("name", a.name),
            ("node", a.node),
            ("duration", _num(a.duration_s)),
        )
        _Builder.write_motion(ae, a.motion)

    def prop(self, el: Any) -> Property | None:
        tag = _local(el)
        text = el.text or ""
        ptype: str
        if tag in WELL_KNOWN_PROPERTIES:
            name, ptype = tag, WELL_KNOWN_PROPERTIES[tag][0]
        else:
            name, ptype = str(el.get("name")), str(el.get("type"))
        self.register(el, (name,))
        value = _property_value(ptype, text)
        if value is None:
            self.problems.append(
                self.loc.problem(
                    el,
                    f"property {name!r} is of type {ptype} but its value {text!r} is not "
                    + _EXPECTED_VALUE[ptype],
                )
            )
            return None
        return self.make(el, lambda: Property(name, value, cast(Any, ptype), _opt(el, "unit")))

    @staticmethod
    def write_prop(properties: Any, prop: Property) -> None:
        tag = property_element(prop.name)
        if tag == "property":
            pe = _sub(
                properties,
                "property",
                ("name", prop.name),
                ("type", prop.type),
                ("unit", prop.unit),
            )
        else:
            pe = _sub(properties, tag, ("unit", prop.unit))
        pe.text = _property_text(prop)

    def slot(self, el: Any) -> Slot | None:
        self.register(el, (str(el.get("name")),))

        def names(attr: str) -> tuple[str, ...]:
            v = el.get(attr)
            return tuple(v.split()) if v else ()

        return self.make(
            el,
            lambda: Slot(
                el.get("name"), names("positions"), names("handTargets"), names("activities")
            ),
        )

    @staticmethod
    def write_slot(slots: Any, slot: Slot) -> None:
        _sub(
            slots,
            "slot",
            ("name", slot.name),
            ("positions", _words(slot.positions)),
            ("handTargets", _words(slot.hand_targets)),
            ("activities", _words(slot.activities)),
        )

    def behaviour(self, el: Any) -> Behaviour | None:
        self.register(el, (str(el.get("name")),))
        return self.make(el, lambda: Behaviour(el.get("name"), el.text or "", _opt(el, "activity")))

    @staticmethod
    def write_behaviour(behaviours: Any, b: Behaviour) -> None:
        _text(_sub(behaviours, "behaviour", ("name", b.name), ("activity", b.activity)), b.script)


_EXPECTED_VALUE: Final = {
    "float": "a finite number",
    "integer": "an integer",
    "boolean": "true or false",
    "vec3": "three numbers x y z",
}


def _property_value(ptype: str, text: str) -> PropertyValue | None:
    """The value of a property's text, or None when it is not of its type."""
    try:
        if ptype == "float":
            value = float(text)
            return value if math.isfinite(value) else None
        if ptype == "integer":
            return int(text.strip())
        if ptype == "boolean":
            word = text.strip()
            return _bool(word) if word in ("true", "false", "1", "0") else None
        if ptype == "vec3":
            return _vec3(text)
    except ValueError:
        return None
    return text


def _present(items: list[_T | None]) -> list[_T]:
    return [x for x in items if x is not None]


# ---- writing ---------------------------------------------------------------------------


def _num(x: float) -> str:
    return repr(float(x))


def _nums(v: tuple[float, ...]) -> str:
    return " ".join(_num(x) for x in v)


def _sub(parent: Any, tag: str, *attrs: tuple[str, str | None]) -> Any:
    el = etree.SubElement(parent, _Q + tag)
    for k, v in attrs:
        if v is not None:
            el.set(k, v)
    return el


def _value_or_range_el(parent: Any, tag: str, v: ValueOrRange, unit: str | None) -> None:
    if isinstance(v, tuple):
        _sub(parent, tag, ("unit", unit), ("min", _num(v[0])), ("max", _num(v[1])))
    else:
        _sub(parent, tag, ("unit", unit), ("value", _num(v)))


def _write_all(
    parent: Any, tag: str, items: Sequence[_T], write: Callable[[Any, _T], None]
) -> None:
    """``<tag>`` holding each item as ``write`` writes it; nothing when there are none."""
    if items:
        group = _sub(parent, tag)
        for item in items:
            write(group, item)


def _words(items: tuple[str, ...]) -> str | None:
    return " ".join(items) if items else None


def _property_text(p: Property) -> str:
    v = p.value
    if p.type == "boolean":
        return "true" if v else "false"
    if p.type == "float":
        return _num(float(v))  # type: ignore[arg-type]
    if p.type == "vec3":
        return _nums(v)  # type: ignore[arg-type]
    return str(v)


def _text(el: Any, text: str) -> None:
    # CDATA keeps scripts readable; it cannot hold "]]>", and a CR in CDATA would be
    # read back as LF, so those go out as escaped text instead.
    el.text = etree.CDATA(text) if text and "]]>" not in text and "\r" not in text else text


def to_xml(obj: SmartObject) -> bytes:
    """The canonical XML document of ``obj`` (UTF-8).

    Raises
    ------
    SmartObjectError
        If ``obj`` fails :meth:`SmartObject.check`, the schema or the element limits
        (:data:`MAX_ELEMENTS`) that the reader enforces.
    """
    obj.validate()
    root = _Builder.write(obj)
    s = schema()
    if not s.validate(root.getroottree()):
        raise SmartObjectError(
            [
                Problem(f"cannot write {obj.name!r}: {_schema_message(e.message)}")
                for e in cast(Iterable[Any], s.error_log)
            ]
        )
    body: bytes = etree.tostring(root, encoding="UTF-8", xml_declaration=False, pretty_print=True)
    data = b'<?xml version="1.0" encoding="UTF-8"?>\n' + body
    try:
        _check_element_counts(data, f"cannot write {obj.name!r}")
    except SmartObjectError as exc:  # the reader would refuse it: never write such a file
        raise SmartObjectError(
            [
                Problem(f"{p.path}: {p.message.replace('the file has', 'it has')}")
                for p in exc.problems
            ]
        ) from None
    return data


def save(obj: SmartObject, path: str | os.PathLike[str]) -> Path:
    """Write ``obj`` to ``path`` atomically (nothing is written if it is invalid).

    Returns
    -------
    pathlib.Path
        The resolved destination.

    Raises
    ------
    SmartObjectError
        If ``obj`` is invalid.
    FileNotFoundError
        If the destination folder does not exist.
    """
    return atomic_write_bytes(path, to_xml(obj))

"""Smart objects: the XML format, its schema, the data model, and safe reading and writing.

A smart object is one XML file beside a mesh: the Plumber features the grasp data refers
to, grasp regions with named parameter sets, standing positions, hand targets, moving
parts and their animations, typed properties, slots and behaviour scripts. The schema
(``smartobject-1.xsd``, namespace :data:`NAMESPACE`) ships in this package and is the
single source of truth; :mod:`~handhold.smartobject.model` holds the typed dataclasses,
:mod:`~handhold.smartobject.xmlio` the hardened reader and the canonical, atomic writer
(:func:`load`, :func:`save`, :func:`from_xml`, :func:`to_xml`),
and :mod:`~handhold.smartobject.cli` the ``new``, ``validate`` and ``info`` commands. The
format is described in ``docs/smartobject-format.md``.

Examples
--------
>>> from handhold import smartobject
>>> smartobject.schema_path().name
'smartobject-1.xsd'
>>> obj = smartobject.load("examples/mug/mug.xml")    # doctest: +SKIP
>>> smartobject.save(obj, "copy.xml")                # doctest: +SKIP
"""

from handhold.smartobject.errors import FieldError, Problem, SmartObjectError
from handhold.smartobject.model import (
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
    Rotate,
    Slot,
    SmartObject,
    Translate,
    TubeEndInfo,
)
from handhold.smartobject.xmlio import (
    MAX_FILE_BYTES,
    NAMESPACE,
    check_file,
    from_xml,
    load,
    save,
    schema,
    schema_path,
    to_xml,
)

__all__ = [
    "MAX_FILE_BYTES",
    "NAMESPACE",
    "Animation",
    "Behaviour",
    "FeatureSection",
    "FeatureTube",
    "Features",
    "FieldError",
    "Geometry",
    "GraspParamSet",
    "GraspRegionSpec",
    "HandTarget",
    "Issue",
    "Key",
    "Keyframes",
    "Node",
    "Position",
    "Problem",
    "Property",
    "Rotate",
    "Slot",
    "SmartObject",
    "SmartObjectError",
    "Translate",
    "TubeEndInfo",
    "check_file",
    "from_xml",
    "load",
    "save",
    "schema",
    "schema_path",
    "to_xml",
]

"""The shipped X3D tables are what vrmltools.x3d.gen_tables derives from the X3D 3.3 schema,
and the hand-kept H-Anim tables of vrmltools.x3d.tables say what the schema says."""

from __future__ import annotations

from importlib.resources import files

import pytest
from lxml import etree
from x3d_schema import SCHEMA_PATH, required_schema

from vrmltools.spec.nodes import BUILTIN_NODES
from vrmltools.x3d.gen_tables import XS, Schema, write_tables
from vrmltools.x3d.tables import (
    CHILD,
    FIELD_RENAMES,
    HANIM_CONTENT,
    HANIM_LAST,
    HANIM_NODES,
    HANIM_PROPERTIES,
    HANIM_TOKENS,
    x3d_fields,
    x3d_nodes,
)


@pytest.mark.skipif(not SCHEMA_PATH.exists(), reason="../shared/x3d-schema is absent")
def test_tables_are_generated_from_the_schema(tmp_path):
    write_tables(str(SCHEMA_PATH), str(tmp_path))
    for name in ("x3d_nodes.tsv", "x3d_fields.tsv"):
        shipped = files("vrmltools.x3d").joinpath(name).read_text("utf-8")
        assert (tmp_path / name).read_text("utf-8") == shipped


def test_every_vrml97_node_and_field_has_an_x3d_counterpart():
    for node, spec in BUILTIN_NODES.items():
        assert node in x3d_nodes()
        for name, item in spec.fields.items():
            if item.is_event:
                continue
            x3d_name = FIELD_RENAMES.get((node, name), name)
            assert x3d_name in x3d_fields()[node], (node, name)


def test_exclusive_bounds_are_in_the_field_table():
    """The schema's minExclusive/maxExclusive: a radius above 0, a field of view below pi,
    an inclusive maximum and an exclusive minimum side by side."""
    fields = x3d_fields()
    radius = fields["Sphere"]["radius"]
    assert (radius.low, radius.low_exclusive, radius.high, radius.high_exclusive) == (
        None,
        0.0,
        None,
        None,
    )
    view = fields["Viewpoint"]["fieldOfView"]
    assert (view.low_exclusive, view.high_exclusive) == (0.0, 3.1416)
    beam = fields["SpotLight"]["beamWidth"]
    assert (beam.low, beam.low_exclusive, beam.high) == (None, 0.0, 1.570796)
    assert fields["Material"]["shininess"].low_exclusive is None


def test_container_field_choices_are_in_the_node_table():
    assert x3d_nodes()["HAnimJoint"].containers == {"children", "joints", "skeleton"}
    assert x3d_nodes()["HAnimSite"].containers == {"children", "sites", "skeleton", "viewpoints"}
    assert x3d_nodes()["Box"].containers == frozenset()  # any NMTOKEN


# --- the H-Anim content table against the schema -------------------------------------------

CANDIDATES = (
    *HANIM_NODES.values(),
    "Coordinate",
    "CoordinateDouble",
    "Normal",
    "Group",
    "Transform",
    "Shape",
    "IndexedFaceSet",
    "Viewpoint",
    "ProtoInstance",
)
NOT_CHILDREN = {"HAnimDisplacer", "Coordinate", "CoordinateDouble", "Normal", "IndexedFaceSet"}
SUPERTYPES = {"X3DCoordinateNode": {"Coordinate", "CoordinateDouble"}, "X3DNormalNode": {"Normal"}}


def _document(parent: str, *children: tuple[str, str]) -> etree._Element:
    inner = "".join(
        f'<{tag} name="P" containerField="{field}"/>'
        if tag == "ProtoInstance"
        else f'<{tag} containerField="{field}"/>'
        for tag, field in children
    )
    text = f'<X3D profile="Full" version="3.3"><Scene><{parent}>{inner}</{parent}></Scene></X3D>'
    return etree.fromstring(text)


def _field_types(schema: Schema, element: str, field: str) -> set[str]:
    """The node types the schema's appinfo gives a node field (``HAnimJoint|HAnimSite``)."""
    for part in [schema.elements[element], *schema.chain(schema.elements[element])]:
        info = part if part.tag == f"{XS}complexType" else schema.elements[element]
        for child in info.findall(f"{XS}annotation/{XS}appinfo/{XS}element"):
            if child.get("name") == field:
                return set(child.get("default", "").split("|"))
    raise AssertionError((element, field))


def _of_type(tag: str, types: set[str]) -> bool:
    if tag in types:
        return True
    if "X3DChildNode" in types and tag not in NOT_CHILDREN:
        return True
    return any(tag in SUPERTYPES.get(t, ()) for t in types)


@pytest.fixture(scope="module")
def xsd() -> etree.XMLSchema:
    return required_schema()


@pytest.mark.parametrize("parent", sorted(HANIM_CONTENT))
def test_hanim_content_is_what_the_schema_takes_of_each_fields_type(parent, xsd):
    """Each element HANIM_CONTENT lists in an X3D H-Anim node's field validates there (CHILD
    as a Shape, a Transform and an HAnimJoint); each the schema takes there that is of the
    field's type (its appinfo: ``skeleton`` takes HAnimJoint|HAnimSite) is listed.  Not
    listed though the schema takes it: a ProtoInstance in the humanoid's lists (ours act as
    a Transform or Group, not as the HAnimJoint ... those lists take)."""
    schema = Schema(str(SCHEMA_PATH))
    table = HANIM_CONTENT[parent]
    node_fields = [
        name
        for name, f in x3d_fields()[parent].items()
        if f.type in ("SFNode", "MFNode")
        and name not in ("metadata", "addChildren", "removeChildren")
    ]
    assert set(table) <= set(node_fields)
    for field in node_fields:
        listed = table.get(field, frozenset())
        for tag in CANDIDATES:
            valid = xsd.validate(_document(parent, (tag, field)))
            covered = tag in listed or (CHILD in listed and tag not in NOT_CHILDREN)
            if covered:
                assert valid, (parent, field, tag)
            elif tag != "ProtoInstance":
                assert not (valid and _of_type(tag, _field_types(schema, parent, field))), (
                    parent,
                    field,
                    tag,
                )


def test_the_fields_hanim_last_names_go_after_all_other_content(xsd):
    (displacers,) = HANIM_LAST["HAnimSegment"]
    after = _document("HAnimSegment", ("Shape", "children"), ("HAnimDisplacer", displacers))
    before = _document("HAnimSegment", ("HAnimDisplacer", displacers), ("Shape", "children"))
    assert xsd.validate(after) and not xsd.validate(before)


def test_an_hanim_displacer_is_no_child_node_and_no_field_value(xsd):
    (prop,) = HANIM_PROPERTIES
    assert not xsd.validate(_document("Group", (prop, "children")))
    value = etree.fromstring(
        f'<X3D profile="Full" version="3.3"><Scene><ProtoInstance name="P"><fieldValue name="f">'
        f"<{prop}/></fieldValue></ProtoInstance></Scene></X3D>"
    )
    assert not xsd.validate(value)
    for other in set(HANIM_NODES.values()) - HANIM_PROPERTIES:
        assert xsd.validate(_document("Group", (other, "children")))


def test_hanim_tokens_are_the_nmtoken_attributes_of_the_hanim_nodes():
    if not SCHEMA_PATH.exists():
        pytest.skip("../shared/x3d-schema is absent")
    schema = Schema(str(SCHEMA_PATH))
    for element in HANIM_NODES.values():
        found = {
            a.get("name")
            for part in [schema.elements[element], *schema.chain(schema.elements[element])]
            for a in part.findall(f"{XS}attribute")
            if a.get("type") == "xs:NMTOKEN" and a.get("name") != "containerField"
        }
        assert found == HANIM_TOKENS, element

"""The tables kept as data agree with the checked facts in ../shared/spec."""

from __future__ import annotations

from collections import Counter
from importlib.resources import files

import pytest

from corpus import SPEC
from vrmltools.spec.fieldtypes import FIELD_TYPES
from vrmltools.spec.nodeclasses import CLASSES, FIELD_CLASS
from vrmltools.spec.nodes import BUILTIN_NODES
from vrmltools.syntax.reader import read_value


@pytest.mark.skipif(not SPEC.exists(), reason="../shared/spec is absent")
@pytest.mark.parametrize(
    ("ours", "theirs"),
    [("vrml97_nodes.tsv", "vrml97-nodes.tsv"), ("hanim_1_1_joints.tsv", "hanim-1.1-joints.tsv")],
)
def test_copies_match_the_shared_spec(ours, theirs):
    assert files("vrmltools.spec").joinpath(ours).read_text("utf-8") == (SPEC / theirs).read_text(
        "utf-8"
    )


def test_the_54_nodes_and_their_312_interface_items():
    assert len(BUILTIN_NODES) == 54
    kinds = Counter(f.access for n in BUILTIN_NODES.values() for f in n.fields.values())
    assert kinds == {"eventIn": 31, "exposedField": 158, "field": 80, "eventOut": 43}


def test_every_default_reads_with_its_type():
    for node in BUILTIN_NODES.values():
        for spec in node.fields.values():
            if spec.default_text is not None:
                read_value(spec.default_text, spec.type)
            assert spec.type in FIELD_TYPES


def test_node_class_table_names_real_nodes_and_fields():
    assert set().union(*CLASSES.values()) <= set(BUILTIN_NODES)
    for (node, field), cls in FIELD_CLASS.items():
        assert BUILTIN_NODES[node].fields[field].type in ("SFNode", "MFNode") and cls in CLASSES

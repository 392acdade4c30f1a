"""The shipped X3D tables are what vrmltools.x3d.gen_tables derives from the X3D 3.3 schema."""

from __future__ import annotations

from importlib.resources import files

import pytest
from x3d_schema import SCHEMA_PATH

from vrmltools.spec.nodes import BUILTIN_NODES
from vrmltools.x3d.gen_tables import write_tables
from vrmltools.x3d.tables import FIELD_RENAMES, x3d_fields, x3d_nodes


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

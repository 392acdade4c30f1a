"""The X3D classic encoding (.x3dv): header, PROFILE, X3D access names and field names, IS on
Script declarations; and the x3d command writes it on request."""

from __future__ import annotations

import vrmltools
import vrmltools.cli
from vrmltools.x3d.classic import dump_x3dv

WORLD = """#VRML V2.0 utf8
PROTO P [ field SFFloat f 1 eventIn SFBool go ] {
  DEF S Script { url "javascript: function go(v) { }" field SFFloat g IS f eventIn SFBool go IS go }
}
DEF a:b LOD { level [ Shape { geometry Box { } } ] }
DEF C Collision { collide FALSE }
DEF T TouchSensor { }
ROUTE T.isOver TO C.set_collide
"""


def test_classic_text_uses_x3d_keywords_and_names():
    text, found = dump_x3dv(vrmltools.parse(WORLD))
    lines = [line.strip() for line in text.splitlines()]
    assert lines[:2] == ["#X3D V3.3 utf8", "PROFILE Immersive"]
    assert "PROTO P [" in lines and "initializeOnly SFFloat f 1" in lines
    assert "inputOnly SFBool go" in lines
    assert "initializeOnly SFFloat g IS f" in lines  # IS on the declaration
    # names are VRML97's again, but for a ":" (a token of its own in the classic encoding)
    assert "DEF a_x003A_b LOD {" in lines and "children [" in lines
    assert "enabled FALSE" in lines
    assert "ROUTE T.isOver TO C.set_enabled" in lines
    assert found == []


def test_command_writes_classic_on_request(tmp_path):
    source = tmp_path / "w.wrl"
    source.write_text(WORLD, encoding="utf-8")
    out = tmp_path / "w.x3dv"
    assert vrmltools.cli.main(["x3d", str(source), "-o", str(out), "--encoding", "classic"]) == 0
    assert out.read_text(encoding="utf-8").startswith("#X3D V3.3 utf8\n")
    assert vrmltools.cli.main(["x3d", str(source), "-o", str(out)]) == 2  # exists: no --force


def test_routes_in_a_node_body_come_after_the_nodes_they_name():
    """A ROUTE may sit in a node's body; it must follow the DEFs it names, which are in the
    same body's children."""
    world = """#VRML V2.0 utf8
Transform {
  children [ DEF T TimeSensor { loop TRUE } DEF X Transform { }
             DEF P PositionInterpolator { key [0 1] keyValue [0 0 0, 1 1 1] } ]
  ROUTE T.fraction_changed TO P.set_fraction
  ROUTE P.value_changed TO X.set_translation
}
"""
    text, _ = dump_x3dv(vrmltools.parse(world))
    lines = [line.strip() for line in text.splitlines()]
    defs = [n for n, line in enumerate(lines) if line.startswith("DEF ")]
    routes = [n for n, line in enumerate(lines) if line.startswith("ROUTE ")]
    assert len(defs) == 3 and len(routes) == 2 and max(defs) < min(routes)


def test_a_name_holding_an_escape_is_not_the_name_the_escape_stands_for():
    world = (
        "#VRML V2.0 utf8\nDEF A:b Transform { translation 1 0 0 }\n"
        "DEF A_x003A_b Transform { translation 2 0 0 }\nTransform { children USE A:b }\n"
    )
    lines = [line.strip() for line in dump_x3dv(vrmltools.parse(world))[0].splitlines()]
    assert "DEF A_x003A_b Transform {" in lines and "DEF A_x005F_x003A_b Transform {" in lines
    assert "USE A_x003A_b" in lines  # the first node, translation 1 0 0

"""Tests of the tovrmlx3d oracle helper (tests/oracle.py) on small hand-written worlds."""

from __future__ import annotations

import gzip
from pathlib import Path

import pytest
from oracle import (
    TOVRMLX3D,
    OracleFailed,
    Summary,
    builtin_urn_type,
    decode_castle_name,
    parse_warnings,
    rewrite_lod_level,
    summarize_x3d,
    tovrmlx3d_summary,
)

needs_tovrmlx3d = pytest.mark.skipif(
    TOVRMLX3D is None, reason="tovrmlx3d (Debian package view3dscene) is not installed"
)

HEADER = "#VRML V2.0 utf8\n"

BASIC = (
    HEADER
    + """
PROTO Ball [ field SFFloat r 1 ] {
  Transform { children Shape { geometry Sphere { radius IS r } } }
}
DEF T Transform { children [ DEF S Shape { geometry Box {} } ] }
Transform { children [ USE S ] }
DEF B Ball { r 2 }
DEF TS TimeSensor {}
ROUTE TS.enabled_changed TO TS.set_loop
"""
)


def write(tmp_path: Path, text: str, name: str = "world.wrl") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


@needs_tovrmlx3d
def test_basic_world(tmp_path: Path) -> None:
    summary = tovrmlx3d_summary(write(tmp_path, BASIC))
    assert summary.node_counts == {
        "Transform": 3,  # two in the scene, one in the PROTO body
        "Shape": 3,  # DEF S, USE S, the one in the PROTO body
        "Box": 1,
        "Sphere": 1,
        "Ball": 1,
        "TimeSensor": 1,
    }
    assert summary.def_names == frozenset({"T", "S", "B", "TS"})
    assert summary.def_count == 4
    assert summary.use_count == 1
    assert summary.route_count == 1
    assert summary.dropped_routes == 0
    assert summary.proto_names == frozenset({"Ball"})
    assert summary.externproto_names == frozenset()
    assert summary.warnings == ()
    assert summary.complete and not summary.vrml1


@needs_tovrmlx3d
def test_use_of_proto_instance_is_not_expanded(tmp_path: Path) -> None:
    # tovrmlx3d writes "USE P1" as a second <ProtoInstance DEF="P1"> copy with its fieldValue
    # nodes; the oracle counts it as one USE and does not count the copied Cone / Material.
    text = (
        HEADER
        + """
PROTO P [ field SFNode g NULL field SFNode m NULL ] { Shape { geometry IS g } }
DEF P1 P { g Cone {} m DEF M Material {} }
Group { children [ USE P1 USE P1 ] }
"""
    )
    summary = tovrmlx3d_summary(write(tmp_path, text))
    assert summary.node_counts == {"P": 3, "Cone": 1, "Material": 1, "Shape": 1, "Group": 1}
    assert summary.use_count == 2
    assert summary.def_count == 2
    assert summary.def_names == frozenset({"P1", "M"})


@needs_tovrmlx3d
def test_nodes_in_defaults_nested_protos_and_scripts(tmp_path: Path) -> None:
    text = (
        HEADER
        + """
PROTO Outer [ field MFNode kids [ DEF K Transform {} USE K ] ] {
  PROTO Inner [ field SFNode g Box {} ] { DEF IS1 Shape { geometry IS g } }
  DEF G Group { children [ Inner {} Group { children IS kids } ] }
  DEF TS TimeSensor {}
  DEF SI ScalarInterpolator {}
  ROUTE TS.fraction_changed TO SI.set_fraction
}
DEF O Outer {}
DEF SC Script { field SFNode n DEF N Sphere {} eventIn SFFloat f url "x.js" }
"""
    )
    summary = tovrmlx3d_summary(write(tmp_path, text))
    assert summary.node_counts == {
        "Transform": 2,  # DEF K and USE K in the interface default
        "Box": 1,
        "Shape": 1,
        "Group": 2,
        "Inner": 1,
        "TimeSensor": 1,
        "ScalarInterpolator": 1,
        "Outer": 1,
        "Script": 1,
        "Sphere": 1,
    }
    assert summary.def_names == frozenset({"K", "IS1", "G", "TS", "SI", "O", "SC", "N"})
    assert summary.route_count == 1  # the ROUTE inside the PROTO body
    assert summary.proto_names == frozenset({"Outer", "Inner"})


@needs_tovrmlx3d
def test_unresolvable_route_is_dropped_and_reported(tmp_path: Path) -> None:
    text = HEADER + "DEF T Transform {}\nROUTE T.translation_changed TO Nowhere.set_translation\n"
    summary = tovrmlx3d_summary(write(tmp_path, text))
    assert summary.route_count == 0
    assert summary.dropped_routes == 1
    assert any('"Nowhere" not found' in w for w in summary.warnings)


@needs_tovrmlx3d
def test_odd_def_names_are_decoded(tmp_path: Path) -> None:
    text = HEADER + "DEF a:b Group {}\nDEF c|d$ Group {}\nDEF e-f Group {}\nUSE a:b\n"
    summary = tovrmlx3d_summary(write(tmp_path, text))
    assert summary.def_names == frozenset({"a:b", "c|d$", "e-f"})
    assert summary.node_counts == {"Group": 4}


@needs_tovrmlx3d
def test_externproto_urn_and_missing_externproto(tmp_path: Path) -> None:
    text = (
        HEADER
        + """
EXTERNPROTO G [ field MFNode children ] [ "nosuch.wrl" "urn:web3d:vrml97:node:Group" ]
EXTERNPROTO M [ exposedField SFFloat f ] "missing.wrl"
DEF A G { children [ Box {} ] }
DEF B M { f 1 }
Transform { children [ USE B ] }
"""
    )
    summary = tovrmlx3d_summary(write(tmp_path, text))
    # the URN-resolved EXTERNPROTO's instance is written as a plain Group; M stays an instance
    assert summary.node_counts == {"Group": 1, "Box": 1, "M": 2, "Transform": 1}
    assert summary.externproto_names == frozenset({"G", "M"})
    assert summary.externproto_urls == {
        "G": ("nosuch.wrl", "urn:web3d:vrml97:node:Group"),
        "M": ("missing.wrl",),
    }
    assert builtin_urn_type(summary.externproto_urls["G"][1]) == "Group"
    assert any('"M" cannot be loaded' in w for w in summary.warnings)


@needs_tovrmlx3d
def test_missing_header_fails(tmp_path: Path) -> None:
    with pytest.raises(OracleFailed, match="signature"):
        tovrmlx3d_summary(write(tmp_path, "Transform {}\n"))


@needs_tovrmlx3d
def test_partial_read(tmp_path: Path) -> None:
    path = write(tmp_path, HEADER + "DEF A Group {}\nShape { apperance Appearance {} }\nGroup {}\n")
    with pytest.raises(OracleFailed, match="read only part"):
        tovrmlx3d_summary(path)
    summary = tovrmlx3d_summary(path, allow_partial=True)
    assert not summary.complete
    assert summary.node_counts == {"Group": 1}  # only the statements before the error


@needs_tovrmlx3d
def test_lod_level(tmp_path: Path) -> None:
    text = HEADER + "LOD { range [ 10 ] level [ Shape { geometry Box {} } DEF W WorldInfo {} ] }\n"
    path = write(tmp_path, text)
    with pytest.raises(OracleFailed, match='got "level"'):
        tovrmlx3d_summary(path)
    summary = tovrmlx3d_summary(path, fix_lod_level=True)
    assert summary.node_counts == {"LOD": 1, "Shape": 1, "Box": 1, "WorldInfo": 1}
    assert summary.def_names == frozenset({"W"})


@needs_tovrmlx3d
def test_isolation_ignores_broken_inline(tmp_path: Path) -> None:
    write(tmp_path, HEADER + "Shape { apperance Appearance {} }\n", "part.wrl")
    path = write(tmp_path, HEADER + 'DEF I Inline { url "part.wrl" }\nDEF G Group {}\n')
    summary = tovrmlx3d_summary(path)
    assert summary.complete
    assert summary.node_counts == {"Inline": 1, "Group": 1}
    # read together with its Inline, the inline's parse error looks like a partial read
    with pytest.raises(OracleFailed, match="read only part"):
        tovrmlx3d_summary(path, isolate=False)


@needs_tovrmlx3d
def test_gzip_input(tmp_path: Path) -> None:
    path = tmp_path / "world.wrl.gz"
    path.write_bytes(gzip.compress(BASIC.encode()))
    assert tovrmlx3d_summary(path) == tovrmlx3d_summary(write(tmp_path, BASIC))


@needs_tovrmlx3d
def test_vrml1_is_flagged(tmp_path: Path) -> None:
    path = write(tmp_path, "#VRML V1.0 ascii\nSeparator { Cube {} }\n")
    summary = tovrmlx3d_summary(path)
    assert summary.vrml1
    assert summary.node_counts == {"Separator": 1, "Cube": 1}


def test_summarize_x3d_resolves_nameless_instance_use() -> None:
    xml = b"""<X3D><Scene>
      <ExternProtoDeclare name="E" url='"missing.wrl"' />
      <ProtoInstance name="E" DEF="e"><Box /></ProtoInstance>
      <Transform><ProtoInstance USE="e" containerField="children" /></Transform>
      <ROUTE fromNode="e" fromField="a" toNode="e" toField="b" />
    </Scene></X3D>"""
    summary = summarize_x3d(xml)
    assert summary == Summary(
        node_counts={"E": 2, "Box": 1, "Transform": 1},
        def_names=frozenset({"e"}),
        route_count=1,
        proto_names=frozenset(),
        externproto_names=frozenset({"E"}),
        externproto_urls={"E": ("missing.wrl",)},
        def_count=1,
        use_count=1,
    )


def test_summarize_x3d_rejects_non_x3d() -> None:
    with pytest.raises(OracleFailed):
        summarize_x3d(b"<html><body /></html>")
    with pytest.raises(OracleFailed):
        summarize_x3d(b"<X3D><Scene>")


def test_decode_castle_name() -> None:
    assert decode_castle_name("CastleEncoded_a$58$b") == "a:b"
    assert decode_castle_name("CastleEncoded_a$36$58$36$b$58$c") == "a$58$b:c"
    assert decode_castle_name("plain$58$") == "plain$58$"


def test_parse_warnings_joins_lines_and_drops_sound_noise() -> None:
    stderr = (
        "ALSA lib pcm.c:2664:(snd_pcm_open_noupdate) Unknown PCM default\n"
        "AL lib: (EE) ALCplaybackAlsa_open: Could not open playback device 'default'\n"
        'tovrmlx3d: Warning: VRML/X3D: Cannot load external prototype from URL "x":\n'
        'Unable to open file "x": No such file or directory\n'
        'tovrmlx3d: Warning: VRML/X3D: Unknown node of type "Foo" (named "")\n'
    )
    assert parse_warnings(stderr) == (
        'tovrmlx3d: Warning: VRML/X3D: Cannot load external prototype from URL "x":\n'
        'Unable to open file "x": No such file or directory',
        'tovrmlx3d: Warning: VRML/X3D: Unknown node of type "Foo" (named "")',
    )


def test_rewrite_lod_level() -> None:
    text = (
        "LOD { level [ Box {} ] }\nLOD { level DEF X Group {} }\nLogger { level 3 }\n"
        "PROTO P [ field MFNode level [] ] { Group {} }\n# level [ in a comment\n"
        'WorldInfo { info "level [" }\n'
    )
    assert rewrite_lod_level(text) == (
        "LOD { children [ Box {} ] }\nLOD { children DEF X Group {} }\nLogger { level 3 }\n"
        "PROTO P [ field MFNode level [] ] { Group {} }\n# level [ in a comment\n"
        'WorldInfo { info "level [" }\n'
    )

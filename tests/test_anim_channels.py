"""Channels from the ROUTE graph: what split streams and what it leaves in the structure."""

from __future__ import annotations

import numpy as np
import pytest

import vrmltools
from corpus import ids, vrml97_files
from vrmltools.anim.channels import KINDS, extract
from vrmltools.cli import main

ANIMATED = [e for e in vrml97_files() if e.category in ("animated", "hanim")]

HEADER = "#VRML V2.0 utf8\n"
TWO_TARGETS = (
    HEADER
    + """
DEF A Transform { children DEF B Transform { } }
DEF C Transform { }
DEF Clock TimeSensor { cycleInterval 2 loop TRUE }
DEF Mover PositionInterpolator { key [ 0 0.5 1 ] keyValue [ 0 0 0, 1 0 0, 0 0 0 ] }
ROUTE Clock.fraction_changed TO Mover.set_fraction
ROUTE Mover.value_changed TO B.set_translation
ROUTE Mover.value_changed TO C.translation
"""
)


def test_one_interpolator_feeding_two_targets_gives_two_channels():
    found = extract(vrmltools.parse(TWO_TARGETS))
    assert [(c.object, c.field, c.parent) for c in found.channels] == [
        ("B", "translation", "A"),
        ("C", "translation", ""),
    ]
    first = found.channels[0]
    assert (first.type, first.kind, first.interpolator, first.time_sensor) == (
        "position",
        "PositionInterpolator",
        "Mover",
        "Clock",
    )
    assert first.timing.cycle_interval == 2.0 and first.timing.loop
    assert first.routes.value_in == "set_translation"
    assert found.channels[1].routes.value_in == "translation"  # the exposedField alias kept
    assert [c.number for c in found.channels] == [0, 1]
    assert len(found.streamed) == 1 and len(found.routes) == 3


def test_an_interpolator_driven_by_a_script_stays_and_is_reported():
    text = (
        HEADER
        + """
DEF T Transform { }
DEF S Script { eventOut SFFloat f url "javascript: function initialize() { }" }
DEF I PositionInterpolator { key [ 0 1 ] keyValue [ 0 0 0, 1 1 1 ] }
ROUTE S.f TO I.set_fraction
ROUTE I.value_changed TO T.set_translation
"""
    )
    found = extract(vrmltools.parse(text))
    assert found.channels == [] and found.streamed == []
    assert [d.code for d in found.diagnostics] == ["S101"]
    assert "not driven by a TimeSensor" in found.diagnostics[0].message
    assert found.diagnostics[0].location.line == 5  # DEF I, located


def _stays_and_round_trips(tmp_path, body: str, why: str, *split: str) -> None:
    """The world ``HEADER + body`` has one Interpolator that stays in the structure for
    ``why`` (S101), and splits (with ``split``'s options) and decodes with it there."""
    world = tmp_path / "w.wrl"
    world.write_text(HEADER + body, encoding="utf-8")
    found = extract(vrmltools.load(world))
    assert found.channels == [] and [d.code for d in found.diagnostics] == ["S101"]
    assert why in found.diagnostics[0].message
    out = tmp_path / "out"
    assert main(["split", str(world), "-o", str(out), *split]) == 0
    decoded = tmp_path / "decoded.wrl"
    assert main(["decode", str(out / "w.wrl"), str(out / "w.vas"), "-o", str(decoded)]) == 0
    assert "Interpolator" in decoded.read_text()


def test_an_interpolator_routed_to_an_event_its_target_lacks_stays_and_is_reported(tmp_path):
    # the reader only warns of such a ROUTE (V404); streamed, decode could not restore it
    body = """
DEF S Script { url "javascript: function initialize() { }" }
DEF C TimeSensor { loop TRUE }
DEF P OrientationInterpolator { key [ 0 1 ] keyValue [ 0 1 0 0, 0 1 0 1 ] }
ROUTE C.fraction_changed TO P.set_fraction
ROUTE P.value_changed TO S.set_rotation
"""
    _stays_and_round_trips(tmp_path, body, "S (Script) has no eventIn set_rotation")


@pytest.mark.parametrize("interval", ["1e-7", "1e-300"])
def test_a_cycle_shorter_than_the_stream_format_takes_stays_in_the_structure(tmp_path, interval):
    """Found by a fuzz run: split wrote a 1e-7 s cycleInterval, which every reader of the
    .vas then refused (S114); such a channel is not streamed, and the world round-trips."""
    body = f"""
DEF T Transform {{ }}
DEF C TimeSensor {{ cycleInterval {interval} loop TRUE }}
DEF P PositionInterpolator {{ key [ 0 1 ] keyValue [ 0 0 0, 1 1 1 ] }}
ROUTE C.fraction_changed TO P.set_fraction
ROUTE P.value_changed TO T.set_translation
"""
    _stays_and_round_trips(tmp_path, body, "at least 1e-06 s", "--rate", "18k")


def test_a_route_inside_a_used_group_is_one_route_and_its_interpolator_streams():
    # USE shares the group; the ROUTEs written in its body are still one ROUTE each
    text = (
        HEADER
        + """
DEF G Group {
  children [
    DEF T Transform { }
    DEF Clock TimeSensor { cycleInterval 2 loop TRUE }
    DEF Mover PositionInterpolator { key [ 0 1 ] keyValue [ 0 0 0, 1 0 0 ] }
  ]
  ROUTE Clock.fraction_changed TO Mover.set_fraction
  ROUTE Mover.value_changed TO T.set_translation
}
Transform { translation 3 0 0 children USE G }
"""
    )
    found = extract(vrmltools.parse(text))
    assert [(c.object, c.field) for c in found.channels] == [("T", "translation")]
    assert found.diagnostics == [] and len(found.routes) == 2


def test_channels_inside_a_proto_body_carry_its_name_as_scope():
    text = (
        HEADER
        + """
PROTO Spinner [ ] {
  DEF Body Transform { children [
    DEF Clock TimeSensor { loop TRUE }
    DEF Turn OrientationInterpolator { key [ 0 1 ] keyValue [ 0 1 0 0, 0 1 0 3.14 ] }
  ] }
  ROUTE Clock.fraction_changed TO Turn.set_fraction
  ROUTE Turn.value_changed TO Body.set_rotation
}
Spinner { }
"""
    )
    (channel,) = extract(vrmltools.parse(text)).channels
    assert (channel.scope, channel.object, channel.type, channel.width) == (
        "Spinner",
        "Body",
        "rotation",
        4,
    )


def test_hanim_joint_parent_is_the_humanoid():
    text = (
        HEADER
        + """
PROTO Joint [ exposedField SFRotation rotation 0 0 1 0 exposedField MFNode children [ ] ] {
  Transform { rotation IS rotation children IS children } }
PROTO Humanoid [ exposedField MFNode humanoidBody [ ] ] { Group { children IS humanoidBody } }
DEF Body Humanoid { humanoidBody DEF hanim_l_hip Joint { children DEF hanim_l_knee Joint { } } }
DEF Clock TimeSensor { }
DEF KneeRot OrientationInterpolator { key [ 0 1 ] keyValue [ 1 0 0 0, 1 0 0 1 ] }
ROUTE Clock.fraction_changed TO KneeRot.set_fraction
ROUTE KneeRot.value_changed TO hanim_l_knee.set_rotation
"""
    )
    (channel,) = extract(vrmltools.parse(text)).channels
    assert (channel.object, channel.parent) == ("hanim_l_knee", "Body")


def test_coordinate_interpolator_values_are_one_row_per_key():
    text = (
        HEADER
        + """
DEF C Coordinate { point [ 0 0 0, 1 0 0 ] }
DEF Clock TimeSensor { }
DEF M CoordinateInterpolator { key [ 0 1 ] keyValue [ 0 0 0, 1 0 0, 0 1 0, 1 1 0 ] }
ROUTE Clock.fraction_changed TO M.set_fraction
ROUTE M.value_changed TO C.set_point
"""
    )
    (channel,) = extract(vrmltools.parse(text)).channels
    assert channel.values.shape == (2, 6) and channel.points == 2
    assert channel.type == "coordinates"
    assert np.array_equal(channel.key_value, [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])


@pytest.mark.skipif(not ANIMATED, reason="../shared/corpus is absent")
@pytest.mark.parametrize("entry", ANIMATED, ids=ids(ANIMATED))
def test_every_interpolator_is_streamed_reported_or_constant(entry):
    scene = vrmltools.load(entry.path)
    found = extract(scene)
    streamed = {id(n) for n in found.streamed}
    constant = {id(n) for n in found.constant}
    for node in found.constant:  # each sends one value whatever its fraction
        values = np.asarray(node["keyValue"], float).reshape(np.asarray(node["key"]).size, -1)
        assert (values == values[0]).all() and id(node) not in streamed
    for channel in found.channels:
        source = next(n for n in found.streamed if n.name == channel.interpolator)
        assert channel.keys.tobytes() == np.asarray(source["key"], float).tobytes()
        assert channel.key_value.tobytes() == np.asarray(source["keyValue"], float).tobytes()
    routed = {id(r.source_node) for r in scene.routes} | {id(r.target_node) for r in scene.routes}
    reported = {d.message.split(" stays")[0] for d in found.diagnostics}
    for node in scene.walk(unique=True):
        if node.type in KINDS and id(node) in routed:
            assert id(node) in streamed | constant or f"{node.type} {node.name or ''}" in reported


def test_corpus_channels_cover_every_kind_of_animation():
    if not ANIMATED:
        pytest.skip("../shared/corpus is absent")
    types = {c.type for e in ANIMATED for c in extract(vrmltools.load(e.path)).channels}
    assert {"position", "rotation", "scale", "scalar", "color", "coordinates"} <= types

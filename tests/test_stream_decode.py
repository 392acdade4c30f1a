"""decode: channels authenticated against the structure, Interpolators rebuilt in their scope,
TimeSensors found or made with the channel's timing."""

from __future__ import annotations

import numpy as np
import pytest
from streamcases import HEADER, SMALL

import vrmltools
from vrmltools.anim.channels import extract
from vrmltools.anim.diff import diff_scenes
from vrmltools.cli import main
from vrmltools.stream.cull import RateOptions
from vrmltools.stream.decode import decode_scene
from vrmltools.stream.pack import pack
from vrmltools.stream.split import split_scene

PROTO_WORLD = (
    HEADER
    + """
PROTO Spinner [ ] {
  DEF Body Transform { children [
    DEF Clock TimeSensor { loop TRUE cycleInterval 3 }
    DEF Turn OrientationInterpolator { key [ 0 0.5 1 ] keyValue [ 0 1 0 0, 0 1 0 3.14, 0 1 0 6.28 ] }
  ] }
  ROUTE Clock.fraction_changed TO Turn.set_fraction
  ROUTE Turn.value_changed TO Body.set_rotation
}
DEF S Spinner { }
"""
)


def split_and_decode(text: str, **options):
    scene = vrmltools.parse(text)
    data = pack(split_scene(scene, **options).stream)
    structure = vrmltools.parse(vrmltools.dump(scene))
    return structure, decode_scene(structure, data)


def test_channels_in_a_proto_body_go_back_into_it():
    _, decoded = split_and_decode(PROTO_WORLD)
    assert decoded.diagnostics == [] and decoded.errors == []
    again = vrmltools.parse(vrmltools.dump(decoded.scene))
    proto = again.protos[0]
    assert "Turn" in proto.defs and "Turn" not in again.defs
    (channel,) = extract(again).channels
    assert channel.scope == "Spinner" and channel.keys.tolist() == [0, 0.5, 1]


def test_a_missing_time_sensor_is_made_with_the_channel_timing():
    scene = vrmltools.parse(SMALL)
    data = pack(split_scene(scene).stream)
    text = vrmltools.dump(scene).replace("DEF Short TimeSensor", "DEF Other TimeSensor")
    decoded = decode_scene(vrmltools.parse(text), data)
    again = vrmltools.parse(vrmltools.dump(decoded.scene))
    short = again.defs["Short"]
    assert short.type == "TimeSensor" and short["cycleInterval"] == 0.75 and short["loop"]
    channels = {c.interpolator: c for c in extract(again).channels}
    assert channels["Dim"].time_sensor == "Short" and channels["Move"].time_sensor == "Clock"


def test_decoding_into_the_unstripped_world_is_reported_not_doubled(tmp_path, capsys):
    world = tmp_path / "w.wrl"
    world.write_text(SMALL)
    assert main(["split", str(world), "-o", str(tmp_path / "out")]) == 0
    out = tmp_path / "d.wrl"
    vas = str(tmp_path / "out" / "w.vas")
    assert main(["decode", str(world), vas, "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "the structure already has a node Move" in err
    assert f"{out}: not written, as the stream did not decode whole (--partial" in err
    assert not out.exists()
    assert main(["decode", str(world), vas, "-o", str(out), "--partial"]) == 1
    assert len(vrmltools.load(out).routes) == len(vrmltools.parse(SMALL).routes)


def test_an_unknown_level_is_a_usage_error(tmp_path, capsys):
    world = tmp_path / "w.wrl"
    world.write_text(SMALL)
    assert main(["split", str(world), "-o", str(tmp_path / "o")]) == 0
    code = main(
        [
            "decode",
            str(world),
            str(tmp_path / "o" / "w.vas"),
            "-o",
            str(tmp_path / "d.wrl"),
            "--level",
            "2",
        ]
    )
    assert code == 2 and "the stream has no level 2 (it has [0])" in capsys.readouterr().err


def test_a_stream_shorter_than_a_cycle_is_reported_and_ends_on_its_last_value():
    scene = vrmltools.parse(SMALL)
    result = split_scene(scene, duration=1.0)
    cut = {d.message.split(" (")[1].split(")")[0] for d in result.diagnostics if d.code == "S102"}
    assert cut == {"Move", "Turn", "Morph"}  # the 2.5 s cycles, not the 0.75 s loops
    structure = vrmltools.parse(vrmltools.dump(scene))
    decoded = decode_scene(structure, pack(result.stream))
    move = decoded.scene.defs["Move"]
    assert np.allclose(move["key"], [0, 0.4])  # keys up to 1 s, i.e. fraction 0.4
    assert np.allclose(move["keyValue"][-1], [1, 2, 3])


def test_a_world_without_animation_splits_into_an_empty_stream(tmp_path):
    world = tmp_path / "still.wrl"
    world.write_text(HEADER + "Shape { geometry Box { } }\n")
    assert main(["split", str(world), "-o", str(tmp_path / "o")]) == 0
    out = tmp_path / "d.wrl"
    assert (
        main(
            [
                "decode",
                str(tmp_path / "o" / "still.wrl"),
                str(tmp_path / "o" / "still.vas"),
                "-o",
                str(out),
            ]
        )
        == 0
    )
    assert vrmltools.dump(vrmltools.load(out)) == vrmltools.dump(vrmltools.load(world))


def test_a_player_seeks_to_any_time_and_gives_what_the_whole_stream_gives():
    from vrmltools.anim.interpolate import rotations_to_quaternions, sample_channel
    from vrmltools.stream.player import Player

    channels = {c.number: c for c in extract(vrmltools.parse(SMALL)).channels}
    player = Player(pack(split_scene(vrmltools.parse(SMALL), packet=0.4).stream))
    for t in (2.2, 0.0, 1.3, 0.41, 2.5, 0.8):  # out of order: seek, rewind
        values = player.sample(t)
        assert set(values) == set(channels)
        for number, value in values.items():
            side = "left" if t == 2.5 else "right"  # the stream's end: the value reached
            expected = sample_channel(channels[number], np.array([t]), side)[0]
            if channels[number].is_rotation:
                q = rotations_to_quaternions(np.stack([value, expected]))
                assert abs(q[0] @ q[1]) > 1 - 1e-12
            else:
                assert np.allclose(value, expected, atol=1e-12)
    assert player.packet_at(1.3).time == pytest.approx(1.2)
    assert player.packet_at(99).time == pytest.approx(2.4)


def test_decode_into_a_missing_folder_is_a_usage_error(tmp_path, capsys):
    world = tmp_path / "w.wrl"
    world.write_text(SMALL)
    assert main(["split", str(world), "-o", str(tmp_path / "o")]) == 0
    out = tmp_path / "nowhere" / "d.wrl"
    code = main(
        ["decode", str(tmp_path / "o" / "w.wrl"), str(tmp_path / "o" / "w.vas"), "-o", str(out)]
    )
    assert code == 2 and "does not exist" in capsys.readouterr().err


def test_a_level_that_culls_one_target_of_a_shared_interpolator_keeps_the_other():
    """One Interpolator routed to a far and a near Transform is two channels; a rate that
    drops the far one must still animate the near one (they part into two Interpolators)."""
    world = (
        HEADER
        + """Viewpoint { position 0 0 10 }
Transform { translation 0 0 -200 children DEF Far Transform { } }
DEF Near Transform { }
DEF Clock TimeSensor { cycleInterval 4 loop TRUE }
DEF Path PositionInterpolator { key [0 0.1 0.2 0.3 0.4 0.5 0.6 0.7 0.8 0.9 1]
  keyValue [0 0 0, 1 0 0, 1 1 0, 0 0 0, 2 3 1, 0 1 0, 3 2 1, 0 0 0, 1 2 3, 2 1 0, 0 0 0] }
ROUTE Clock.fraction_changed TO Path.set_fraction
ROUTE Path.value_changed TO Far.set_translation
ROUTE Path.value_changed TO Near.set_translation
"""
    )
    original = vrmltools.parse(world)
    stripped = vrmltools.parse(world)
    stream = split_scene(stripped, packet=4.0, rates=RateOptions((250.0,))).stream
    decoded = decode_scene(vrmltools.parse(vrmltools.dump(stripped)), pack(stream)).scene
    report = diff_scenes(original, decoded)
    (near,) = [c for c in report.channels if c.channel.object == "Near"]
    assert near.max_error < 0.01  # every key kept, to the quantizer's step
    assert [m["object"] for m in report.missing] == ["Far"]  # dropped in the only packet
    assert report.summary["max_value_error"] == pytest.approx(3.74, abs=0.01)  # Far, held


def test_a_target_field_of_another_type_is_refused_not_routed():
    """A structure whose Arm is a PROTO with an SFVec3f field named rotation: a ROUTE
    from the stream's OrientationInterpolator to it would be ill-typed (V405)."""
    data = pack(split_scene(vrmltools.parse(SMALL)).stream)
    structure = vrmltools.dump(split_scene(vrmltools.parse(SMALL)).structure).replace(
        "DEF Arm Transform {",
        "DEF Arm Fake {",
    )
    fake = "PROTO Fake [ exposedField SFVec3f rotation 0 0 0 exposedField SFVec3f translation"
    fake += " 0 0 0 exposedField MFNode children [ ] ] { Transform { children IS children } }\n"
    decoded = decode_scene(vrmltools.parse(HEADER + fake + structure.split("\n", 1)[1]), data)
    (refused,) = [d for d in decoded.diagnostics if d.code == "S103"]
    assert "Arm.set_rotation is SFVec3f, the OrientationInterpolator sends" in str(refused)
    vrmltools.parse(vrmltools.dump(decoded.scene))  # what is written reads back clean

"""split and decode over the animated corpus: lossless, and every packet decodes alone."""

from __future__ import annotations

import errno
import os
from collections import Counter

import numpy as np
import pytest
from oracle import TOVRMLX3D, tovrmlx3d_summary
from streamcases import ANIMATED, SMALL

import vrmltools
from corpus import animated_files, ids
from vrmltools.anim.channels import KINDS, extract
from vrmltools.anim.diff import diff_scenes
from vrmltools.anim.interpolate import rotations_to_quaternions, sample_channel
from vrmltools.cli import main
from vrmltools.errors import StreamError
from vrmltools.stream.command import frame_rate
from vrmltools.stream.pack import pack, unpack
from vrmltools.stream.packets import channels_from_packets, sample_packet
from vrmltools.stream.split import split_scene, stem

needs_corpus = pytest.mark.skipif(not ANIMATED, reason="../shared/corpus is absent")


def route_set(scene) -> Counter:
    routes = [
        s
        for s in vrmltools.model.scene.walk_statements(scene.statements, protos=True)
        if isinstance(s, vrmltools.Route)
    ]
    return Counter((r.source, r.source_field, r.target, r.target_field) for r in routes)


def split_decode(tmp_path, source: str, *extra: str):
    out = tmp_path / "out"
    assert main(["split", source, "-o", str(out), *extra]) == 0
    name = stem(source)
    decoded = tmp_path / "decoded.wrl"
    code = main(["decode", str(out / f"{name}.wrl"), str(out / f"{name}.vas"), "-o", str(decoded)])
    return out / f"{name}.wrl", out / f"{name}.vas", decoded, code


def assert_rebuilt_equal(original, decoded):
    found = extract(original)
    for node in found.streamed:
        scope_defs = (
            decoded.defs
            if node.name in decoded.defs
            else {n.name: n for n in decoded.walk(protos=True) if n.name}
        )
        again = scope_defs[node.name]
        assert again.type == node.type
        assert np.asarray(again["key"]).tobytes() == np.asarray(node["key"]).tobytes()
        assert np.asarray(again["keyValue"]).tobytes() == np.asarray(node["keyValue"]).tobytes()
    assert route_set(decoded) == route_set(original)


# every animated world of the corpus, any category, X3D XML files too (read as VRML97)
ROUND_TRIPS = animated_files(("vrml97", "x3d-xml"))


@needs_corpus
@pytest.mark.parametrize("entry", ROUND_TRIPS, ids=ids(ROUND_TRIPS))
def test_split_then_decode_rebuilds_every_interpolator_bit_for_bit(entry, tmp_path):
    structure, _, decoded_path, code = split_decode(tmp_path, str(entry.path))
    assert code == 0
    original = vrmltools.load(entry.path)
    found = extract(original)
    streamed = {n.name for n in found.streamed}
    left = {n.name for n in vrmltools.load(structure).walk(protos=True) if n.name}
    assert not streamed & left and {n.name for n in found.constant} <= left
    decoded = vrmltools.load(decoded_path)
    assert_rebuilt_equal(original, decoded)
    report = diff_scenes(original, decoded)
    assert report.passed and not report.missing
    assert report.summary["max_rotation_error_deg"] == 0.0
    assert report.summary["max_value_error"] == 0.0
    assert report.summary["max_joint_error"] == 0.0


STREAMED = [e for e in ANIMATED if extract(vrmltools.load(e.path)).channels]


@pytest.mark.skipif(TOVRMLX3D is None, reason="tovrmlx3d (Debian view3dscene) not installed")
@pytest.mark.parametrize("entry", STREAMED, ids=ids(STREAMED))
def test_tovrmlx3d_reads_the_stripped_file_without_and_the_decoded_with_the_interpolators(
    entry, tmp_path
):
    structure, _, decoded, _ = split_decode(tmp_path, str(entry.path))
    streamed = Counter(n.type for n in extract(vrmltools.load(entry.path)).streamed)
    stripped = tovrmlx3d_summary(structure, fix_lod_level=True)
    rebuilt = tovrmlx3d_summary(decoded, fix_lod_level=True)
    for kind in KINDS:
        assert (
            rebuilt.node_counts.get(kind, 0) - stripped.node_counts.get(kind, 0) == streamed[kind]
        )
    assert stripped.def_names <= rebuilt.def_names
    names = {n.name for n in extract(vrmltools.load(entry.path)).streamed}
    assert names <= rebuilt.def_names and not names & stripped.def_names


@needs_corpus
@pytest.mark.parametrize("entry", ANIMATED, ids=ids(ANIMATED))
def test_any_single_packet_gives_the_values_of_the_whole_stream(entry):
    result = split_scene(vrmltools.load(entry.path), packet=0.5)
    assert_packets_agree(unpack(pack(result.stream)))


def assert_packets_agree(stream):
    """Each packet alone gives, over its span, what the whole stream gives."""
    whole = {c.number: c for c in channels_from_packets(stream)}
    packets = stream.data_packets()
    spans = [np.linspace(p.time, p.time + p.duration, 7) for p in packets]
    rows = {c.number: c for c in stream.channels}
    alone_values = [sample_packet(p, rows, t) for p, t in zip(packets, spans, strict=True)]
    for row in stream.channels:
        # at a packet's end the value is the one reached from before (a loop's last key)
        inner = sample_channel(whole[row.number], np.concatenate([t[:-1] for t in spans]))
        ends = sample_channel(whole[row.number], np.array([t[-1] for t in spans]), "left")
        for k, values in enumerate(alone_values):
            alone = values[row.number]
            expected = np.concatenate([inner[6 * k : 6 * k + 6], ends[k : k + 1]])
            if row.is_rotation:
                dots = np.abs(
                    np.einsum(
                        "ni,ni->n",
                        rotations_to_quaternions(alone),
                        rotations_to_quaternions(expected),
                    )
                )
                assert np.all(dots > 1 - 1e-9)
            else:
                assert np.allclose(alone, expected, rtol=1e-9, atol=1e-9)


def test_small_world_all_kinds_lossless_with_short_packets(tmp_path):
    source = tmp_path / "small.wrl"
    source.write_text(SMALL)
    _, vas, decoded, code = split_decode(tmp_path, str(source), "--packet", "0.3")
    assert code == 0
    assert_rebuilt_equal(vrmltools.parse(SMALL), vrmltools.load(decoded))
    assert_packets_agree(unpack(vas.read_bytes()))


def test_fps_resamples_to_full_frames(tmp_path):
    result = split_scene(vrmltools.parse(SMALL), fps=30)
    back = channels_from_packets(unpack(pack(result.stream)))
    move = next(c for c in back if c.interpolator == "Move")
    assert move.keys.size == 2.5 * 30 + 1 and move.keys[-1] == 1.0
    original = next(c for c in extract(vrmltools.parse(SMALL)).channels if c.interpolator == "Move")
    assert np.allclose(
        sample_channel(move, np.linspace(0, 2.5, 50)),
        sample_channel(original, np.linspace(0, 2.5, 50)),
        atol=0.2,
    )
    assert np.allclose(move.values, sample_channel(original, move.keys * 2.5), atol=1e-12)


def test_duration_unrolls_loops(tmp_path):
    result = split_scene(vrmltools.parse(SMALL), duration=5.0)
    assert result.stream.duration == 5.0 and len(result.stream.packets) == 5
    dim = next(c for c in result.stream.channels if c.interpolator == "Dim")
    cycles = {
        int(c)
        for p in result.stream.data_packets()
        for f in p.frames
        if f.channel == dim.number
        for c in f.cycles
    }
    assert cycles == set(range(7))  # 0.75 s cycles over 5 s
    back = channels_from_packets(unpack(pack(result.stream)))
    assert [c.keys.tolist() for c in back if c.interpolator == "Dim"] == [[0.0, 1.0]]


def test_a_cut_on_a_key_decodes_to_the_keys_up_to_the_cut():
    """``--duration`` shorter than a cycle, ending on a key: that key is the channel's last,
    with no trailing edge frame of an earlier packet after it."""
    world = """#VRML V2.0 utf8
DEF T Transform { }
DEF TS TimeSensor { cycleInterval 4 loop TRUE }
DEF PI PositionInterpolator { key [0 0.1 0.5 1] keyValue [0 0 0, 1 0 0, 1 1 0, 0 0 0] }
ROUTE TS.fraction_changed TO PI.set_fraction
ROUTE PI.value_changed TO T.set_translation
"""
    for cut, keys in [(2.0, [0, 0.1, 0.5]), (3.0, [0, 0.1, 0.5, 0.75])]:
        stream = unpack(pack(split_scene(vrmltools.parse(world), duration=cut).stream))
        (channel,) = channels_from_packets(stream)
        assert channel.keys.tolist() == keys


def test_split_never_overwrites_without_force(tmp_path, capsys):
    source = tmp_path / "small.wrl"
    source.write_text(SMALL)
    out = tmp_path / "out"
    assert main(["split", str(source), "-o", str(out)]) == 0
    before = (out / "small.vas").read_bytes()
    assert main(["split", str(source), "-o", str(out), "--packet", "0.5"]) == 2
    assert "exists; use --force" in capsys.readouterr().err
    assert (out / "small.vas").read_bytes() == before
    assert main(["split", str(source), "-o", str(out), "--packet", "0.5", "--force"]) == 0
    assert (out / "small.vas").read_bytes() != before


def test_stem_drops_every_vrml_suffix():
    assert [stem(n) for n in ("a/b.wrl", "c.wrl.gz", "d.wrz", "e.WRL", "f.gz")] == list("bcdef")
    assert [stem(n) for n in ("g.x3d", "h.x3dz", "i.vrml")] == list("ghi")  # X3D input too


def test_a_default_stream_of_more_than_ten_minutes_is_said():
    text = SMALL.replace("cycleInterval 2.5", "cycleInterval 700")
    assert "cycleInterval 700" in text
    codes = [d.code for d in split_scene(vrmltools.parse(text)).diagnostics]
    assert "S106" in codes
    assert "S106" not in [
        d.code for d in split_scene(vrmltools.parse(text), duration=60).diagnostics
    ]


def test_split_refuses_to_overwrite_its_input(tmp_path, capsys):
    source = tmp_path / "small.wrl"
    source.write_text(SMALL)
    assert main(["split", str(source), "-o", str(tmp_path), "--force"]) == 2
    assert "is the input; inputs are never overwritten" in capsys.readouterr().err
    assert source.read_text() == SMALL and not (tmp_path / "small.vas").exists()


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--packet", "1e-9"], "packets (at most 1000000); choose longer packets"),
        (["--packet", "5e-324"], "packets of 4.94066e-324 s are too short for 2.5 s"),
        (["--duration", "1e8", "--packet", "1000"], "frames over 1e+08 s (at most 20000000)"),
    ],
)
def test_split_refuses_streams_past_the_limits(tmp_path, capsys, options, message):
    source = tmp_path / "small.wrl"
    source.write_text(SMALL)
    assert main(["split", str(source), "-o", str(tmp_path / "o"), *options]) == 1
    err = capsys.readouterr().err
    assert message in err and "[S104]" in err and err.startswith(f"{source}: error: ")
    assert not (tmp_path / "o").exists()  # nothing half-written, not even the folder


@pytest.mark.parametrize("fps", ["100001", "1e6", "inf"])
def test_split_refuses_more_frames_a_second_than_a_stream_can_say(tmp_path, capsys, fps):
    """A reader refuses a level of more than 100,000 frames a second: split wrote one (and
    at 1e6 a 1.1 GB stream from a 66 kB humanoid) with exit 0."""
    source = tmp_path / "small.wrl"
    source.write_text(SMALL)
    out = tmp_path / "o"
    with pytest.raises(SystemExit) as stop:
        main(["split", str(source), "-o", str(out), "--rate", "18k", "--fps", fps])
    assert stop.value.code == 2 and "--fps" in capsys.readouterr().err
    assert not out.exists()
    assert frame_rate("100000") == 100000.0  # the most a stream can say is taken
    with pytest.raises(StreamError, match="more than 20000000 frames a cycle"):
        split_scene(vrmltools.parse(SMALL), fps=1e12)  # the library's own bound


def test_split_cli_fps_and_duration(tmp_path):
    source = tmp_path / "small.wrl"
    source.write_text(SMALL)
    _, vas, decoded, code = split_decode(tmp_path, str(source), "--fps", "20", "--duration", "5")
    assert code == 0
    stream = unpack(vas.read_bytes())
    assert stream.duration == 5.0 and len(stream.packets) == 5
    move = vrmltools.load(decoded).defs["Move"]
    assert len(move["key"]) == 2.5 * 20 + 1


@pytest.mark.parametrize("extra", [["--rate", "1"], []])
def test_a_failed_split_leaves_no_output_folder(tmp_path, extra):
    world = tmp_path / "w.wrl"
    world.write_text(SMALL if extra else "#VRML V2.0 utf8\nShape { geometry Box { size 1 1 } }\n")
    out = tmp_path / "out"
    assert main(["split", str(world), "-o", str(out), *extra]) in (1, 2)
    assert not out.exists()


def test_a_split_that_cannot_write_its_stream_leaves_the_old_pair(tmp_path, capsys, monkeypatch):
    """A full disk while writing the .vas: a located error, and the structure and stream
    of the last split stay as they were, a matching pair."""
    source = tmp_path / "small.wrl"
    source.write_text(SMALL)
    out = tmp_path / "out"
    assert main(["split", str(source), "-o", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    calls = []
    real = os.fsync

    def fsync(fd: int) -> None:  # the second file of the pair finds the disk full
        calls.append(fd)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    capsys.readouterr()
    assert main(["split", str(source), "-o", str(out), "--packet", "0.5", "--force"]) == 1
    err = capsys.readouterr().err
    assert f"{out / 'small.vas'}: error: cannot write file: No space left" in err
    assert "Traceback" not in err and "[V107]" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_outputs_that_are_folders_or_empty_are_usage_errors(tmp_path, capsys):
    source = tmp_path / "small.wrl"
    source.write_text(SMALL)
    (tmp_path / "out" / "small.vas").mkdir(parents=True)
    assert main(["split", str(source), "-o", str(tmp_path / "out"), "--force"]) == 2
    assert "small.vas is a folder, not a file" in capsys.readouterr().err
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["small.vas"]
    assert main(["split", str(source), "-o", str(tmp_path / "ok")]) == 0
    made = [str(tmp_path / "ok" / name) for name in ("small.wrl", "small.vas")]
    capsys.readouterr()
    assert main(["decode", *made, "-o", ""]) == 2
    assert "the output path is empty" in capsys.readouterr().err
    assert main(["fmt", str(source), "-o", ""]) == 2  # not standard output, as no -o is
    assert "the output path is empty" in capsys.readouterr().err


@pytest.mark.parametrize(
    "world",
    [
        # in a Switch's choice: stripping it would shift whichChoice to the next child
        """DEF T Transform { } DEF TS TimeSensor { loop TRUE }
DEF SW Switch { whichChoice 1 choice [
  DEF PI PositionInterpolator { key [0 1] keyValue [0 0 0, 2 0 0] } Shape { geometry Sphere { } } ] }
ROUTE TS.fraction_changed TO PI.set_fraction ROUTE PI.value_changed TO T.set_translation""",
        # in an LOD's level: the far level would become the near one
        """DEF T Transform { } DEF TS TimeSensor { loop TRUE }
LOD { range [ 10 ] level [
  DEF PI PositionInterpolator { key [0 1] keyValue [0 0 0, 2 0 0] } Shape { geometry Sphere { } } ] }
ROUTE TS.fraction_changed TO PI.set_fraction ROUTE PI.value_changed TO T.set_translation""",
        # a PROTO body's first node: it is the PROTO's type
        """PROTO Mover [ ] {
  DEF PI PositionInterpolator { key [0 1] keyValue [0 0 0, 2 0 0] }
  DEF T Transform { children Shape { geometry Box { } } } DEF TS TimeSensor { loop TRUE }
  ROUTE TS.fraction_changed TO PI.set_fraction ROUTE PI.value_changed TO T.set_translation }
Group { children [ Mover { } ] }""",
        # a name DEFined again: decode's ROUTE at the end would reach the later X
        """DEF X Transform { } DEF TS TimeSensor { loop TRUE }
DEF PI PositionInterpolator { key [0 1] keyValue [0 0 0, 2 0 0] }
ROUTE TS.fraction_changed TO PI.set_fraction ROUTE PI.value_changed TO X.set_translation
DEF X Transform { translation 0 3 0 }""",
    ],
    ids=["switch", "lod", "proto-first", "redefined"],
)
def test_an_interpolator_whose_removal_would_change_the_world_stays(world, tmp_path):
    source = tmp_path / "w.wrl"
    source.write_text("#VRML V2.0 utf8\n" + world, encoding="utf-8")
    result = split_scene(vrmltools.load(source))
    assert result.stream.channels == []
    assert [d.code for d in result.diagnostics if d.code == "S101"] == ["S101"]
    assert vrmltools.dump(result.structure) == vrmltools.dump(vrmltools.load(source))
    # and diff still compares it: the world against itself, decoded
    _, _, decoded, code = split_decode(tmp_path, str(source))
    assert code == 0
    report = diff_scenes(vrmltools.load(source), vrmltools.load(decoded))
    assert len(report.channels) == 1 and report.passed


FAN_IN = """#VRML V2.0 utf8
DEF T1 TimeSensor { cycleInterval 2 loop TRUE }
DEF X Transform { children [ DEF C Transform { translation 0 1 0 } ] }
DEF A OrientationInterpolator { key [ 0 1 ] keyValue [ 0 0 1 0, 0 0 1 3 ] }
DEF B OrientationInterpolator { key [ 0 1 ] keyValue [ 0 0 1 1, 0 0 1 2 ] }
DEF K OrientationInterpolator { key [ 0 1 ] keyValue [ 0 0 1 0.5, 0 0 1 0.5 ] }
ROUTE T1.fraction_changed TO A.set_fraction
ROUTE T1.fraction_changed TO B.set_fraction
ROUTE T1.fraction_changed TO K.set_fraction
ROUTE A.value_changed TO X.set_rotation
ROUTE B.value_changed TO X.rotation
ROUTE K.value_changed TO X.set_rotation
"""


@pytest.mark.parametrize(
    ("kept", "streamed"),
    [("K", []), ("", ["A", "B"])],
    ids=["a-constant-one-stays", "all-streamed"],
)
def test_interpolators_into_one_field_leave_together_or_not_at_all(tmp_path, kept, streamed):
    # Events at one time into one eventIn: VRML leaves the outcome to their order, and
    # decode adds its ROUTEs at the end; so with K's ROUTE staying, A and B (set_rotation
    # and rotation are one field) stay too, in their places, and the world plays as before
    world = FAN_IN if kept else FAN_IN.replace("ROUTE K.value_changed TO X.set_rotation\n", "")
    source = tmp_path / "w.wrl"
    source.write_text(world, encoding="utf-8")
    result = split_scene(vrmltools.load(source))
    assert [c.interpolator for c in result.stream.channels] == streamed
    notes = [d.message for d in result.diagnostics if d.code == "S101"]
    if kept:
        assert len(notes) == 2 and all("X.rotation is also set by" in m for m in notes)
    _, _, decoded, code = split_decode(tmp_path, str(source))
    assert code == 0
    report = diff_scenes(vrmltools.load(source), vrmltools.load(decoded))
    assert report.passed and report.summary["max_joint_error"] == 0.0


CONSTANTS = """#VRML V2.0 utf8
DEF Arm Transform { rotation 0 0 1 0.5 children [ Shape { geometry IndexedFaceSet {
  coord DEF Pts Coordinate { point [ 0 0 0, 1 0 0, 0 1 0 ] } coordIndex [ 0 1 2 ] } } ] }
DEF Clock TimeSensor { cycleInterval 2 loop TRUE }
DEF Hold OrientationInterpolator { key [ 0 0.3 1 ] keyValue [ 0 1 0 2, 0 1 0 2, 0 1 0 2 ] }
DEF Pose CoordinateInterpolator { key [ 0 1 ] keyValue [ 0 0 0, 2 0 0, 0 2 0,  0 0 0, 2 0 0, 0 2 0 ] }
DEF Move PositionInterpolator { key [ 0 1 ] keyValue [ 0 0 0, 1 0 0 ] }
ROUTE Clock.fraction_changed TO Hold.set_fraction
ROUTE Hold.value_changed TO Arm.set_rotation
ROUTE Clock.fraction_changed TO Pose.set_fraction
ROUTE Pose.value_changed TO Pts.set_point
ROUTE Clock.fraction_changed TO Move.set_fraction
ROUTE Move.value_changed TO Arm.set_translation
"""


@pytest.mark.parametrize("extra", [[], ["--rate", "2k,600"]])
def test_an_interpolator_whose_value_never_changes_stays_in_the_structure(tmp_path, extra):
    # Hold turns the arm to 2 rad, not the authored 0.5, and Pose moves points the authored
    # Coordinate does not have: a stream that lost them would show the authored values
    source = tmp_path / "w.wrl"
    source.write_text(CONSTANTS, encoding="utf-8")
    structure, stream, decoded, code = split_decode(tmp_path, str(source), *extra)
    assert code == 0
    kept = vrmltools.load(structure)
    assert {"Hold", "Pose"} <= set(kept.defs) and "Move" not in kept.defs
    assert route_set(kept) == Counter(
        (r.source, r.source_field, r.target, r.target_field)
        for r in vrmltools.load(source).routes
        if "Move" not in (r.source, r.target)
    )
    assert [c.interpolator for c in unpack(stream.read_bytes()).channels] == ["Move"]
    report = diff_scenes(vrmltools.load(source), vrmltools.load(decoded))
    errors = {c.channel.interpolator: c.max_error for c in report.channels}
    assert errors["Hold"] == errors["Pose"] == 0.0  # exact at every rate
    if not extra:
        assert report.passed


def test_a_nearly_constant_interpolator_is_streamed():
    text = CONSTANTS.replace("0 1 0 2 ]", "0 1 0 2.000001 ]")
    found = extract(vrmltools.parse(text))
    assert [c.interpolator for c in found.channels] == ["Hold", "Move"]
    assert [n.name for n in found.constant] == ["Pose"]

"""The guard of ``split --rate``: the guarded Humanoid's Joints stay under the limit in
every packet the budget allows, measured here on the decoded files; budgets still hold,
levels already within keep their culls, no channel the first cull sends is dropped, and
what cannot be reached is said.  It holds 5 cm by default, ``--max-error LENGTH``
another limit."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from vrmltools.anim.channels import extract
from vrmltools.anim.diff import animated_fields, world_positions
from vrmltools.cli import main
from vrmltools.mocap.paper_scene import paper_scene
from vrmltools.model.scene import Scene
from vrmltools.shcm.scene import scene_priorities
from vrmltools.stream import guard
from vrmltools.stream.command import length
from vrmltools.stream.cull import DEFAULT_MAX_ERROR, RateOptions, culled_frames
from vrmltools.stream.decode import decode_scene
from vrmltools.stream.format import STRUCTS
from vrmltools.stream.guard import GuardError
from vrmltools.stream.pack import pack, pack_packets, unpack_lenient
from vrmltools.stream.packets import DataPacket, Stream
from vrmltools.stream.split import split_scene
from vrmltools.syntax.reader import parse
from vrmltools.writers.vrml97 import dump

MOCAP = Path(__file__).resolve().parents[2] / "shared" / "mocap"
pytestmark = pytest.mark.skipif(not MOCAP.is_dir(), reason="../shared/mocap not present")
SECONDS = 6
T = np.arange(SECONDS * 30 + 1) / 30.0


@pytest.fixture(scope="module")
def text() -> str:
    return dump(paper_scene(MOCAP, duration=SECONDS))


def joint_positions(scene: Scene, humanoid: str) -> np.ndarray:
    """(frames, joints, 3): the Humanoid's H-Anim Joints at every frame, as a player
    poses them from the scene's Interpolators."""
    animated = animated_fields(scene, extract(scene).channels, T)
    where = world_positions(scene.defs[humanoid], animated, T.size)
    joints = sorted(n for n in where if scene.defs[n].type == "Joint")
    return np.stack([where[j] for j in joints], axis=1)


def worst_per_packet(text: str, options: RateOptions, humanoid: str) -> tuple[np.ndarray, list]:
    """Per level, each 1 s packet's largest Joint error (m) of the decoded file; and the
    split's diagnostics.  Checks every packet's budget on the way."""
    result = split_scene(parse(text), rates=options)
    for size, packet in zip(pack_packets(result.stream), result.stream.packets, strict=True):
        assert isinstance(packet, DataPacket)
        assert len(size) * 8 <= options.rates[packet.level] * packet.duration
    data, structure = pack(result.stream), dump(result.structure)
    reference = joint_positions(parse(text), humanoid)
    out = []
    for k in range(len(options.rates)):
        decoded = decode_scene(parse(structure), data, level=k).scene
        error = np.linalg.norm(joint_positions(decoded, humanoid) - reference, axis=2).max(1)
        out.append([error[30 * s : 30 * s + 31].max() for s in range(SECONDS)])
    return np.array(out), result.diagnostics


def test_the_nearest_humanoid_is_held_under_the_limit(text):
    plain, _ = worst_per_packet(text, RateOptions((10000.0,), max_error=None), "a_hanim_humanoid")
    limit = 0.7 * plain.max()  # below what rd alone gives, so the guard has work to do
    guarded, said = worst_per_packet(
        text, RateOptions((10000.0,), max_error=limit), "a_hanim_humanoid"
    )
    assert guarded.max() <= limit < plain.max()
    assert not [d for d in said if d.code == "S105"]


def test_by_default_the_nearest_humanoid_is_held_within_5_cm(text):
    plain, _ = worst_per_packet(text, RateOptions((10000.0,), max_error=None), "a_hanim_humanoid")
    held, said = worst_per_packet(text, RateOptions((10000.0,)), "a_hanim_humanoid")
    assert held.max() <= DEFAULT_MAX_ERROR < plain.max()
    assert not [d for d in said if d.code == "S105"]


@pytest.mark.parametrize("rate", [6000.0, 10000.0])
def test_the_rounds_never_drop_a_channel_the_first_cull_sends(text, rate):
    """The guard takes frames from the other characters, never a whole limb: dropping one
    left a far character frozen (at 6 kbit/s on the 60 s scene, its worst Joint 343 cm
    off against 84 for rd's culls alone)."""
    limit = 0.01  # out of reach: every round culls again
    plain = split_scene(parse(text), rates=RateOptions((rate,), max_error=None)).stream
    held = split_scene(parse(text), rates=RateOptions((rate,), max_error=limit))
    assert [d.code for d in held.diagnostics].count("S105") == 1
    assert level_bytes(held.stream, 0) != level_bytes(plain, 0)
    for before, after in zip(plain.packets, held.stream.packets, strict=True):
        assert isinstance(before, DataPacket) and isinstance(after, DataPacket)
        assert {f.channel for f in before.frames} <= {f.channel for f in after.frames}


def test_where_the_rounds_run_out_a_packet_over_goes_as_its_best_cut(text, monkeypatch):
    """The chains a round raises take bits from the character's other chains, so a packet
    the budget cannot hold swings between them: each packet still over after the last
    round is sent as the cut of it, of all the rounds' (the first cull's included), whose
    worst Joint was least, and the others as their last round left them."""
    original = guard._PacketErrors.worst
    checks: list[tuple[np.ndarray, list[DataPacket]]] = []

    def recorded(self, culled, level):
        found = original(self, culled, level)
        checks.append((found.max(axis=1), [p for p in culled if p.level == level]))
        return found

    monkeypatch.setattr(guard._PacketErrors, "worst", recorded)
    limit = 0.05  # out of reach at 6 kbit/s in some packets, not in others
    held = split_scene(parse(text), rates=RateOptions((6000.0,), max_error=limit))
    *rounds, final = checks
    assert len(rounds) == guard.ROUNDS + 1  # the first cull's check and one per round
    worst = np.array([w for w, _ in rounds])
    best = worst.argmin(axis=0)  # the first of the least
    over = worst[-1] > limit
    assert over.any() and not over.all()
    assert (best[over] < guard.ROUNDS).any()  # some packet's last cut is not its best
    sent = [p for p in held.stream.packets if isinstance(p, DataPacket)]
    for i, packet in enumerate(sent):
        expected = rounds[best[i]][1][i] if over[i] else rounds[-1][1][i]
        assert packet is expected
    np.testing.assert_array_equal(final[0][over], worst.min(axis=0)[over])
    assert (final[0][over] < worst[-1][over]).any()
    assert [d.code for d in held.diagnostics].count("S105") == 1


def split_10k(folder: Path, text: str, *options: str) -> bytes:
    """``split --rate 10k`` of ``text`` with ``options``: the stream it writes."""
    source = folder / "scene.wrl"
    source.write_text(text)
    out = folder / "out"
    args = ["split", str(source), "-o", str(out), "--rate", "10k", "--jobs", "1", "--force"]
    assert main([*args, *options]) == 0
    return (out / "scene.vas").read_bytes()


def test_max_error_off_splits_as_rd_alone(tmp_path, text):
    plain = pack(split_scene(parse(text), rates=RateOptions((10000.0,), max_error=None)).stream)
    assert split_10k(tmp_path, text, "--max-error", "off") == plain
    assert split_10k(tmp_path, text) != plain  # the default guards, and has work to do here


def test_guard_alone_holds_that_humanoid_at_the_default_limit(tmp_path, text):
    options = RateOptions((10000.0,), guard="b_hanim_humanoid")
    ours = pack(split_scene(parse(text), rates=options).stream)
    assert split_10k(tmp_path, text, "--guard", "b_hanim_humanoid") == ours


def level_bytes(stream: Stream, level: int) -> list[bytes]:
    return [
        b for b, p in zip(pack_packets(stream), stream.packets, strict=True) if p.level == level
    ]


def test_a_level_already_within_keeps_its_packets(text):
    rates = (18000.0, 10000.0)
    worst, _ = worst_per_packet(text, RateOptions(rates, max_error=None), "a_hanim_humanoid")
    limit = float(worst[0].max()) * 1.01  # 18k is within everywhere, 10k is not
    assert worst[1].max() > limit
    plain = split_scene(parse(text), rates=RateOptions(rates, max_error=None)).stream
    options = RateOptions(rates, max_error=limit)
    guarded = split_scene(parse(text), rates=options).stream
    assert level_bytes(plain, 0) == level_bytes(guarded, 0)  # byte for byte
    assert level_bytes(plain, 1) != level_bytes(guarded, 1)


def test_each_level_is_guarded_on_its_own(text):
    """A level's corrections come from its own errors: asking for other rates besides
    changes none of its packets."""
    limit = 0.03
    alone = RateOptions((10000.0,), max_error=limit)
    among = replace(alone, rates=(14000.0, 10000.0, 6000.0))
    alone_stream = split_scene(parse(text), rates=alone).stream
    among_stream = split_scene(parse(text), rates=among).stream
    head = STRUCTS["packet"].size  # the bodies: a packet's header holds its level number
    ours = [b[head:] for b in level_bytes(alone_stream, 0)]
    assert ours == [b[head:] for b in level_bytes(among_stream, 1)]


def test_another_humanoid_can_be_guarded(text):
    plain, _ = worst_per_packet(text, RateOptions((10000.0,), max_error=None), "b_hanim_humanoid")
    limit = 0.7 * plain.max()
    options = RateOptions((10000.0,), max_error=limit, guard="b_hanim_humanoid")
    guarded, _ = worst_per_packet(text, options, "b_hanim_humanoid")
    assert guarded.max() <= limit < plain.max()


def test_a_limit_out_of_reach_is_said_and_the_stream_still_written(tmp_path, text, capsys):
    source = tmp_path / "scene.wrl"
    source.write_text(text)
    out = tmp_path / "out"
    args = ["split", str(source), "-o", str(out), "--rate", "10k", "--max-error", "1mm"]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "a_hanim_humanoid's Joints stay over 0.1 cm at 10000 bit/s (level 0)" in err
    assert "[S105]" in err
    assert (out / "scene.vas").stat().st_size > 0 and (out / "scene.wrl").stat().st_size > 0


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--max-error", "5cm"], "--max-error needs --rate"),
        (["--rate", "10k", "--method", "paper", "--max-error", "5cm"], "is for --method rd"),
        (["--rate", "10k", "--max-error", "off", "--guard", "a_hanim_humanoid"], "off has none"),
        (["--rate", "10k", "--method", "paper", "--guard", "a_hanim_humanoid"], "for --method rd"),
        (["--rate", "10k", "--guard", "nobody"], "no Humanoid of that"),
        (["--rate", "10k", "--max-error", "5cm", "--guard", "nobody"], "no Humanoid of that"),
        (["--rate", "10k", "--max-error", "5 parsecs"], "is not a length"),
        (["--rate", "10k", "--max-error=-5cm"], "must be a positive length"),
    ],
)
def test_usage_mistakes_are_refused(tmp_path, text, capsys, options, message):
    source = tmp_path / "scene.wrl"
    source.write_text(text)
    try:
        code = main(["split", str(source), "-o", str(tmp_path / "o"), *options])
    except SystemExit as exit_:  # argparse's own refusals
        code = int(str(exit_.code))
    assert code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_the_library_refuses_a_guard_asked_for_in_paper_mode(text):
    paper = RateOptions((10000.0,), method="paper")
    for asked in (replace(paper, guard_required=True), replace(paper, guard="a_hanim_humanoid")):
        with pytest.raises(GuardError, match="for --method rd"):
            split_scene(parse(text), rates=asked)
    plain = split_scene(parse(text), rates=replace(paper, max_error=None))
    assert pack(split_scene(parse(text), rates=paper).stream) == pack(plain.stream)


def test_a_scene_without_humanoids_is_refused(tmp_path, capsys):
    source = tmp_path / "ball.wrl"
    source.write_text(
        "#VRML V2.0 utf8\nDEF B Transform {}\nDEF T TimeSensor { loop TRUE }\n"
        "DEF P PositionInterpolator { key [0 1] keyValue [0 0 0, 1 0 0] }\n"
        "ROUTE T.fraction_changed TO P.set_fraction\nROUTE P.value_changed TO B.translation\n"
    )
    args = ["split", str(source), "-o", str(tmp_path / "o"), "--rate", "10k"]
    assert main([*args, "--max-error", "5cm"]) == 2
    assert "has no animated H-Anim Joints to guard" in capsys.readouterr().err
    assert main(args) == 0  # the default guards what there is
    plain = split_scene(parse(source.read_text()), rates=RateOptions((10000.0,), max_error=None))
    assert (tmp_path / "o" / "ball.vas").read_bytes() == pack(plain.stream)


# A Joint PROTO without translation: H-Anim by interface, but no place for forward kinematics
ODD_JOINT = """#VRML V2.0 utf8
PROTO Joint [ exposedField MFNode children [] exposedField SFRotation rotation 0 0 1 0
  exposedField MFFloat llimit [] exposedField SFString name "" ] { Group { children IS children } }
PROTO Humanoid [ exposedField MFNode humanoidBody [] exposedField MFNode joints []
  exposedField SFString name "" ] { Group { children IS humanoidBody } }
DEF H Humanoid { name "odd" humanoidBody [ DEF R Joint { name "HumanoidRoot" } ] joints [ USE R ] }
DEF T TimeSensor { loop TRUE cycleInterval 2 }
DEF O OrientationInterpolator { key [0 0.5 1] keyValue [0 1 0 0, 0 1 0 1, 0 1 0 0] }
ROUTE T.fraction_changed TO O.set_fraction
ROUTE O.value_changed TO R.set_rotation
"""


def test_a_humanoid_whose_joints_fk_cannot_place_is_refused(tmp_path, capsys):
    source = tmp_path / "odd.wrl"
    source.write_text(ODD_JOINT)
    args = ["split", str(source), "-o", str(tmp_path / "o"), "--rate", "10k"]
    assert main([*args, "--max-error", "5cm"]) == 2
    assert "H has no Joint that FK can place" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    assert main(args) == 0  # the default's guard has nothing to hold: it splits


@pytest.mark.parametrize(
    ("given", "metres"), [("5cm", 0.05), ("50mm", 0.05), ("0.05m", 0.05), ("0.05", 0.05)]
)
def test_lengths_read_in_metres(given, metres):
    assert length(given) == pytest.approx(metres)


def test_a_bad_length_is_an_argument_error():
    with pytest.raises(argparse.ArgumentTypeError):
        length("cm")


def test_each_check_finds_what_a_check_from_scratch_finds(text, monkeypatch):
    """Checks keep the packets read back and the poses of earlier rounds, and look only
    where the changed channels of new packets reach (through the packets that lack them:
    at 10 kbit/s some of the Humanoid's channels are dropped in some packets); each must
    find the same errors as one that kept nothing."""
    original = guard._PacketErrors.worst
    rounds = []

    def compared(self, culled, level):
        found = original(self, culled, level)
        kept, self.read, self.checked = (self.read, self.checked), {}, {}
        error = kept[1][level].error
        np.testing.assert_array_equal(original(self, culled, level), found)
        np.testing.assert_array_equal(self.checked[level].error, error)
        self.read, self.checked = kept
        rounds.append(len(self.over_limit(found)))
        mine = [p for p in culled if p.level == level]
        present = [{f.channel for f in p.frames} & self.target.channels for p in mine]
        holds.append(min(map(len, present)) < len(set().union(*present)))
        return found

    holds: list[bool] = []
    monkeypatch.setattr(guard._PacketErrors, "worst", compared)
    split_scene(parse(text), rates=RateOptions((10000.0, 14000.0), max_error=0.03))
    assert len(rounds) >= 4 and rounds[0] > 0  # rounds after the first ran from the caches
    assert any(holds)  # some packet lacks some of the Humanoid's channels


@pytest.mark.parametrize(
    ("coding", "rates"), [("quantized", (10000.0, 18000.0)), ("float64", (150000.0, 300000.0))]
)
def test_the_guard_reads_the_humanoids_blocks_as_the_file_decodes_them(
    text, monkeypatch, coding, rates
):
    """The guard writes and reads back only the guarded Humanoid's blocks, and only their
    bodies (float64 frames not at all): each must be what the whole stream, written to a
    file and read, decodes them to."""
    original = guard._PacketErrors.worst
    checked = []

    def compared(self, culled, level):
        found = original(self, culled, level)
        mine = self.target.channels
        whole = replace(self.stream, packets=list(culled), levels=self.levels)
        read = unpack_lenient(pack(whole), level=level).stream.packets
        alone = self._as_read([p for p in culled if p.level == level]).packets
        assert len(read) == len(alone) == SECONDS
        for w, a in zip(read, alone, strict=True):
            assert isinstance(w, DataPacket) and isinstance(a, DataPacket)
            own = [f for f in w.frames if f.channel in mine]
            assert [f.channel for f in own] == [f.channel for f in a.frames] != []
            for x, y in zip(own, a.frames, strict=True):
                np.testing.assert_array_equal(x.keys, y.keys)
                np.testing.assert_array_equal(x.cycles, y.cycles)
                np.testing.assert_array_equal(x.values, y.values)
        checked.append(level)
        return found

    monkeypatch.setattr(guard._PacketErrors, "worst", compared)
    split_scene(parse(text), rates=RateOptions(rates, coding=coding, max_error=0.02))
    assert set(checked) == {0, 1}


def clocked(text: str, clock: str) -> str:
    """The scene with the guarded Humanoid's clock as made (the stream's length, looping),
    or of 2 s, looping or running once."""
    made = f"DEF a_anim_clock TimeSensor {{\n  cycleInterval {SECONDS}\n  loop TRUE"
    assert made in text
    if clock == "as made":
        return text
    loop = "TRUE" if clock == "2 s, looping" else "FALSE"
    return text.replace(made, f"DEF a_anim_clock TimeSensor {{\n  cycleInterval 2\n  loop {loop}")


@pytest.mark.parametrize("clock", ["as made", "2 s, looping", "2 s, once"])
def test_a_check_after_any_change_finds_what_a_check_from_scratch_finds(text, clock):
    """Changes to the packets (the Humanoid's blocks dropped from some packets, then from
    another and new values in a third; then rounds of random changes: a block dropped, cut
    to its edge frames, given back or given other values, in one to three packets, next
    to each other or not): each check, which
    poses again only where it finds the changes reach, must find what a check that kept
    nothing finds, also where the guarded Humanoid's cycle is shorter than the stream (a
    loop shows its first cycle's frames again, a clock that ran once holds its last
    value to the end)."""
    check, original, target = checks_against_fresh(clocked(text, clock))
    mine = sorted(target.channels)
    # the Humanoid's blocks in packets 0, 1 and 3 alone; then in 0 and 1, 0's values new
    alone = [without(p, target.channels) if i in (2, 4, 5) else p for i, p in enumerate(original)]
    check(alone)
    again = [without(alone[3], target.channels) if i == 3 else p for i, p in enumerate(alone)]
    again[0] = revalued(again[0], original[1])
    check(again)
    packets = list(original)
    rng = np.random.default_rng(5)
    for _ in range(20):
        packets = list(packets)
        for i in rng.choice(len(packets), size=rng.integers(1, 4), replace=False):
            packets[i] = changed(packets[i], original, i, int(rng.choice(mine)), rng)
        check(packets)


def checks_against_fresh(text: str) -> tuple[Callable, list[DataPacket], guard.Guarded]:
    """A check of level 0 of the scene's stream at 10 kbit/s that keeps what it can from
    one call to the next, each call compared with a check from scratch; the level's
    packets; the guarded Humanoid."""
    options = RateOptions((10000.0,))
    scene = parse(text)
    channels = extract(scene).channels
    stream = split_scene(parse(text), rates=options).stream
    bounds = np.array([p.time for p in stream.packets] + [stream.duration])
    ranks = scene_priorities(scene, channels, bounds, (), None)
    target = guard.guarded_humanoid(scene, channels, ranks, None)
    kept = guard._PacketErrors(scene, channels, stream, target, options)

    def check(packets: list[DataPacket]) -> None:
        found = kept.worst(packets, 0)
        fresh = guard._PacketErrors(scene, channels, stream, target, options)
        np.testing.assert_array_equal(fresh.worst(packets, 0), found)
        np.testing.assert_array_equal(kept.checked[0].error, fresh.checked[0].error)

    return check, [p for p in stream.packets if isinstance(p, DataPacket)], target


def test_a_change_to_a_fields_second_interpolator_is_checked_as_from_scratch(text):
    """Two Interpolators drive one Joint's rotation, and the first in the channel table
    wins it: a check after a change to the second one's blocks alone must still pose
    the Joint by the first."""
    route = "ROUTE a_anim_clock.fraction_changed TO a_anim_HumanoidRoot_translation.set_fraction\n"
    assert route in text
    second = "ROUTE a_anim_l_knee_rotation.value_changed TO a_hanim_l_hip.set_rotation\n"
    check, original, target = checks_against_fresh(text.replace(route, route + second))
    (number,) = [
        c.number
        for c in extract(parse(text.replace(route, route + second))).channels
        if c.object == "a_hanim_l_hip" and c.interpolator == "a_anim_l_knee_rotation"
    ]
    assert number in target.channels
    check(original)
    rng = np.random.default_rng(1)
    packets = list(original)
    for i in (1, 3, 4):
        packets[i] = changed(packets[i], original, i, number, rng)
        check(list(packets))


def without(packet: DataPacket, channels: frozenset[int]) -> DataPacket:
    """``packet`` without the blocks of ``channels``."""
    return replace(packet, frames=[f for f in packet.frames if f.channel not in channels])


def revalued(packet: DataPacket, other: DataPacket) -> DataPacket:
    """``packet`` with each block's values those of ``other``'s block of its channel."""
    theirs = {f.channel: f for f in other.frames}
    return replace(
        packet,
        frames=[
            replace(f, values=np.resize(theirs[f.channel].values, f.values.shape))
            if f.channel in theirs
            else f
            for f in packet.frames
        ],
    )


def changed(
    packet: DataPacket, original: list[DataPacket], at: int, channel: int, rng
) -> DataPacket:
    """``packet`` (at ``at``) with the block of ``channel`` dropped, cut to its edge frames,
    given back as ``original`` has it, or given the values of another packet's block of
    the channel (a round that changes what a block sends, as a new quantizer can)."""
    blocks = {f.channel: f for f in packet.frames}
    first = {f.channel: f for f in original[at].frames}.get(channel)
    how = rng.integers(4)
    if how == 0 or first is None:
        blocks.pop(channel, None)
    elif how == 1:
        blocks[channel] = culled_frames(first, [0, len(first.keys) - 1])
    elif how == 2:
        blocks[channel] = first
    else:
        other = {f.channel: f for f in original[rng.integers(len(original))].frames}
        if channel in other:
            values = np.resize(other[channel].values, first.values.shape)
            blocks[channel] = replace(first, values=values)
    frames = [blocks[c] for c in sorted(blocks)]
    return DataPacket(packet.time, packet.duration, frames, packet.level)

"""Quantized packet bodies: the size culling counts is what is written, a kept subset never
costs more, and the frames decode back within the quantizers' bounds."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vrmltools.anim.channels import Channel, Timing
from vrmltools.anim.interpolate import rotations_to_quaternions
from vrmltools.shcm.adapters import quaternions
from vrmltools.shcm.bits import BitReader, BitWriter
from vrmltools.shcm.quantize import smallest_three_bound
from vrmltools.stream.packets import QUANTIZED, Frames, Level
from vrmltools.stream.qcode import PacketTime, body_bits_bound
from vrmltools.stream.qread import (
    FieldReader,
    _read_runs,
    _Runs,
    body_frames,
    decode_body,
    read_body,
)
from vrmltools.stream.qrot import packet_rotations, rotation_shifts
from vrmltools.stream.qwrite import _packed, body_fields, encode_body, plan_block

LEVEL = Level(0, "shcm", 10000.0, QUANTIZED, 12, 16, 30.0)
KIND = {1: ("ScalarInterpolator", "scalar"), 3: ("PositionInterpolator", "position")}


def row(number: int, width: int, interval: float, loop: bool) -> Channel:
    kind, type_ = KIND.get(width, ("OrientationInterpolator", "rotation"))
    return Channel(
        number, type_, kind, f"T{number}", "", "f", "I", "C",
        Timing(interval, loop), np.zeros(0), np.zeros((0, width)),
    )  # fmt: skip


@st.composite
def blocks(draw: st.DrawFn, start: float | None = None) -> tuple[Channel, Frames, float]:
    """One channel's frames in a 1 s packet at 30 frames/s (on the grid or not)."""
    width = draw(st.sampled_from([1, 3, 4]))
    interval = draw(st.sampled_from([1.0, 2.0, 10.0]))
    start = float(draw(st.integers(0, 5))) if start is None else start
    n = draw(st.integers(1, 31))
    on_grid = draw(st.booleans())
    frames = np.sort(draw(st.lists(st.integers(0, 30), min_size=n, max_size=n, unique=True)))
    if n >= 2 and draw(st.booleans()):  # edge frames on the packet's ends: a spanning block
        frames[0], frames[-1] = 0, 30
        frames = np.unique(frames)
        n = len(frames)
    times = start + frames / 30.0
    if not on_grid:
        times = times + draw(st.floats(1e-4, 1e-2))
    channel = row(7, width, interval, True)
    cycles = np.floor(times / interval + 1e-12)
    keys = np.clip(times / interval - cycles, 0, 1)
    values = np.array(
        draw(st.lists(st.floats(-5, 5), min_size=n * width, max_size=n * width))
    ).reshape(n, width)
    if width == 4:
        values[:, :3] += [0.0, 0.0, 1.0]
        norm = np.linalg.norm(values[:, :3], axis=1, keepdims=True)
        values[:, :3] = np.where(norm > 1e-6, values[:, :3] / np.maximum(norm, 1e-6), [0, 0, 1])
    if width == 4 and draw(st.booleans()):  # a slow turn: often sent as turns
        values[:, 3] = values[0, 3] + np.linspace(0, draw(st.floats(0.001, 0.2)), n)
        values[:, :3] = values[0, :3]
    if draw(st.booleans()):
        values[:] = values[0]  # a constant channel
    quantum = None  # the level's own quantizer, or one chosen per block as culling does
    if draw(st.booleans()):
        quantum = draw(st.integers(4, 16) if width == 4 else st.integers(-30, 2))
    return channel, Frames(7, cycles.astype(np.uint32), keys, values, 3, quantum), start


def block_bits(frames: Frames, channel: Channel, at: PacketTime) -> int:
    """The bits the writer takes for one block (the body less its presence bit)."""
    _, widths = body_fields([frames], {channel.number: channel}, LEVEL, at)
    return int(widths.sum()) - 1


@settings(max_examples=150, deadline=None)
@given(blocks(), st.data())
def test_written_bits_of_any_kept_subset_never_exceed_the_planned_bits(case, data):
    channel, frames, start = case
    at = PacketTime(start, 1.0)
    plan = plan_block(frames, channel, LEVEL, start, 1.0)
    n = len(frames.keys)
    inner = data.draw(st.lists(st.integers(1, max(1, n - 2)), unique=True)) if n > 2 else []
    kept = sorted({0, n - 1, *[i for i in inner if 0 < i < n - 1]})
    # culling hands the writer the quantizer the plan settled on (a vector step may widen)
    sub = Frames(7, frames.cycles[kept], frames.keys[kept], frames.values[kept], 3, plan.quantum)
    assert block_bits(frames, channel, at) == plan.bits(
        n
    )  # exact for the frames it was planned from
    assert block_bits(sub, channel, at) <= plan.bits(len(kept))
    body = encode_body([sub], {7: channel}, LEVEL, at)
    assert len(body) * 8 <= body_bits_bound(1) + plan.bits(len(kept))


@settings(max_examples=150, deadline=None)
@given(blocks())
def test_frames_decode_within_the_quantizer_bounds(case):
    channel, frames, start = case
    at = PacketTime(start, 1.0)
    body = encode_body([frames], {7: channel}, LEVEL, at)
    (back,), bits = decode_body(body, {7: channel}, LEVEL, at)
    assert math.ceil(bits / 8) == len(body)
    constant = bool(np.all(frames.values == frames.values[:1]))
    collapsed = not constant and bool(np.all(back.values == back.values[:1]))
    if not channel.is_rotation and not collapsed:  # on the grid: they re-pack exactly
        assert encode_body([back], {7: channel}, LEVEL, at) == body
    take = [0, len(frames.keys) - 1][: min(2, len(frames.keys))] if constant else slice(None)
    want_t = (frames.cycles[take] + frames.keys[take]) * channel.timing.cycle_interval
    got_t = (back.cycles + back.keys) * channel.timing.cycle_interval
    assert np.allclose(got_t, want_t, atol=1e-3 / 30 + 1e-9, rtol=0)  # on the key grid
    want = frames.values[take]
    if channel.is_rotation:
        qa, qb = rotations_to_quaternions(want), rotations_to_quaternions(back.values)
        angle = 2 * np.arccos(np.clip(np.abs(np.sum(qa * qb, axis=1)), 0, 1))
        bits = frames.quantum if frames.quantum is not None else LEVEL.rotation_bits
        assert back.quantum == bits
        assert np.all(angle <= smallest_three_bound(bits) + 1e-9)
    else:
        wanted = frames.quantum if frames.quantum is not None else -LEVEL.vector_bits
        assert back.quantum is not None and back.quantum >= wanted
        assert np.all(np.abs(back.values - want) <= 2.0**back.quantum / 2)  # half a step


@pytest.mark.parametrize(
    ("values", "quantum"),
    [
        ([0.0, 0.0, 0.0, 3.0, -4.999999999999999], -27),  # the spread rounds up to 2^3
        ([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 4.999999999999999, -3.0], -27),
        ([4.0 - 2.0**-51, 4.0 - 2.0**-30], -60),  # a code rounds up to 2^52 itself
    ],
)
def test_a_code_rounded_onto_a_power_of_two_still_re_packs_to_the_same_bytes(values, quantum):
    """The writer picks the step from the values, and then rounds them: a carry onto the
    next power of two made the decoded values ask for a coarser step than was sent (found
    by this file's property on a CI run)."""
    channel, at = row(7, 1, 1.0, True), PacketTime(0.0, 1.0)
    n = len(values)
    keys = np.arange(n) / 30.0 + 0.0078125  # off the grid: keys sent as doubles
    frames = Frames(7, np.zeros(n, np.uint32), keys, np.array(values).reshape(n, 1), 3, quantum)
    body = encode_body([frames], {7: channel}, LEVEL, at)
    (back,), _ = decode_body(body, {7: channel}, LEVEL, at)
    assert encode_body([back], {7: channel}, LEVEL, at) == body
    assert np.all(np.abs(back.values - frames.values) <= 2.0**back.quantum / 2)


@pytest.mark.parametrize("interval", [0.233333333, 3.533333333, 21.833333333, 0.233333334])
def test_a_cycle_just_off_a_whole_number_of_grid_frames_still_ends_at_key_1(interval):
    """``bvh`` rounds a clip's cycleInterval to 9 decimals: 3.533333333 s is 105.99999999
    grid frames at 30 frames/s, and its last key, on grid frame 106, read back as
    1.0000000014, past the end of the cycle (found by a sweep over the CMU clips: ``diff``
    then refused every rebuilt Interpolator)."""
    channel, at = row(7, 3, interval, True), PacketTime(0.0, interval)
    n = round(interval * 30) + 1
    keys = np.linspace(0.0, 1.0, n)
    values = np.linspace([0, 0, 0], [1, 2, 3], n)
    frames = Frames(7, np.zeros(n, np.uint32), keys, values, 3, None)
    (back,), _ = decode_body(
        encode_body([frames], {7: channel}, LEVEL, at), {7: channel}, LEVEL, at
    )
    assert back.keys[-1] == 1.0 and np.all((back.keys >= 0) & (back.keys <= 1))
    assert np.allclose(back.keys, keys, atol=1e-3 / (30 * interval), rtol=0)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(1, 64), st.lists(st.integers(0, 2**64 - 1), min_size=1, max_size=40))
    )
)
def test_the_fast_field_reader_agrees_with_the_core_bit_fields(fields):
    out = BitWriter()
    for width, items in fields:
        out.write(np.array([v % (1 << width) for v in items], dtype=np.uint64), width)
    data = out.to_bytes()
    mine, core, one_by_one = FieldReader(data), BitReader(data), FieldReader(data)
    for width, items in fields:
        assert np.array_equal(mine.read(len(items), width), core.read(len(items), width))
        assert mine.position == core.position
        # a field at a time: up to 8 bits by table lookup, wider ones by int(); a
        # zero-width field (a count or base sent in no bits) reads as 0 and moves nothing
        assert [one_by_one.take(width) for _ in items] == [v % (1 << width) for v in items]
        at = one_by_one.position
        assert one_by_one.take(0) == 0 and one_by_one.position == at


@settings(max_examples=100, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(0, 2),  # the kind the run is noted under
            st.integers(0, 64),  # its width (0: nothing written, read as zeros)
            st.lists(st.integers(0, 2**64 - 1), max_size=12),
        )
    )
)
def test_runs_noted_under_several_kinds_read_back_kind_by_kind_in_order(runs):
    """The reader's one gather: each kind gets its runs' fields, in the order noted,
    whatever the runs' widths and how they interleave in the body."""
    out = BitWriter()
    for _, width, items in runs:
        if width and items:
            out.write(np.array([v % (1 << width) for v in items], dtype=np.uint64), width)
    out.write(1, 1)  # a field after the last run: runs need not reach the end
    src, kinds = FieldReader(out.to_bytes()), [_Runs(), _Runs(), _Runs()]
    for kind, width, items in runs:
        kinds[kind].step_over(src, len(items), width)
    assert src.take(1) == 1
    for kind, got in enumerate(_read_runs(src.data, [kinds])):
        want = [v % (1 << w) if w else 0 for k, w, items in runs if k == kind for v in items]
        assert got.dtype == np.uint64 and got.tolist() == want


def test_a_hostile_frame_count_is_refused_before_anything_is_allocated():
    out = BitWriter()
    out.write(1, 1)  # channel 7 present
    out.write(0, 1)  # not spanning the packet
    out.write(31, 5)
    out.write((1 << 31) - 1, 31)  # two billion frames
    out.write(1, 1)  # constant
    out.write(1, 1)  # implied
    out.write(0, 5)  # zero bits per key offset
    with pytest.raises(ValueError, match="does not fit the packet"):
        decode_body(out.to_bytes(), {7: row(7, 3, 1.0, True)}, LEVEL, PacketTime(0.0, 1.0))


@settings(max_examples=100, deadline=None)
@given(
    st.integers(2, 31),
    st.floats(0.01, 0.5),
    st.integers(4, 16),
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
)
def test_a_slow_turn_is_sent_as_turns_from_its_first_frame_within_the_bound(n, turn, bits, axis):
    """A joint that turns little in a packet (often sent as turns from the decoded first
    frame) decodes within the absolute error bound."""
    channel = row(7, 4, 10.0, True)
    direction = np.array(axis) + np.array([0.0, 0.0, 1.5])
    angles = 0.3 + turn * np.linspace(0, 1, n) ** 2
    values = np.column_stack([np.tile(direction, (n, 1)), angles])
    keys = np.arange(n) / 300.0  # frames 0 .. n-1 of a 10 s cycle at 30 frames/s
    frames = Frames(7, np.zeros(n, dtype=np.uint32), keys, values, 3, bits)
    at = PacketTime(0.0, 1.0)
    (back,), _ = decode_body(
        encode_body([frames], {7: channel}, LEVEL, at), {7: channel}, LEVEL, at
    )
    qa, qb = rotations_to_quaternions(values), rotations_to_quaternions(back.values)
    angle = 2 * np.arccos(np.clip(np.abs(np.sum(qa * qb, axis=1)), 0, 1))
    assert np.all(angle <= smallest_three_bound(bits) + 1e-9)


def test_turns_are_chosen_when_a_joint_barely_moves():
    channel = row(7, 4, 10.0, True)
    n = 20
    values = np.column_stack([np.tile([0.0, 1.0, 0.0], (n, 1)), np.linspace(0.5, 0.55, n)])
    frames = Frames(7, np.zeros(n, dtype=np.uint32), np.arange(n) / 300.0, values, 3, 9)
    plan = plan_block(frames, channel, LEVEL, 0.0, 1.0)
    assert plan.shift is not None
    assert plan.shift >= 4  # a 3° turn: at least 4 bits saved a component


@st.composite
def packets(draw: st.DrawFn) -> tuple[float, list[tuple[Channel, Frames, float]]]:
    start = float(draw(st.integers(0, 5)))
    return start, draw(st.lists(blocks(start=start), min_size=2, max_size=6))


@settings(max_examples=100, deadline=None)
@given(packets())
def test_a_packet_of_many_blocks_decodes_each_as_it_would_alone(case):
    """The reader makes a packet's arrays together: no block's frames leak into another's."""
    start, cases = case
    at = PacketTime(start, 1.0)
    rows = {n: replace(channel, number=n) for n, (channel, _, _) in enumerate(cases)}
    frames = [replace(block, channel=n) for n, (_, block, _) in enumerate(cases)]
    together, _ = decode_body(encode_body(frames, rows, LEVEL, at), rows, LEVEL, at)
    assert [f.channel for f in together] == list(rows)
    for block, back in zip(frames, together, strict=True):
        alone = {block.channel: rows[block.channel]}
        (single,), _ = decode_body(encode_body([block], alone, LEVEL, at), alone, LEVEL, at)
        for field in ("cycles", "keys", "values"):
            assert np.array_equal(getattr(back, field), getattr(single, field))
        assert (back.edges, back.quantum) == (single.edges, single.quantum)


@settings(max_examples=50, deadline=None)
@given(st.lists(packets(), min_size=2, max_size=4))
def test_bodies_decoded_together_decode_each_as_it_would_alone(cases):
    """A level's bodies are decoded together: no packet's frames leak into another's,
    whatever their start times (and so their spanning blocks and cycles)."""
    bodies, alone = [], []
    for start, blocks in cases:
        at = PacketTime(start, 1.0)
        rows = {n: replace(channel, number=n) for n, (channel, _, _) in enumerate(blocks)}
        frames = [replace(block, channel=n) for n, (_, block, _) in enumerate(blocks)]
        data = encode_body(frames, rows, LEVEL, at)
        bodies.append(read_body(data, rows, LEVEL, at))
        alone.append(decode_body(data, rows, LEVEL, at)[0])
    for together, single in zip(body_frames(bodies), alone, strict=True):
        assert [f.channel for f in together] == [f.channel for f in single]
        for back, want in zip(together, single, strict=True):
            for name in ("cycles", "keys", "values"):
                assert np.array_equal(getattr(back, name), getattr(want, name))
            assert (back.edges, back.quantum) == (want.edges, want.quantum)


@settings(max_examples=200, deadline=None)
@given(packets(), st.data())
def test_a_damaged_body_decodes_or_is_refused_with_a_value_error(case, data):
    """Hostile bodies (a CRC only proves the bytes arrived as sent): frames, or a
    ValueError that the stream reader reports as a located fault."""
    start, cases = case
    at = PacketTime(start, 1.0)
    rows = {n: replace(channel, number=n) for n, (channel, _, _) in enumerate(cases)}
    frames = [replace(block, channel=n) for n, (_, block, _) in enumerate(cases)]
    body = bytearray(encode_body(frames, rows, LEVEL, at))
    for _ in range(data.draw(st.integers(1, 3))):
        body[data.draw(st.integers(0, len(body) - 1))] = data.draw(st.integers(0, 255))
    body = body[: data.draw(st.integers(0, len(body)))]
    try:
        layout = read_body(bytes(body), rows, LEVEL, at)
    except (ValueError, IndexError):
        return
    # what the first pass accepts the second decodes: a level's bodies are decoded
    # together, so one body's fault found there would cost its neighbours theirs
    (back,), bits = body_frames([layout]), layout.bits
    assert bits <= 8 * len(body)
    assert all(len(f.keys) == len(f.cycles) == len(f.values) >= 1 for f in back)


def test_turns_of_several_blocks_in_one_packet_stay_with_their_blocks():
    n, at = 10, PacketTime(0.0, 1.0)
    rows = {k: row(k, 4, 1.0, True) for k in (1, 2, 3)}
    rows[2] = row(2, 3, 1.0, True)  # a vector between the rotations
    keys = np.arange(n) / 30.0
    frames = [
        Frames(k, np.zeros(n, dtype=np.uint32), keys, values, 3, None)
        for k, values in (
            (1, np.column_stack([np.tile([0.0, 0.0, 1.0], (n, 1)), np.linspace(0.3, 0.4, n)])),
            (2, np.column_stack([np.linspace(0, 1, n)] * 3)),
            (3, np.column_stack([np.tile([1.0, 0.0, 0.0], (n, 1)), np.linspace(1.0, 1.1, n)])),
        )
    ]
    plans = [plan_block(f, rows[f.channel], LEVEL, 0.0, 1.0) for f in frames]
    assert plans[0].shift is not None and plans[2].shift is not None
    back, _ = decode_body(encode_body(frames, rows, LEVEL, at), rows, LEVEL, at)
    for sent, got in zip(frames, back, strict=True):
        assert np.allclose(got.values, sent.values, atol=2e-3)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.tuples(st.integers(1, 12), st.integers(4, 12), st.floats(0.0, 0.3)), max_size=6),
    st.integers(0, 2**32 - 1),
)
def test_the_shifts_alone_are_the_shifts_of_the_full_coding(blocks, seed):
    """Sizing a plan codes only each block's first row (qrot.rotation_shifts); the
    writer codes every row: both pick the same shift for every block."""
    rng = np.random.default_rng(seed)
    sizes = np.array([n for n, _, _ in blocks], dtype=np.int64)
    bits = np.array([b for _, b, _ in blocks], dtype=np.int64)
    parts = [
        np.column_stack([np.tile(rng.normal(size=3), (n, 1)), 1 + spread * rng.random(n)])
        for n, _, spread in blocks
    ]
    q = quaternions(np.concatenate(parts)) if parts else np.zeros((0, 4))
    assert np.array_equal(rotation_shifts(q, sizes, bits), packet_rotations(q, sizes, bits).shift)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(
        st.lists(st.tuples(st.integers(0, 64), st.integers(0, 2**64 - 1)), max_size=30),
        min_size=1,
        max_size=5,
    )
)
def test_bodies_packed_by_word_are_the_core_bit_fields(bodies):
    """The writer packs every body's fields into 64-bit words at once: each body is what
    the core bit writer makes of its fields alone, padded to a whole byte."""
    fields = [(w, v % (1 << w)) for body in bodies for w, v in body]
    values = np.array([v for _, v in fields], dtype=np.uint64)
    widths = np.array([w for w, _ in fields], dtype=np.int64)
    bounds = np.cumsum([0] + [len(body) for body in bodies])
    for body, packed in zip(bodies, _packed(values, widths, bounds), strict=True):
        core = BitWriter()
        for width, value in body:
            if width:
                core.write(value % (1 << width), width)
        assert packed == core.to_bytes()

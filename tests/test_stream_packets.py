"""packetize and its inverse, as properties: keys come back bit for bit, every packet holds
its edge frames, and a packet alone samples like the whole channel."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from streamcases import SMALL

import vrmltools
from vrmltools.anim.channels import Channel, Timing, extract
from vrmltools.anim.interpolate import cycle_position, sample_channel, sample_keys_many
from vrmltools.stream.packets import (
    LEAD,
    TRAIL,
    Change,
    DescriptionPacket,
    Stream,
    channels_from_packets,
    packetize,
    sample_packet,
    table_row,
)

TEMPLATE = next(c for c in extract(vrmltools.parse(SMALL)).channels if c.interpolator == "Move")
TURN = next(c for c in extract(vrmltools.parse(SMALL)).channels if c.interpolator == "Turn")

fractions = st.lists(st.floats(min_value=0, max_value=1), min_size=1, max_size=8).map(sorted)


@st.composite
def channels(draw) -> Channel:
    keys = np.array(draw(fractions))
    values = np.array(
        draw(
            st.lists(st.tuples(*[st.floats(-100, 100)] * 3), min_size=keys.size, max_size=keys.size)
        )
    )
    timing = Timing(draw(st.floats(min_value=0.1, max_value=4)), draw(st.booleans()))
    return replace(TEMPLATE, keys=keys, values=values, timing=timing)


@settings(max_examples=80, deadline=None)
@given(channels(), st.floats(min_value=0.1, max_value=3), st.floats(min_value=0, max_value=3))
def test_keys_come_back_bit_for_bit(channel, packet, extra):
    duration = channel.timing.cycle_interval + extra
    stream = Stream(
        [table_row(channel)], list(packetize([channel], duration, packet)), duration, packet
    )
    (back,) = channels_from_packets(stream)
    assert back.keys.tobytes() == channel.keys.tobytes()
    assert back.values.tobytes() == channel.values.tobytes()


@settings(max_examples=80, deadline=None)
@given(channels(), st.floats(min_value=0.1, max_value=3), st.floats(min_value=0.1, max_value=6))
def test_each_packet_spans_its_time_with_edge_frames(channel, packet, duration):
    packets = packetize([channel], duration, packet)
    assert packets[0].time == 0 and abs(packets[-1].time + packets[-1].duration - duration) < 1e-9
    rows = {channel.number: channel}
    for p in packets:
        (frames,) = p.frames
        if frames.edges & LEAD:  # the TimeSensor's state at the packet's start
            assert np.allclose(
                [frames.cycles[0], frames.keys[0]], cycle_position(channel, np.array([p.time]))[0]
            )
        assert frames.edges & TRAIL or p is packets[-1]
        times = frames.times(channel.timing.cycle_interval)
        if channel.timing.loop:
            assert np.all(times >= p.time - 1e-9) and np.all(times <= p.time + p.duration + 1e-9)
        t = np.linspace(p.time, p.time + p.duration, 6)[:-1]
        alone = sample_packet(p, rows, t)[channel.number]
        assert np.allclose(alone, sample_channel(channel, t), atol=1e-7)


def _one_by_one(packet, rows, t, side):
    """Each channel of ``packet`` sampled alone: among its frames of each state's cycle,
    a cycle they do not reach held at the nearest end."""
    out = {}
    for f in packet.frames:
        row = rows[f.channel]
        state = cycle_position(row, t, side)
        mine = np.empty((t.size, row.width))
        for cycle in np.unique(state[:, 0]):
            at, inside = state[:, 0] == cycle, f.cycles == cycle
            if inside.any():
                values = f.values[inside][:, None, :]
                found = sample_keys_many(
                    f.keys[inside], values, row.is_rotation, state[at, 1], side
                )
                mine[at] = found[:, 0, :]
            else:
                mine[at] = f.values[0] if cycle < f.cycles[0] else f.values[-1]
        out[f.channel] = mine
    return out


@st.composite
def turns(draw) -> Channel:
    keys = np.array(draw(fractions))
    angles = draw(st.lists(st.floats(-7, 7), min_size=keys.size, max_size=keys.size))
    axes = draw(
        st.lists(
            st.sampled_from([(0, 0, 1), (0, 1, 0), (1, 0.5, 0), (0, 0, 0)]),
            min_size=keys.size,
            max_size=keys.size,
        )
    )
    values = np.array([[*axis, angle] for axis, angle in zip(axes, angles, strict=True)], float)
    timing = Timing(draw(st.floats(min_value=0.1, max_value=4)), draw(st.booleans()))
    return replace(TURN, keys=keys, values=values, timing=timing)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.one_of(channels(), turns()), min_size=1, max_size=5),
    st.floats(min_value=0.1, max_value=1.5),
    st.randoms(use_true_random=False),
    st.sampled_from(["right", "left"]),
)
def test_channels_culled_apart_sample_together_as_each_alone(found, packet, rng, side):
    """A rate level keeps different frames of each channel; sampled together they give each
    channel what it gives alone, bit for bit."""
    found = [replace(c, number=n) for n, c in enumerate(found)]
    rows = {c.number: c for c in found}
    duration = max(c.timing.cycle_interval for c in found) * 1.5
    for p in packetize(found, duration, packet):
        for f in p.frames:  # keep a random subset of each channel's frames, its edges in
            n = len(f.keys)
            kept = sorted({0, n - 1, *rng.sample(range(n), rng.randint(0, n))})
            f.cycles, f.keys, f.values = f.cycles[kept], f.keys[kept], f.values[kept]
        t = np.linspace(p.time, p.time + p.duration, 7)
        together, alone = sample_packet(p, rows, t, side), _one_by_one(p, rows, t, side)
        assert together.keys() == alone.keys()
        assert all(together[n].tobytes() == alone[n].tobytes() for n in alone)


def test_channels_culled_apart_jump_where_each_alone_jumps():
    """At a key written twice (a jump) from either side, beside a channel with other keys."""
    jump = replace(TEMPLATE, keys=np.array([0.0, 0.5, 0.5, 1.0]), timing=Timing(2.0, False))
    jump = replace(jump, values=np.arange(12.0).reshape(4, 3))
    other = replace(jump, number=1, keys=np.array([0.0, 0.25, 1.0]), values=np.ones((3, 3)))
    rows = {0: jump, 1: other}
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0])  # fraction 0.5 at 1 s
    for side in ("right", "left"):
        for p in packetize([jump, other], 2.0, 2.0):
            together, alone = sample_packet(p, rows, t, side), _one_by_one(p, rows, t, side)
            assert all(together[n].tobytes() == alone[n].tobytes() for n in alone)
            assert together[0][2].tolist() == (
                [6.0, 7.0, 8.0] if side == "right" else [3.0, 4.0, 5.0]
            )


def test_a_packet_starting_on_a_cycle_boundary_shows_the_end_of_the_cycle_before():
    """Two keys at fraction 0 (a jump) in a 0.1 s cycle cut into 0.1 s packets: at each
    boundary the sensor shows fraction 1 of the cycle before (ISO/IEC 14772-1 6.50), so a
    packet alone must start with that state, not with the next cycle's first key."""
    channel = replace(
        TEMPLATE,
        keys=np.array([0.0, 0.0]),
        values=np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
        timing=Timing(0.1, True),
    )
    rows = {channel.number: channel}
    for p in packetize([channel], 5.0, 0.1):
        t = np.linspace(p.time, p.time + p.duration, 6)[:-1]
        assert np.array_equal(sample_packet(p, rows, t)[0], sample_channel(channel, t))


def test_a_channel_added_mid_stream_is_rebuilt_from_its_packets():
    first = TEMPLATE
    late = replace(TEMPLATE, number=1, object="Other")
    head = packetize([first], 2.0, 1.0)
    tail = packetize([first, late], 2.0, 1.0)
    packets = [head[0], DescriptionPacket(1.0, [Change("add", table_row(late))]), tail[1]]
    stream = Stream([table_row(first)], packets, 2.0, 1.0)
    back = {c.number: c for c in channels_from_packets(stream)}
    assert set(back) == {0, 1} and back[1].object == "Other"
    assert np.all(back[1].keys >= 0.4)  # only the keys from 1 s on were sent


def test_a_key_a_hair_after_a_cycle_start_stays_in_the_packet_it_starts():
    """Found by the property above: a key at 1.2e-38 after three at 0 has the time of the
    cycle's start, which rounds to a hair before the packet that starts there (6 x 0.15 <
    0.9); slotted by time it went to the packet before, and the jump to 1 was lost."""
    keys = np.array([0.0, 0.0, 0.0, 0.0, 1.17549435e-38])
    values = np.array([[0.0, 0.0, 0.0]] * 4 + [[0.0, 0.0, 1.0]])
    channel = replace(TEMPLATE, keys=keys, values=values, timing=Timing(0.15, True))
    rows = {channel.number: channel}
    for p in packetize([channel], 1.0, 0.1):
        t = np.linspace(p.time, p.time + p.duration, 6)[:-1]
        assert np.allclose(sample_packet(p, rows, t)[channel.number], sample_channel(channel, t))

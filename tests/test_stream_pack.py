"""pack/unpack are mirrors: every stream comes back field for field, bit for bit."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from streamcases import SMALL

import vrmltools
from vrmltools.anim.channels import extract
from vrmltools.stream.pack import pack, unpack
from vrmltools.stream.packets import (
    Change,
    DataPacket,
    DescriptionPacket,
    Level,
    Stream,
    packetize,
    table_row,
)


def small_stream(packet: float = 1.0) -> Stream:
    channels = extract(vrmltools.parse(SMALL)).channels
    return Stream(
        [table_row(c) for c in channels], list(packetize(channels, 2.5, packet)), 2.5, packet
    )


def same_packets(a, b) -> bool:
    if type(a) is not type(b) or a.time != b.time:
        return False
    if isinstance(a, DescriptionPacket):
        return [(c.op, c.channel.number, c.channel.object) for c in a.changes] == [
            (c.op, c.channel.number, c.channel.object) for c in b.changes
        ]
    return (a.level, a.duration, len(a.frames)) == (b.level, b.duration, len(b.frames)) and all(
        (f.channel, f.edges) == (g.channel, g.edges)
        and f.cycles.tobytes() == g.cycles.astype(np.uint32).tobytes()
        and f.keys.tobytes() == g.keys.tobytes()
        and f.values.tobytes() == g.values.tobytes()
        for f, g in zip(a.frames, b.frames, strict=True)
    )


def test_unpack_gives_back_what_pack_was_given():
    stream = small_stream()
    back = unpack(pack(stream))
    assert (back.duration, back.packet_duration, back.levels) == (2.5, 1.0, [Level()])
    assert [
        (c.number, c.type, c.object, c.parent, c.field, c.width, c.timing, c.routes)
        for c in back.channels
    ] == [
        (c.number, c.type, c.object, c.parent, c.field, c.width, c.timing, c.routes)
        for c in stream.channels
    ]
    assert all(same_packets(a, b) for a, b in zip(stream.packets, back.packets, strict=True))


def test_pack_is_a_fixed_point():
    data = pack(small_stream())
    assert pack(unpack(data)) == data


def test_description_packets_and_several_levels_live_side_by_side():
    stream = small_stream()
    extra = table_row(stream.channels[0])
    extra.number, extra.object = 9, "Other"
    stream.packets.insert(1, DescriptionPacket(1.0, [Change("add", extra)]))
    coarse = [DataPacket(p.time, p.duration, p.frames, level=1) for p in stream.data_packets()]
    stream.packets.extend(coarse)
    stream.levels.append(Level(1, "shcm", 4000.0))
    back = unpack(pack(stream))
    assert back.levels == [Level(), Level(1, "shcm", 4000.0)]
    assert len(back.data_packets(0)) == len(back.data_packets(1)) == 3
    assert isinstance(back.packets[1], DescriptionPacket)
    assert back.packets[1].changes[0].channel.object == "Other"


@settings(max_examples=40, deadline=None)
@given(
    values=st.lists(
        st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=2, max_size=12
    ),
    packet=st.sampled_from([0.25, 0.5, 1.0, 3.0]),
)
def test_any_doubles_survive_bit_for_bit(values, packet):
    channels = extract(vrmltools.parse(SMALL)).channels
    dim = next(c for c in channels if c.interpolator == "Dim")
    dim.keys = np.linspace(0.0, 1.0, len(values))
    dim.values = np.array(values, dtype=np.float64)[:, None]
    stream = Stream([table_row(dim)], list(packetize([dim], 0.75, packet)), 0.75, packet)
    back = unpack(pack(stream))
    inner = np.concatenate([f.values[f.keyframes()] for p in back.data_packets() for f in p.frames])
    assert inner.tobytes() == dim.values.tobytes()

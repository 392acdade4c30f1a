"""split --rate: every packet of every level fits its budget in real bytes, culling keeps
edge frames and a subset of the lossless frames, is deterministic, and levels decode alone."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from corpus import animated_files, ids
from vrmltools.anim.channels import extract
from vrmltools.cli import main
from vrmltools.stream.cull import PacketSize, RateError, RateOptions, Reculls, packet_channels
from vrmltools.stream.pack import pack, unpack_lenient
from vrmltools.stream.packets import (
    DataPacket,
    channels_from_packets,
    packetize,
    sample_packet,
    stream_duration,
    table_row,
)
from vrmltools.stream.split import split_scene
from vrmltools.syntax.reader import parse

WORLDS = animated_files()  # every world with a TimeSensor and an Interpolator, any category

HEADER = "#VRML V2.0 utf8\n"
KINDS = {
    "PositionInterpolator": ("Transform", "translation", 3),
    "OrientationInterpolator": ("Transform", "rotation", 4),
    "ScalarInterpolator": ("DirectionalLight", "intensity", 1),
    "ColorInterpolator": ("DirectionalLight", "color", 3),
}


@st.composite
def worlds(draw: st.DrawFn) -> str:
    """A world of 1 to 6 channels, each on its own target and TimeSensor."""
    parts = [HEADER]
    for i in range(draw(st.integers(1, 6))):
        kind = draw(st.sampled_from(sorted(KINDS)))
        node, field, width = KINDS[kind]
        n = draw(st.integers(2, 40))
        keys = np.sort(draw(st.lists(st.floats(0, 1), min_size=n, max_size=n)))
        keys[0], keys[-1] = 0.0, 1.0
        values = np.array(
            draw(st.lists(st.floats(-3, 3), min_size=n * width, max_size=n * width))
        ).reshape(n, width)
        if kind == "ColorInterpolator" or kind == "ScalarInterpolator":
            values = np.abs(values) / 3
        if kind == "OrientationInterpolator":
            values[:, :3] += [0.0, 0.0, 0.5]  # no zero axis
        if i == 0 and (values == values[0]).all():  # one moves: a constant one is not streamed
            values[-1, 0] = 0.75 if values[0, 0] != 0.75 else 0.25
        interval = draw(st.sampled_from([0.5, 1.0, 2.5, 4.0]))
        loop = draw(st.booleans())
        key_text = " ".join(repr(float(k)) for k in keys)
        value_text = ", ".join(" ".join(repr(float(v)) for v in row) for row in values)
        parts.append(
            f"DEF T{i} {node} {{ }}\n"
            f"DEF C{i} TimeSensor {{ cycleInterval {interval} loop {'TRUE' if loop else 'FALSE'} }}\n"
            f"DEF I{i} {kind} {{ key [ {key_text} ] keyValue [ {value_text} ] }}\n"
            f"ROUTE C{i}.fraction_changed TO I{i}.set_fraction\n"
            f"ROUTE I{i}.value_changed TO T{i}.set_{field}\n"
        )
    return "".join(parts)


def level_sizes(data: bytes) -> dict[tuple[int, float], int]:
    """(level, time) -> the data packet's size in bytes, header and CRC included."""
    read = unpack_lenient(data)
    assert read.errors == []
    return {
        (p.level, p.time): size
        for (_, _, size), p in zip(read.places, read.stream.packets, strict=True)
        if isinstance(p, DataPacket)
    }


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    worlds(),
    st.lists(st.integers(1200, 40000), min_size=1, max_size=3),
    st.sampled_from([0.5, 1.0, 2.0]),
    st.sampled_from(["rd", "paper"]),
    st.sampled_from(["quantized", "float64"]),
    st.booleans(),
)
def test_every_packet_of_every_level_fits_its_budget_in_real_bytes(
    text, rates, packet, method, coding, dynamic
):
    options = RateOptions(
        tuple(float(r) for r in rates), method=method, coding=coding, dynamic=dynamic
    )
    try:
        result = split_scene(parse(text), packet=packet, rates=options)
    except RateError:
        return  # a rate below an empty packet's framing is refused, never exceeded
    data = pack(result.stream)
    sizes = level_sizes(data)
    # every level has its packets, unless every Interpolator is constant and stays
    assert {k for k, _ in sizes} == (set(range(len(rates))) if result.stream.channels else set())
    for (level, _time), size in sizes.items():
        duration = next(
            p.duration
            for p in result.stream.data_packets(level)
            if p.time == _time  # the last packet may be shorter
        )
        assert size * 8 <= rates[level] * duration + 1e-6


@settings(max_examples=25, deadline=None)
@given(worlds(), st.integers(2000, 20000), st.sampled_from(["rd", "paper"]))
def test_levels_keep_edge_frames_and_a_subset_of_the_lossless_frames(text, rate, method):
    lossless = split_scene(parse(text)).stream
    culled = split_scene(parse(text), rates=RateOptions((float(rate),), method=method)).stream
    for full, cut in zip(lossless.data_packets(0), culled.data_packets(0), strict=True):
        assert (full.time, full.duration) == (cut.time, cut.duration)
        frames = {f.channel: f for f in full.frames}
        for f in cut.frames:
            whole = frames[f.channel]
            pairs = set(zip(whole.cycles.tolist(), whole.keys.tolist(), strict=True))
            assert set(zip(f.cycles.tolist(), f.keys.tolist(), strict=True)) <= pairs
            assert (f.keys[0], f.keys[-1]) == (whole.keys[0], whole.keys[-1])
            assert (f.cycles[0], f.cycles[-1]) == (whole.cycles[0], whole.cycles[-1])


def test_culling_is_deterministic():
    options = RateOptions((6000.0, 3000.0))
    first = pack(split_scene(parse(SMALL_WORLD), rates=options).stream)
    assert all(
        pack(split_scene(parse(SMALL_WORLD), rates=options).stream) == first for _ in range(2)
    )


SMALL_WORLD = (
    HEADER
    + """
DEF A Transform { }
DEF L DirectionalLight { }
DEF C TimeSensor { cycleInterval 4 loop TRUE }
DEF P PositionInterpolator { key [ 0 0.1 0.2 0.3 0.4 0.5 0.6 0.7 0.8 0.9 1 ]
  keyValue [ 0 0 0, 1 0 0, 2 1 0, 3 1 0, 2 2 1, 1 2 1, 0 1 0, 1 1 1, 2 0 1, 1 0 0, 0 0 0 ] }
DEF R OrientationInterpolator { key [ 0 0.25 0.5 0.75 1 ]
  keyValue [ 0 1 0 0, 0 1 0 1, 0 1 0 2, 1 0 0 1, 0 1 0 0 ] }
DEF S ScalarInterpolator { key [ 0 0.5 1 ] keyValue [ 0 1 0 ] }
ROUTE C.fraction_changed TO P.set_fraction
ROUTE P.value_changed TO A.set_translation
ROUTE C.fraction_changed TO R.set_fraction
ROUTE R.value_changed TO A.set_rotation
ROUTE C.fraction_changed TO S.set_fraction
ROUTE S.value_changed TO L.set_intensity
"""
)


ONCE_BLINKING = (  # its channel's drop goes before its own greedy's second removal
    HEADER + "DEF T0 DirectionalLight { }\n"
    "DEF C0 TimeSensor { cycleInterval 0.5 loop FALSE }\n"
    "DEF I0 ColorInterpolator { key [ 0 0 0 0 0 0 1 ] keyValue [ 0 0 0, 0 0 0.33, 0 0 0, "
    "0 0 0.33, 0 0 0, 0 0 0.33, 0 0 0 ] }\n"
    "ROUTE C0.fraction_changed TO I0.set_fraction\nROUTE I0.value_changed TO T0.set_color\n"
)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(worlds(), st.lists(st.floats(0.1, 10.0), min_size=6, max_size=6))
@example(ONCE_BLINKING, [1.0] * 6)
def test_culling_again_under_other_weights_is_a_fresh_cull(text, scales):
    """The guard's rounds cull packets again under other weights, keeping each packet's
    size model, greedies and refitted blocks from its cull before, some channels dropped
    only as a last resort: what they give must be what a cull that kept nothing gives,
    and it must not fail where a channel's drop goes before its greedy's next removal."""
    channels = extract(parse(text)).channels
    packets = packetize(channels, stream_duration(channels), 1.0)
    rows = {c.number: table_row(c) for c in channels}
    options = RateOptions((3000.0, 6000.0))
    levels = options.levels()
    which = range(len(packets))

    def other(i: int) -> dict[int, float]:
        return {c.number: scales[c.number % 6] for c in channels}

    def first(i: int) -> dict[int, float]:
        return {c.number: 1.0 for c in channels}

    kept = Reculls(packets, rows, levels[0], None, options)
    try:
        kept.cull(which, first, levels)
    except RateError:
        return  # not even the edge frames fit: nothing to cull again

    def sent(i: int) -> set[int]:  # channels dropped only as a last resort, as the guard's
        return {c.number for c in channels[::2]}

    again = kept.cull(which, other, levels[1:], sent)
    fresh = Reculls(packets, rows, levels[0], None, options)
    fresh_cull = fresh.cull(which, other, levels[1:], sent)
    assert len(again) == len(fresh_cull) == len(packets)
    for a, b, whole in zip(again, fresh_cull, packets, strict=True):
        full = {f.channel: f for f in whole.frames}
        for f in a.frames:  # each block sent keeps its edge frames
            assert f.keys[0] == full[f.channel].keys[0] and f.keys[-1] == full[f.channel].keys[-1]
        assert (a.time, a.level, [f.channel for f in a.frames]) == (
            b.time,
            b.level,
            [f.channel for f in b.frames],
        )
        for f, g in zip(a.frames, b.frames, strict=True):
            assert f.quantum == g.quantum
            for x, y in ((f.cycles, g.cycles), (f.keys, g.keys), (f.values, g.values)):
                np.testing.assert_array_equal(x, y)


def test_each_level_decodes_alone_and_loses_more_as_the_rate_falls():
    options = RateOptions((40000.0, 500.0, 450.0), early_drops=False)
    result = split_scene(parse(SMALL_WORLD), rates=options)
    full = {c.number: c for c in channels_from_packets(split_scene(parse(SMALL_WORLD)).stream)}
    data = pack(result.stream)
    grid = np.linspace(0, 1, 201)
    errors = []
    for level in range(3):
        alone = unpack_lenient(data).stream
        alone.packets = [p for p in alone.packets if p.level == level]  # the others removed
        back = {c.number: c for c in channels_from_packets(alone, level)}
        (move,) = [n for n, c in full.items() if c.kind == "PositionInterpolator"]
        a, b = full[move], back[move]
        assert b.keys.size >= 2
        errors.append(
            max(
                float(
                    np.abs(
                        np.interp(grid, a.keys, a.values[:, j])
                        - np.interp(grid, b.keys, b.values[:, j])
                    ).max()
                )
                for j in range(3)
            )
        )
    assert errors[0] < 1e-3  # quantized only
    assert errors[0] <= errors[1] < errors[2]


def test_a_rate_below_an_empty_packet_is_refused_naming_it():
    with pytest.raises(RateError, match=r"--rate 100: a 1 s packet may take 100 bits"):
        split_scene(parse(SMALL_WORLD), rates=RateOptions((18000.0, 100.0)))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(worlds(), st.sampled_from(["quantized", "float64"]), st.data())
def test_packet_size_by_count_is_the_size_of_any_subset_of_that_many_frames(text, coding, data):
    stream = split_scene(parse(text)).stream
    rows = {c.number: c for c in stream.channels}
    level = RateOptions((10000.0,), coding=coding).levels()[0]
    for packet in stream.packets:
        assert isinstance(packet, DataPacket)
        size = PacketSize(packet, rows, level)
        for channel in packet_channels(packet, rows):
            interior = list(range(1, channel.n - 1))
            chosen = data.draw(
                st.lists(st.sampled_from(interior), unique=True) if interior else st.just([])
            )
            kept = sorted({0, channel.n - 1, *chosen})
            subset = channel.subset(kept)
            assert size.count_bits(channel, np.array([len(kept)]))[0] == size.channel_bits(subset)


@pytest.mark.parametrize("entry", WORLDS, ids=ids(WORLDS))
def test_corpus_worlds_split_at_low_rates_and_decode_or_are_refused(tmp_path, entry):
    # 3 kbit/s is below what many worlds need for their edge frames: a usage error naming the
    # rate, never a traceback; what splits decodes at every level
    out = tmp_path / "out"
    code = main(["split", str(entry.path), "-o", str(out), "--rate", "8k,3k", "--duration", "10"])
    assert code in (0, 1, 2)
    if code != 0:
        assert not out.exists()
        return
    structure, stream = sorted(out.glob("*.wrl"))[0], sorted(out.glob("*.vas"))[0]
    for level in ("0", "1"):
        decoded = tmp_path / f"level{level}.wrl"
        assert (
            main(["decode", str(structure), str(stream), "-o", str(decoded), "--level", level]) == 0
        )
        assert_player_holds_what_the_packets_showed(stream.read_bytes(), int(level))
        assert_decoded_level_plays_as_the_player_in_its_first_cycle(stream.read_bytes(), int(level))


def assert_player_holds_what_the_packets_showed(data: bytes, level: int) -> None:
    """At each packet's middle, seeking backwards, a player shows what the packet gives,
    and for each channel the packet lacks the last value an earlier packet showed, else
    the first a later one shows, else nothing (found here by reading every packet)."""
    from vrmltools.stream.player import Player

    stream = unpack_lenient(data, level=level).stream
    packets = stream.data_packets(level)
    rows = {c.number: c for c in stream.channels}
    shows = [{f.channel: f.values for f in p.frames} for p in packets]
    player = Player(data, level=level)
    for k in reversed(range(len(packets))):
        t = packets[k].time + packets[k].duration / 2
        expected = {n: v[0] for n, v in sample_packet(packets[k], rows, np.array([t])).items()}
        for number in rows.keys() - expected.keys():
            before = [s[number][-1] for s in shows[:k] if number in s]
            after = [s[number][0] for s in shows[k + 1 :] if number in s]
            if before or after:
                expected[number] = before[-1] if before else after[0]
        values = player.sample(t)
        assert values.keys() == expected.keys()
        for number, value in values.items():
            assert np.array_equal(value, expected[number])


def assert_decoded_level_plays_as_the_player_in_its_first_cycle(data: bytes, level: int) -> None:
    """At each packet's middle within a channel's first cycle, the decoded level's
    Interpolator shows what a player shows (later cycles can differ: the Interpolator
    repeats the first, docs/stream-format.md)."""
    from vrmltools.anim.interpolate import sample_channel
    from vrmltools.stream.player import Player

    stream = unpack_lenient(data, level=level).stream
    decoded = {c.number: c for c in channels_from_packets(stream, level) if c.keys.size}
    player = Player(data, level=level)
    for packet in stream.data_packets(level):
        t = packet.time + packet.duration / 2
        for number, value in player.sample(t).items():
            channel = decoded[number]
            if t < channel.timing.cycle_interval:
                assert np.allclose(sample_channel(channel, np.array([t]))[0], value, atol=1e-9)

"""Bad .vas input: truncated, bit-flipped or foreign files give located errors (byte offset
and packet), intact packets still decode; a structure that does not match is reported."""

from __future__ import annotations

import json
import math
import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from streamcases import SMALL

import vrmltools
from vrmltools.cli import main
from vrmltools.errors import StreamError
from vrmltools.stream import format as fmt
from vrmltools.stream.cull import RateOptions
from vrmltools.stream.info import parse_hex
from vrmltools.stream.pack import (
    PACKET_CRC_AT,
    PACKET_HEAD,
    Reader,
    pack,
    unpack,
    unpack_header,
    unpack_lenient,
)
from vrmltools.stream.split import split_scene

STREAM = split_scene(vrmltools.parse(SMALL), packet=0.5).stream
DATA = pack(STREAM)
GOOD = unpack_lenient(DATA)
PLACES = GOOD.places  # (packet, offset, size)


def flip(data: bytes, bit: int) -> bytes:
    out = bytearray(data)
    out[bit // 8] ^= 1 << (bit % 8)
    return bytes(out)


def packet_bytes(result, number):
    return pack_one(result.stream.packets[[p for p, _, _ in result.places].index(number)])


def pack_one(packet):
    from vrmltools.stream.pack import pack_packet

    return pack_packet(packet)


def test_a_foreign_file_is_refused_at_offset_0():
    with pytest.raises(StreamError) as info:
        unpack(SMALL.encode(), "world.vas")
    assert info.value.first.code == "S110"
    assert str(info.value).startswith("world.vas:@0: error: not a .vas stream file")


def test_an_unknown_version_is_refused():
    data = DATA[:8] + (7).to_bytes(2, "little") + DATA[10:]
    with pytest.raises(StreamError, match=r"unsupported \.vas version 7") as info:
        unpack(data)
    assert info.value.first.code == "S111"


def test_a_flipped_header_bit_is_a_crc_error():
    with pytest.raises(StreamError) as info:
        unpack(flip(DATA, 8 * 40 + 3))
    assert info.value.first.code == "S113" and "header is corrupt" in str(info.value)


def test_a_flipped_packet_bit_names_the_packet_and_the_rest_decode():
    _, offset, size = PLACES[2]
    result = unpack_lenient(flip(DATA, 8 * (offset + size // 2)), "s.vas")
    (error,) = result.errors
    assert error.packet == 2 and error.location.offset == offset
    assert error.first.code == "S114"
    assert f"s.vas:@{offset}: error: packet 2: corrupt packet at offset {offset}" in str(error)
    assert [p for p, _, _ in result.places] == [p for p, _, _ in PLACES if p != 2]
    for p, _, _ in result.places:
        assert packet_bytes(result, p) == packet_bytes(GOOD, p)


def test_a_truncated_file_decodes_the_packets_before_the_cut():
    _, offset, _ = PLACES[3]
    cut = DATA[: offset + 10]
    result = unpack_lenient(cut, "s.vas")
    codes = [e.first.code for e in result.errors]
    assert codes == ["S112", "S112"]  # the index is gone, then packet 3 is cut short
    assert result.errors[1].packet == 3 and result.errors[1].location.offset == offset
    assert "truncated" in str(result.errors[1])
    assert [p for p, _, _ in result.places] == [0, 1, 2]
    for p in (0, 1, 2):
        assert packet_bytes(result, p) == packet_bytes(GOOD, p)


def test_a_header_cut_short_is_a_located_error():
    with pytest.raises(StreamError) as info:
        unpack(DATA[:30], "s.vas")
    assert info.value.first.code == "S112"


@settings(max_examples=150, deadline=None)
@given(st.integers(min_value=0, max_value=len(DATA) * 8 - 1))
def test_any_bit_flip_is_found_and_intact_packets_still_equal(bit):
    try:
        result = unpack_lenient(flip(DATA, bit))
    except StreamError as error:
        assert error.first.code in ("S110", "S111", "S112", "S113", "S114")
        assert bit // 8 < PLACES[0][1]  # only a bad header stops everything
        return
    assert result.errors, "a flipped bit must not go unnoticed"
    for p, _, _ in result.places:
        assert packet_bytes(result, p) == packet_bytes(GOOD, p)


def test_decode_cli_reports_a_corrupt_packet_and_writes_the_rest_with_partial(tmp_path, capsys):
    structure = tmp_path / "s.wrl"
    vas = tmp_path / "s.vas"
    out = tmp_path / "out.wrl"
    scene = vrmltools.parse(SMALL)
    split_scene(scene, packet=0.5)
    structure.write_text(vrmltools.dump(scene))
    _, offset, size = PLACES[1]
    vas.write_bytes(flip(DATA, 8 * (offset + size - 1)))
    assert main(["decode", str(structure), str(vas), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"{vas}:@{offset}: error: packet 1: corrupt packet" in err and "[S114]" in err
    assert not out.exists()  # a world short of a packet's animation only when asked
    assert main(["decode", str(structure), str(vas), "-o", str(out), "--partial"]) == 1
    decoded = vrmltools.load(out)
    assert {"Move", "Turn", "Dim", "Tint", "Morph"} <= set(decoded.defs)


def test_decode_cli_refuses_a_foreign_stream_without_output(tmp_path, capsys):
    structure = tmp_path / "s.wrl"
    structure.write_text(SMALL)
    out = tmp_path / "out.wrl"
    assert main(["decode", str(structure), str(structure), "-o", str(out)]) == 1
    assert (
        "@0: error: not a .vas stream file (no VAS magic number) [S110]" in capsys.readouterr().err
    )
    assert not out.exists()


def test_a_structure_that_does_not_match_is_reported_and_the_rest_decodes(tmp_path, capsys):
    renamed = SMALL.replace("DEF Light ", "DEF Lamp ").replace("DEF Root ", "DEF Root2 ")
    other = vrmltools.parse(renamed.replace("TO Light.", "TO Lamp."))
    split_scene(other)
    structure = tmp_path / "other.wrl"
    structure.write_text(vrmltools.dump(other))
    vas = tmp_path / "s.vas"
    vas.write_bytes(pack(split_scene(vrmltools.parse(SMALL)).stream))
    out = tmp_path / "out.wrl"
    assert main(["decode", str(structure), str(vas), "-o", str(out), "--partial"]) == 1
    err = capsys.readouterr().err
    assert "error: channel" in err and "object 'Light' is not in the structure [S103]" in err
    assert "warning:" not in err  # exit 1: what is not decoded is an error, not a warning
    assert "Arm's parent is 'Root2', the stream says 'Root'" in err
    decoded = vrmltools.load(out)
    assert {"Tint", "Morph"} <= set(decoded.defs)
    assert not {"Dim", "Move", "Turn"} & set(decoded.defs)
    kept = [r for r in decoded.routes if r.source == "Morph"]
    assert len(kept) == 1 and np.asarray(decoded.defs["Morph"]["key"]).tolist() == [0.0, 1.0]


def seal_of(data: bytes) -> int:
    """The stream's header CRC, where the CRCs of its packets and index start."""
    size = int.from_bytes(data[12:16], "little")
    return int.from_bytes(data[size - 4 : size], "little")


def with_header_crc(data: bytes, like: bytes) -> bytes:
    """The bytes (``like``'s, a header field changed) with the header CRC made right again
    (to reach the parser behind it), and every packet and index CRC that was right made
    right for it: a crafted file, in which only what was changed is wrong."""
    size = int.from_bytes(data[12:16], "little")
    crc_at = size - 4
    old, new = seal_of(data), fmt.crc32(data[:crc_at])
    out = bytearray(data[:crc_at] + new.to_bytes(4, "little") + data[crc_at + 4 :])
    for place in _crc_places(like):
        if place[2] + 4 <= len(data):
            start, end, at = place
            if fmt.crc32(data[start:at], data[at + 4 : end], seal=old) == int.from_bytes(
                data[at : at + 4], "little"
            ):
                crc = fmt.crc32(data[start:at], data[at + 4 : end], seal=new)
                out[at : at + 4] = crc.to_bytes(4, "little")
    return bytes(out)


def _crc_places(like: bytes) -> list[tuple[int, int, int]]:
    """(start, end, CRC offset) of each packet and of the index of the stream ``like``."""
    read = unpack_lenient(like)
    places = [(start, start + n, start + PACKET_CRC_AT) for _, start, n in read.places]
    assert read.header is not None
    at, length = int(read.header.info["index_offset"]), int(read.header.info["index_length"])
    return [*places, (at, at + length, at + length - 4)]


@settings(max_examples=200, deadline=None)
@given(st.integers(min_value=16, max_value=PLACES[0][1] - 5), st.integers(0, 255))
def test_a_header_with_a_valid_crc_but_wrong_contents_is_still_a_located_error(at, byte):
    data = with_header_crc(DATA[:at] + bytes([byte]) + DATA[at + 1 :], DATA)
    try:
        result = unpack_lenient(data)
    except StreamError as error:
        assert error.location is not None and error.location.offset is not None
        return
    for error in result.errors:
        assert error.location is not None and error.location.offset is not None


def test_a_packet_of_another_stream_is_refused_even_with_its_own_crc_right():
    """Every CRC after the header starts from the header's, so a packet spliced in from
    another stream (here: the same animation under other DEF names, so the same bytes
    but for the CRC) fails its check instead of decoding into this stream's channels."""
    other = pack(split_scene(vrmltools.parse(SMALL.replace("Dim", "Dip")), packet=0.5).stream)
    _, offset, size = PLACES[1]
    theirs = other[offset : offset + size]
    assert theirs[PACKET_HEAD:] == DATA[offset + PACKET_HEAD : offset + size]  # the same body
    spliced = DATA[:offset] + theirs + DATA[offset + size :]
    (error,) = unpack_lenient(spliced).errors
    assert error.first.code == "S114" and f"corrupt packet at offset {offset}" in str(error)
    seal = seal_of(DATA)  # the rule, by zlib alone: the header's CRC is where it starts
    mine = DATA[offset : offset + size]
    crc = zlib.crc32(mine[PACKET_HEAD:], zlib.crc32(mine[:PACKET_CRC_AT], seal))
    assert crc == int.from_bytes(mine[PACKET_CRC_AT:PACKET_HEAD], "little")


def test_stream_info_lists_the_corrupt_packet_and_exits_1(tmp_path, capsys):
    _, offset, size = PLACES[1]
    vas = tmp_path / "s.vas"
    vas.write_bytes(flip(DATA, 8 * (offset + size // 2)))
    assert main(["stream-info", str(vas)]) == 1
    out, err = capsys.readouterr()
    assert err.startswith(f"{vas}:@{offset}: error: packet 1: corrupt packet at offset {offset}")
    assert f"packets ({len(PLACES) - 1}):" in out and "faults: 1 (on stderr)" in out


QUANTIZED = pack(split_scene(vrmltools.parse(SMALL), rates=RateOptions((8000.0,))).stream)


def with_packet_field(data: bytes, number: int, name: str, value: float) -> bytes:
    """The bytes with one field of packet ``number``'s header changed and its CRC made
    right again (a crafted file, not a damaged one)."""
    _, offset, _ = unpack_lenient(data).places[number]
    head = fmt.unpack_record("packet", data, offset)
    head[name] = value
    end = offset + PACKET_HEAD + int(head["body_length"])
    head["crc32"] = fmt.crc32(
        fmt.pack_record("packet", head)[:PACKET_CRC_AT],
        data[offset + PACKET_HEAD : end],
        seal=seal_of(data),
    )
    return data[:offset] + fmt.pack_record("packet", head) + data[offset + PACKET_HEAD :]


@pytest.mark.parametrize("time", [1e20, 1e300, math.inf, math.nan, -1.0])
@pytest.mark.parametrize("data", [DATA, QUANTIZED], ids=["lossless", "quantized"])
def test_a_packet_time_outside_the_stream_is_a_located_fault(data, time, recwarn):
    result = unpack_lenient(with_packet_field(data, 0, "time", time))
    (error,) = result.errors
    assert error.first.code == "S114" and "outside the stream's" in str(error)
    assert error.location.offset == unpack_lenient(data).places[0][1]
    assert len(result.stream.packets) == len(unpack_lenient(data).stream.packets) - 1
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("cycle_interval", 0.0, "has cycleInterval 0.0"),
        ("cycle_interval", -0.0, "has cycleInterval -0.0"),
        ("cycle_interval", math.inf, "has cycleInterval inf"),
        ("start_time", math.nan, "has startTime nan"),
        ("stop_time", math.nan, "stopTime nan"),
        ("value_width", 0, "values of width 0"),
        ("loop", 2, "TimeSensor flags are {'loop': 2, 'enabled': 1}"),
    ],
)
def test_an_impossible_channel_record_is_a_located_header_fault(field, value, message):
    header = unpack_header(Reader(QUANTIZED))
    at = header_channel_offset(QUANTIZED)
    record = fmt.unpack_record("channel", QUANTIZED, at)
    record[field] = value
    crafted = (
        QUANTIZED[:at]
        + fmt.pack_record("channel", record)
        + QUANTIZED[at + fmt.STRUCTS["channel"].size :]
    )
    with pytest.raises(StreamError) as caught:
        unpack_lenient(with_header_crc(crafted, QUANTIZED))
    assert message in str(caught.value) and caught.value.location.offset == at
    assert header.channels  # the file as written reads


def header_channel_offset(data: bytes) -> int:
    """Where the header's first channel record starts."""
    offset = fmt.STRUCTS["preamble"].size + fmt.STRUCTS["stream_info"].size
    levels = fmt.unpack_record("stream_info", data, fmt.STRUCTS["preamble"].size)["level_count"]
    return offset + levels * fmt.STRUCTS["level"].size + fmt.STRUCTS["channel_table"].size


def test_crafted_packets_give_located_errors_from_the_cli(tmp_path, capsys):
    vas = tmp_path / "s.vas"
    vas.write_bytes(with_packet_field(QUANTIZED, 0, "time", 1e20))
    structure = tmp_path / "s.wrl"
    structure.write_text(SMALL)
    assert main(["stream-info", str(vas)]) == 1
    assert main(["decode", str(structure), str(vas), "-o", str(tmp_path / "o.wrl")]) == 1
    err = capsys.readouterr().err
    assert f"{vas}:@" in err and "outside the stream's" in err and "Traceback" not in err


def test_json_output_is_strict_json_even_for_an_infinite_time(tmp_path, capsys):
    """A stopTime past the largest double reads as infinity (with a warning); JSON cannot
    hold that, so --json writes null there rather than the non-standard 'Infinity'."""
    world = tmp_path / "w.wrl"
    world.write_text(
        SMALL.replace("DEF Clock TimeSensor {", "DEF Clock TimeSensor { stopTime 1e400")
    )
    assert main(["split", str(world), "-o", str(tmp_path / "o")]) == 0
    capsys.readouterr()
    assert main(["stream-info", str(tmp_path / "o" / "w.vas"), "--json"]) == 0

    def refuse(constant: str) -> None:
        raise ValueError(f"not JSON: {constant}")

    info = json.loads(capsys.readouterr().out, parse_constant=refuse)
    assert None in {c["stop_time"] for c in info["channels"]}


def with_channel_field(data: bytes, field: str, value: object) -> bytes:
    at = header_channel_offset(data)
    record = fmt.unpack_record("channel", data, at)
    record[field] = value
    size = fmt.STRUCTS["channel"].size
    return with_header_crc(data[:at] + fmt.pack_record("channel", record) + data[at + size :], data)


def first_error(data: bytes) -> StreamError:
    try:
        result = unpack_lenient(data)
    except StreamError as error:
        return error
    assert result.errors, "the crafted file read without a fault"
    return result.errors[0]


def test_a_channel_record_that_contradicts_itself_is_a_located_fault():
    channel = unpack_header(Reader(QUANTIZED)).channels[0]
    other = "ScalarInterpolator" if channel.kind != "ScalarInterpolator" else "PositionInterpolator"
    crafted = with_channel_field(QUANTIZED, "kind", fmt.INTERPOLATOR_KINDS.index(other))
    assert f"({other}) has values of width {channel.width}" in str(first_error(crafted))
    tiny = with_channel_field(QUANTIZED, "cycle_interval", 5e-324)
    assert "at least 1e-06 s" in str(first_error(tiny))


def test_a_name_that_is_no_vrml_name_is_refused_not_written_into_the_world():
    name = unpack_header(Reader(DATA)).channels[0].interpolator.encode()
    at = DATA.index(name)
    crafted = (
        DATA[:at] + b"} Group { #"[: len(name)].ljust(len(name), b"x") + DATA[at + len(name) :]
    )
    error = first_error(with_header_crc(crafted, DATA))
    assert error.first.code == "S114" and "is no VRML name" in str(error)


def test_a_header_size_smaller_than_the_header_is_located():
    crafted = DATA[:12] + (1).to_bytes(4, "little") + DATA[16:]
    error = first_error(crafted)
    assert error.first.code == "S113" and error.location.offset == 12


def test_an_index_that_disagrees_with_the_header_is_a_fault():
    at = fmt.STRUCTS["preamble"].size
    info = fmt.unpack_record("stream_info", DATA, at)
    info["packet_count"] = 0
    size = fmt.STRUCTS["stream_info"].size
    crafted = with_header_crc(
        DATA[:at] + fmt.pack_record("stream_info", info) + DATA[at + size :], DATA
    )
    error = first_error(crafted)
    assert error.first.code == "S113" and "the index lists" in str(error)


@pytest.mark.parametrize("value", [math.nan, math.inf, 7.0])
def test_lossless_frames_that_are_no_numbers_or_keys_out_of_order_are_faults(value):
    packet = next(p for p in GOOD.stream.packets if p.frames)
    block = packet.frames[0]
    stream = unpack_lenient(DATA).stream
    target = next(p for p in stream.packets if p.time == packet.time and p.frames)
    if value == 7.0:
        target.frames[0].keys[-1] = value  # a key past the cycle's end
    else:
        target.frames[0].values[0, 0] = value
    error = first_error(pack(stream))
    assert error.first.code == "S114" and f"channel {block.channel}" in str(error)


def test_a_quantized_block_of_more_frames_than_its_key_grid_holds_is_refused():
    """A few bits a frame could otherwise claim millions of frames from a small file."""
    stream = unpack_lenient(QUANTIZED).stream
    packet = next(p for p in stream.packets if p.frames)
    block = packet.frames[0]
    n = 2000
    keys = np.concatenate([np.full(n - 1, block.keys[0]), block.keys[-1:]])
    values = block.values[:1] + np.linspace(0, 1, n)[:, None]
    packet.frames[0] = type(block)(
        block.channel, np.full(n, block.cycles[0]), keys, values, block.edges, block.quantum
    )
    error = first_error(pack(stream))
    assert error.first.code == "S114" and "a block of 2000 frames" in str(error)


def test_a_stream_given_where_a_world_goes_is_named_for_what_it_is(tmp_path, capsys):
    vas = tmp_path / "s.vas"
    vas.write_bytes(DATA)
    assert main(["info", str(vas)]) == 1
    assert "this is a .vas stream, not a VRML97 world [V113]" in capsys.readouterr().err


def test_a_file_without_the_magic_is_read_no_further_than_its_first_bytes(tmp_path):
    """A device, or gzip of gigabytes of zeros, given as a stream: refused at once."""
    import gzip as gz

    from vrmltools.io import read_magic

    zeros = tmp_path / "zeros.vas"
    zeros.write_bytes(gz.compress(bytes(50 << 20), compresslevel=1))
    assert len(read_magic(str(zeros), fmt.MAGIC)) <= len(fmt.MAGIC)
    packed = tmp_path / "good.vas.gz"
    packed.write_bytes(gz.compress(DATA))
    assert read_magic(str(packed), fmt.MAGIC) == DATA
    assert main(["stream-info", str(zeros)]) == 1


def test_bytes_after_the_index_are_a_warning_and_the_stream_reads_whole(tmp_path, capsys):
    vas = tmp_path / "s.vas"
    vas.write_bytes(DATA + DATA[:10])  # another file's start joined to this one
    assert main(["stream-info", str(vas)]) == 0
    captured = capsys.readouterr()
    assert (
        f"{vas}:@{len(DATA)}: warning: 10 bytes after the end of the stream (its index ends at "
        f"byte {len(DATA)}): ignored [S115]"
    ) in captured.err
    assert "warnings: 1 (on stderr)" in captured.out
    assert main(["stream-info", "--hex", str(vas)]) == 0
    dump = capsys.readouterr().out
    assert "# After the stream (not part of it)" in dump and "# 10 bytes, ignored" in dump
    assert parse_hex(dump) == DATA + DATA[:10]  # every byte of the file is shown
    structure = tmp_path / "s.wrl"
    scene = vrmltools.parse(SMALL)
    split_scene(scene, packet=0.5)
    structure.write_text(vrmltools.dump(scene))
    out = tmp_path / "out.wrl"
    assert main(["decode", str(structure), str(vas), "-o", str(out)]) == 0
    assert "[S115]" in capsys.readouterr().err
    assert {"Move", "Turn", "Dim", "Tint", "Morph"} <= set(vrmltools.load(out).defs)
    assert pack(unpack(DATA + b"x")) == DATA  # the stream as it was, the byte left


def test_bytes_after_a_gzipped_stream_are_a_warning_where_they_start(tmp_path, capsys):
    import gzip as gz

    packed = gz.compress(DATA)
    vas = tmp_path / "s.vas.gz"
    vas.write_bytes(packed + b"appended")
    assert main(["stream-info", str(vas)]) == 0
    said = f"{vas}:@{len(packed)}: warning: 8 bytes after the gzip data, ignored [V108]"
    assert said in capsys.readouterr().err
    assert main(["stream-info", "--json", str(vas)]) == 0
    (warning,) = json.loads(capsys.readouterr().out)["warnings"]
    assert (warning["code"], warning["offset"]) == ("V108", len(packed))
    structure = tmp_path / "s.wrl"
    scene = vrmltools.parse(SMALL)
    split_scene(scene, packet=0.5)
    structure.write_text(vrmltools.dump(scene))
    assert main(["decode", str(structure), str(vas), "-o", str(tmp_path / "out.wrl")]) == 0
    assert said in capsys.readouterr().err


def with_index_kind(data: bytes, kind: int) -> bytes:
    """The bytes with the first index entry's packet kind set to ``kind``, the index CRC
    made right again."""
    header = unpack_header(Reader(data))
    at, length = int(header.info["index_offset"]), int(header.info["index_length"])
    entry_at = at + fmt.STRUCTS["index"].size
    entry = fmt.unpack_record("index_entry", data, entry_at)
    entry["kind"] = kind
    out = data[:entry_at] + fmt.pack_record("index_entry", entry)
    out += data[entry_at + fmt.STRUCTS["index_entry"].size : at + length - 4]
    return out + fmt.crc32(out[at:], seal=seal_of(data)).to_bytes(4, "little") + data[at + length :]


def test_an_unknown_packet_kind_in_the_index_is_a_located_fault(tmp_path, capsys):
    data = with_index_kind(DATA, len(fmt.PACKET_KINDS))  # one past the table
    vas = tmp_path / "k.vas"
    vas.write_bytes(data)
    for args in (["stream-info", str(vas)], ["stream-info", "--hex", str(vas)]):
        assert main(args) == 1
        assert "unknown packet kind code 2 [S113]" in capsys.readouterr().err


def test_description_packets_are_followed_by_the_dump_and_a_retyping_refused(tmp_path, capsys):
    from dataclasses import replace

    from vrmltools.stream.info import annotate
    from vrmltools.stream.packets import Change, DescriptionPacket

    row = STREAM.channels[0]
    added = replace(row, number=99, interpolator="Another")
    late = [replace(f, channel=99) for f in STREAM.packets[-1].frames if f.channel == row.number]
    packets = [
        *STREAM.packets[:-1],
        DescriptionPacket(STREAM.packets[-1].time, [Change("add", added)]),
    ]
    packets.append(replace(STREAM.packets[-1], frames=[*STREAM.packets[-1].frames, *late]))
    dump = annotate(pack(replace(STREAM, packets=packets)))  # the new channel's widths
    assert "block.channel = 99" in dump and parse_hex(dump) == pack(
        replace(STREAM, packets=packets)
    )
    other = next(c for c in STREAM.channels if c.type != row.type)
    retyped = replace(other, number=row.number)
    packets = [
        *STREAM.packets[:1],
        DescriptionPacket(STREAM.packets[1].time, [Change("redefine", retyped)]),
    ]
    vas, structure = tmp_path / "r.vas", tmp_path / "s.wrl"
    vas.write_bytes(pack(replace(STREAM, packets=packets)))
    structure.write_text(vrmltools.dump(split_scene(vrmltools.parse(SMALL), packet=0.5).structure))
    assert main(["decode", str(structure), str(vas), "-o", str(tmp_path / "o.wrl")]) == 1
    err = capsys.readouterr().err
    assert f"{vas}: error: channel {row.number} is redefined" in err and "[S103]" in err


def test_stream_info_json_is_one_object_even_when_the_header_is_unreadable(tmp_path, capsys):
    empty = tmp_path / "e.vas"
    empty.write_bytes(b"")
    assert main(["stream-info", "--json", str(empty)]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["file"] == str(empty) and [e["code"] for e in report["errors"]] == ["S112"]


def test_the_hex_dump_of_a_corrupt_stream_shows_every_packet_it_can(tmp_path, capsys):
    _, offset, size = PLACES[1]
    vas = tmp_path / "s.vas"
    vas.write_bytes(flip(DATA, 8 * (offset + size // 2)))
    assert main(["stream-info", "--hex", str(vas)]) == 1
    out, err = capsys.readouterr()
    assert "# packet 1: corrupt, not read" in out and "packet[1] packet" not in out
    assert "packet[2] packet.kind" in out and "# Index" in out and "[S114]" in err
    assert parse_hex(out) == vas.read_bytes()  # every byte is shown, read or not


@pytest.mark.parametrize("damage", ["cut", "crc"])
def test_the_hex_dump_of_a_stream_whose_header_does_not_read_shows_what_it_can(
    tmp_path, capsys, damage
):
    header_size = int.from_bytes(DATA[12:16], "little")
    vas = tmp_path / "s.vas"
    vas.write_bytes(DATA[: header_size // 2] if damage == "cut" else flip(DATA, 8 * 20))
    assert main(["stream-info", "--hex", str(vas)]) == 1
    out, err = capsys.readouterr()
    assert "preamble.header_size" in out and "the header does not read" in out
    assert ("[S112]" if damage == "cut" else "[S113]") in err
    assert parse_hex(out) == vas.read_bytes()  # every byte is shown, read or not


def test_a_corrupt_packet_of_another_level_is_a_warning_when_a_level_decodes():
    two = pack(split_scene(vrmltools.parse(SMALL), rates=RateOptions((8000.0, 4000.0))).stream)
    whole = unpack_lenient(two, level=0)
    (_, offset, size), *_ = unpack_lenient(two, level=1).places
    damaged = flip(two, 8 * (offset + size - 1))  # level 1's first packet
    read = unpack_lenient(damaged, "t.vas", level=0)
    assert read.errors == [] and len(read.stream.packets) == len(whole.stream.packets)
    (warning,) = read.warnings
    assert warning.code == "S116" and warning.location.offset == offset


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("parameter", math.nan, "level 0's parameter is nan"),
        ("parameter", -1.0, "level 0's parameter is -1.0"),
        ("level", fmt.ALL_LEVELS, f"level number {fmt.ALL_LEVELS} is not a level of its own"),
    ],
)
def test_an_impossible_level_record_is_a_located_header_fault(field, value, message):
    at = fmt.STRUCTS["preamble"].size + fmt.STRUCTS["stream_info"].size
    record = fmt.unpack_record("level", QUANTIZED, at)
    record[field] = value
    size = fmt.STRUCTS["level"].size
    crafted = QUANTIZED[:at] + fmt.pack_record("level", record) + QUANTIZED[at + size :]
    with pytest.raises(StreamError) as caught:
        unpack_lenient(with_header_crc(crafted, QUANTIZED))
    assert message in str(caught.value) and caught.value.location.offset == at


def test_a_channel_redefined_with_another_width_is_refused_as_one_interpolator():
    from dataclasses import replace

    from vrmltools.stream.packets import Change, DescriptionPacket, channels_from_packets

    morph = next(c for c in STREAM.channels if c.interpolator == "Morph")
    wider = replace(morph, values=np.zeros((0, morph.width + 3)))  # a point more, same type
    change = DescriptionPacket(STREAM.packets[1].time, [Change("redefine", wider)])
    packets = [STREAM.packets[0], change, *STREAM.packets[1:]]
    with pytest.raises(StreamError, match=f"width {morph.width} to coordinates of width"):
        channels_from_packets(replace(STREAM, packets=packets))

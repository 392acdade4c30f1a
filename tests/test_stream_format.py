"""The .vas layouts: code and docs/stream-format.md agree, and the golden fixture holds in
every direction (objects -> bytes -> annotated hex -> bytes -> objects -> stream-info)."""

from __future__ import annotations

import json
import re
import runpy
import struct
from pathlib import Path

import numpy as np

from vrmltools.cli import main
from vrmltools.stream import format as fmt
from vrmltools.stream.info import annotate, format_stream_info, parse_hex, stream_info
from vrmltools.stream.pack import pack, unpack
from vrmltools.stream.split import split_file

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "stream-format.md"
FIXTURES = Path(__file__).resolve().parent / "fixtures" / "stream"
HEADING = re.compile(r"^### `(\w+)`")
ROW = re.compile(r"^\| `?([^`|]+?)`? \| `?([^`|]+?)`? \|")


def doc_tables() -> dict[str, list[tuple[str, str]]]:
    """Each ``### `name``` section's table rows as (first, second) cell pairs."""
    tables: dict[str, list[tuple[str, str]]] = {}
    current = None
    for line in DOC.read_text(encoding="utf-8").splitlines():
        heading = HEADING.match(line)
        if heading:
            current = heading.group(1)
            tables[current] = []
        elif line.startswith("## "):
            current = None
        elif (
            current
            and (row := ROW.match(line))
            and not line.startswith(("| ---", "| field", "| code"))
        ):
            tables[current].append((row.group(1), row.group(2)))
    return tables


def test_docs_list_every_layout_field_for_field():
    tables = doc_tables()
    for name, rows in fmt.LAYOUTS.items():
        assert tables[name] == [(f, c) for f, c, _ in rows], name


def test_docs_give_each_layout_its_size():
    text = DOC.read_text(encoding="utf-8")
    for name in fmt.LAYOUTS:
        assert f"### `{name}` ({fmt.STRUCTS[name].size} bytes)" in text


def test_docs_list_every_code_of_every_enumeration():
    tables = doc_tables()
    for name, values in fmt.ENUMS.items():
        assert tables[name] == [(str(i), v) for i, v in enumerate(values)], name


def test_layouts_are_little_endian_and_unpadded():
    for name, rows in fmt.LAYOUTS.items():
        assert fmt.STRUCTS[name].format.startswith("<")
        assert fmt.STRUCTS[name].size == sum(struct.calcsize("<" + c) for _, c, _ in rows)


# --- the golden fixture ---------------------------------------------------------------

OBJECTS = runpy.run_path(str(FIXTURES / "tiny_objects.py"))["STREAM"]
HEX = (FIXTURES / "tiny.vas.hex").read_text(encoding="utf-8")
BYTES = parse_hex(HEX)


def test_objects_pack_to_the_annotated_bytes():
    assert pack(OBJECTS) == BYTES


def test_bytes_annotate_to_the_fixture_text():
    assert HEX.split("\n", 1)[1] == annotate(BYTES)


def test_bytes_unpack_to_the_objects():
    back = unpack(BYTES)
    assert [vars(c) | {"keys": None, "values": None} for c in back.channels] == [
        vars(c) | {"keys": None, "values": None} for c in OBJECTS.channels
    ]
    assert (back.duration, back.packet_duration, back.levels) == (
        OBJECTS.duration,
        OBJECTS.packet_duration,
        OBJECTS.levels,
    )
    for got, want in zip(back.packets, OBJECTS.packets, strict=True):
        assert (got.time, got.duration, got.level) == (want.time, want.duration, want.level)
        for f, g in zip(got.frames, want.frames, strict=True):
            assert (f.channel, f.edges) == (g.channel, g.edges)
            assert np.array_equal(f.cycles, g.cycles) and np.array_equal(f.keys, g.keys)
            assert f.values.tobytes() == g.values.tobytes()


def test_bytes_give_the_stream_info_dump():
    info = stream_info(BYTES, "tiny.vas")
    assert format_stream_info(info) == (FIXTURES / "tiny.stream-info.txt").read_text()
    assert info == json.loads((FIXTURES / "tiny.stream-info.json").read_text())


def test_split_of_the_fixture_world_writes_the_fixture_bytes(tmp_path):
    _, vas, _ = split_file(str(FIXTURES / "tiny.wrl"), str(tmp_path))
    assert Path(vas).read_bytes() == BYTES


def test_stream_info_command_text_and_json(tmp_path, capsys):
    vas = tmp_path / "tiny.vas"
    vas.write_bytes(BYTES)
    assert main(["stream-info", str(vas)]) == 0
    out = capsys.readouterr().out
    assert out == (FIXTURES / "tiny.stream-info.txt").read_text().replace("tiny.vas", str(vas), 1)
    assert main(["stream-info", "--json", str(vas)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [p["frames"] for p in report["packets"]] == [3, 2]
    assert report["channels"][0]["object"] == "L" and report["errors"] == []


def test_stream_info_hex_prints_the_annotated_fixture(tmp_path, capsys):
    vas = tmp_path / "tiny.vas"
    vas.write_bytes(BYTES)
    assert main(["stream-info", "--hex", str(vas)]) == 0
    assert capsys.readouterr().out == HEX.split("\n", 1)[1]

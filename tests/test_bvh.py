"""BVH reader: the shared CMU clips against MANIFEST.tsv, and located errors on bad input.

Invalid inputs are made by code from one small valid file (``VALID``), each beside the
error it must give: code, line and column of the offending token, and words of the message.
"""

from __future__ import annotations

import csv
import hashlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from vrmltools.errors import BvhError, InputError
from vrmltools.mocap.bvh import parse_bvh, read_bvh

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
MOCAP = SHARED / "mocap"
MANIFEST = MOCAP / "MANIFEST.tsv"
needs_clips = pytest.mark.skipif(not MANIFEST.is_file(), reason="../shared/mocap not present")


def manifest_rows() -> list[dict[str, str]]:
    if not MANIFEST.is_file():
        return []
    with MANIFEST.open(encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh, delimiter="\t"))


ROWS = manifest_rows()

VALID = """\
HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
  JOINT Leg
  {
    OFFSET 2 -1 0.5
    CHANNELS 3 Yrotation Xrotation Zrotation
    End Site
    {
      OFFSET 0 -8 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 2 3 10 20 30 0 0 0 0 0 0
4 5 6 -0 1e1 -2.5E-1 .5 5. +1 7 8 9
"""
FRAME_1 = [4, 5, 6, -0.0, 10, -0.25, 0.5, 5, 1, 7, 8, 9]


# --- the shared clips ----------------------------------------------------------------------


@needs_clips
@pytest.mark.parametrize("row", ROWS, ids=[r["file"] for r in ROWS])
def test_clip_matches_manifest(row: dict[str, str]) -> None:
    path = MOCAP / row["file"]
    assert hashlib.sha256(path.read_bytes()).hexdigest() == row["sha256"]
    bvh = read_bvh(path)
    assert len(bvh.joints) == int(row["joints"])
    assert bvh.n_frames == int(row["frames"])
    assert bvh.n_channels == int(row["channels"])
    assert bvh.frame_time == float(row["frame_time_s"])
    assert bvh.duration == pytest.approx(float(row["duration_s"]), abs=5e-4)
    assert bvh.diagnostics == []
    assert bvh.frames.dtype == np.float64 and np.isfinite(bvh.frames).all()


@needs_clips
def test_channel_orders_per_family() -> None:
    """README: MotionBuilder all ZYX; Daz root ZYX, others ZXY; 3dsMax root + 18 ZYX, 12 ZXY."""

    def orders(name: str) -> list[str]:
        return [j.rotation_order for j in read_bvh(MOCAP / name).joints]

    assert set(orders("01_03.bvh")) == {"ZYX"}
    daz = orders("02_01.bvh")
    assert daz[0] == "ZYX" and set(daz[1:]) == {"ZXY"}
    mixed = orders("131_02.bvh")
    assert (mixed.count("ZYX"), mixed.count("ZXY")) == (19, 12)
    assert read_bvh(MOCAP / "131_02.bvh").joints[0].position_axes == "XYZ"


@needs_clips
def test_mixed_line_endings_131_02() -> None:
    data = (MOCAP / "131_02.bvh").read_bytes()
    header = data[: data.index(b"MOTION")].split(b"\n")[:-1]
    assert (len(header), sum(line.endswith(b"\r") for line in header)) == (184, 159)
    bvh = read_bvh(MOCAP / "131_02.bvh")
    np.testing.assert_allclose(bvh.frames[0, :4], [4.8105, 17.0973, -20.3817, -0.0784])
    assert bvh.joints[bvh.index("LeftElbow")].offset.tolist() == [0, -4.25106, 0]


@needs_clips
def test_daz_values_tabs_and_exponents() -> None:
    bvh = read_bvh(MOCAP / "14_08.bvh")
    assert bvh.frames[0, 12] == pytest.approx(1.73194e-15)
    assert np.signbit(bvh.frames[0, 18]) and bvh.frames[0, 18] == 0  # "-0.0"
    assert bvh.joints[bvh.index("rThigh")].offset.tolist() == [0, -1.70687, -2.19456]


@needs_clips
def test_daz_static_joints() -> None:
    """README: only 17 of the 43 Daz joints move after frame 0; the others are constant to
    ~1e-7 degrees (printed noise such as -5.3e-14), several as constant *non-zero* bends."""
    bvh = read_bvh(MOCAP / "02_01.bvh")
    spread = {
        j.name: np.ptp(bvh.frames[1:, bvh.channel_slice(i)], 0).max()
        for i, j in enumerate(bvh.joints)
    }
    moving = [name for name, value in spread.items() if value > 1e-6]
    assert len(moving) == 17 and "rButtock" not in moving and "lCollar" not in moving
    assert 0 < max(v for v in spread.values() if v <= 1e-6) < 1e-7
    bend = bvh.rotations(bvh.index("rIndex2"))
    np.testing.assert_allclose(bend[1:], np.broadcast_to(bend[1], bend[1:].shape))
    np.testing.assert_allclose(bend[1], [7.73091, 5.47488, 0.417314])  # Z X Y, degrees


# --- structure of a small file -------------------------------------------------------------


def test_valid_structure() -> None:
    bvh = parse_bvh(VALID)
    assert bvh.names == ("Hips", "Chest", "Leg")
    assert [j.parent for j in bvh.joints] == [-1, 0, 0]
    assert bvh.joints[2].offset.tolist() == [2, -1, 0.5]
    assert bvh.joints[1].end_site is not None and bvh.joints[1].end_site.tolist() == [0, 5, 0]
    assert bvh.joints[0].end_site is None
    assert [j.rotation_order for j in bvh.joints] == ["ZYX", "ZXY", "YXZ"]
    assert bvh.channel_slice(2) == slice(9, 12)
    assert bvh.rotation_columns(0).tolist() == [3, 4, 5]
    assert bvh.position_columns(0).tolist() == [0, 1, 2]
    assert bvh.position_columns(1).tolist() == []
    assert bvh.frame_time == 0.0333333 and bvh.frame_rate == pytest.approx(30.0, rel=1e-5)
    np.testing.assert_array_equal(bvh.frames[1], FRAME_1)
    assert np.signbit(bvh.frames[1, 3])
    np.testing.assert_array_equal(bvh.translations(0), [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(bvh.rotations(2), [[0, 0, 0], [7, 8, 9]])
    assert bvh.slice_frames(1).frames.tolist() == [FRAME_1]
    assert not bvh.frames.flags.writeable


@pytest.mark.parametrize(
    "change",
    [
        lambda t: t.replace("\n", "\r\n"),
        lambda t: t.replace("  ", "\t"),
        lambda t: t.replace("Frames: ", "Frames:\t").replace("Time: ", "Time:\t"),
        lambda t: t.replace("\n", "\r\n", 24),  # CRLF header, LF motion (like 131_02)
        lambda t: t.replace("10 20 30", "1.0e1 2.0E+01 30.000"),
        lambda t: t + "\n\n",
        lambda t: t.rstrip("\n"),
        lambda t: t.replace("\n", "\r"),  # old Mac line ends
        lambda t: t.replace("\n", "\r") + "\n",  # ... and an LF an editor added
    ],
    ids=[
        "crlf",
        "tabs",
        "tab-after-colon",
        "mixed-endings",
        "exponents",
        "blank-lines",
        "no-eol",
        "cr-only",
        "cr-then-lf",
    ],
)
def test_equivalent_spellings(change: Callable[[str], str]) -> None:
    reference = parse_bvh(VALID)
    other = parse_bvh(change(VALID))
    assert other.names == reference.names
    np.testing.assert_array_equal(other.frames, reference.frames)
    assert other.diagnostics == []


@pytest.mark.parametrize(
    ("change", "notes"),
    [
        (lambda t: t.replace("HIERARCHY", "hierarchy"), ["'hierarchy' read as 'HIERARCHY'"]),
        (
            lambda t: t.replace("End Site", "End site"),  # both End Sites: one warning
            ["'site' read as 'Site'"],
        ),
        (
            lambda t: t.replace("Frames: 2", "Frames:2").replace("Time: ", "time:"),
            ["'Frames:2' read as 'Frames:' then '2'", "'time:0.0333333' read as 'Time:' then"],
        ),
    ],
    ids=["lower-hierarchy", "end-site-case", "no-space-after-colon"],
)
def test_legacy_spellings_of_keywords_are_read_with_a_warning(change, notes) -> None:
    reference = parse_bvh(VALID)
    other = parse_bvh(change(VALID))
    assert other.names == reference.names and other.frame_time == reference.frame_time
    np.testing.assert_array_equal(other.frames, reference.frames)
    assert [d.code for d in other.diagnostics] == ["B111"] * len(notes)
    for diagnostic, note in zip(other.diagnostics, notes, strict=True):
        assert diagnostic.message.startswith(note)


def test_missing_file() -> None:
    with pytest.raises(InputError) as info:
        read_bvh(Path(__file__).with_name("no-such-file.bvh"))
    assert info.value.first.code == "V101"


# --- invalid inputs ------------------------------------------------------------------------


def locate(text: str, offset: int) -> tuple[int, int]:
    """1-based line and column of an offset, counted the plain way."""
    before = text[:offset]
    return before.count("\n") + 1, offset - (before.rfind("\n") + 1) + 1


# (id, old, new, nth occurrence of the offending token in the changed text, its text, code,
#  words of the message)
INVALID = [
    ("no-hierarchy", "HIERARCHY\n", "", "ROOT", "B101", "expected 'HIERARCHY'"),
    (
        "missing-open-brace",
        "JOINT Chest\n  {\n",
        "JOINT Chest\n",
        "OFFSET 0 10",
        "B101",
        "expected '{', found 'OFFSET'",
    ),
    (
        "missing-close-brace",
        "}\nMOTION",
        "MOTION",
        "MOTION",
        "B101",
        "in joint 'Hips', found 'MOTION'",
    ),
    ("bad-offset-number", "OFFSET 0 10 0", "OFFSET 0 1O 0", "1O", "B101", "bad number '1O'"),
    (
        "bad-channel-name",
        "Zrotation Xrotation Yrotation",
        "Zrotation Xrotaton Yrotation",
        "Xrotaton",
        "B101",
        "bad channel name 'Xrotaton' for 'Chest'",
    ),
    (
        "channel-given-twice",
        "Yrotation Xrotation Zrotation",
        "Yrotation Xrotation Yrotation",
        "Xrotation |Yrotation\n    End Site\n    {\n      OFFSET 0 -8",
        "B101",
        "'Yrotation' given twice",
    ),
    (
        "bad-channel-count",
        "CHANNELS 3 Yrotation",
        "CHANNELS 7 Yrotation",
        "7 Yrotation",
        "B101",
        "bad channel count '7'",
    ),
    (
        "too-few-channel-names",
        "CHANNELS 3 Yrotation Xrotation Zrotation",
        "CHANNELS 3 Yrotation Xrotation",
        "End Site\n    {\n      OFFSET 0 -8",
        "B101",
        "bad channel name 'End'",
    ),
    (
        "second-end-site",
        "OFFSET 0 5 0\n    }\n",
        "OFFSET 0 5 0\n    }\n    End Site { OFFSET 1 1 1 }\n",
        "End Site { OFFSET 1",
        "B101",
        "a second End Site in joint 'Chest'",
    ),
    ("no-motion", "MOTION", "MOTON", "MOTON", "B101", "expected 'MOTION'"),
    ("twin-joint", "JOINT Leg", "JOINT Chest", "Chest\n  {\n    OFFSET 2", "B101", "given twice"),
    ("huge-offset", "OFFSET 0 10 0", "OFFSET 0 1e309 0", "1e309", "B101", "too large for a double"),
    ("control-in-name", "JOINT Leg", "JOINT Le\x01g", "Le\x01g", "B101", "a control character"),
    ("bad-frame-count", "Frames: 2", "Frames: two", "two", "B101", "bad frame count"),
    ("zero-frame-time", "Time: 0.0333333", "Time: 0", "0\n1 2", "B101", "from 1e-05 to 3600 s"),
    ("tiny-frame-time", "Time: 0.0333333", "Time: 1e-320", "1e-320\n1 2", "B101", "found 1e-320"),
    ("huge-frame-time", "Time: 0.0333333", "Time: 1e300", "1e300\n1 2", "B101", "to 3600 s"),
    (
        "short-motion-line",
        "7 8 9\n",
        "7 8\n",
        "\n",
        "B102",
        "motion line 29 (frame 1, counting from 0) has 11 values, but the hierarchy declares 12",
    ),
    (
        "long-motion-line",
        "0 0 0 0 0 0\n",
        "0 0 0 0 0 0 0\n",
        "0\n4 5",
        "B102",
        "motion line 28 (frame 0, counting from 0) has 13 values",
    ),
    ("bad-motion-number", "1e1", "1e1x", "1e1x", "B101", "bad number '1e1x' in the motion"),
    ("nan-in-motion", "-2.5E-1", "nan", "nan", "B101", "bad number 'nan'"),
    ("huge-motion-number", "1e1", "1e400", "1e400", "B101", "too large for a double"),
    ("underscore-number", " 5. ", " 5_0 ", "5_0", "B101", "bad number '5_0'"),
    ("double-point", " 5. ", " 5.0.1 ", "5.0.1", "B101", "bad number '5.0.1'"),
    ("non-ascii-motion", " 5. ", " 5é ", "5é", "B101", "bad number '5é'"),
    (
        "no-frames",
        "1 2 3 10 20 30 0 0 0 0 0 0\n4 5 6 -0 1e1 -2.5E-1 .5 5. +1 7 8 9\n",
        "",
        "2\nFrame",
        "B102",
        "no frames",
    ),
    (
        "eof-in-hierarchy",
        VALID[VALID.index("  JOINT Leg") :],
        "",
        "",
        "B101",
        "unexpected end of file",
    ),
]


@pytest.mark.parametrize(
    ("old", "new", "token", "code", "words"),
    [row[1:] for row in INVALID],
    ids=[row[0] for row in INVALID],
)
def test_invalid_input(old: str, new: str, token: str, code: str, words: str) -> None:
    assert old in VALID
    text = VALID.replace(old, new, 1)
    before, _, rest = token.rpartition("|")  # "context|token": the token after the context
    offset = text.index(before + rest) + len(before) if token else len(text)
    if token == "\n":  # the end of the short line
        offset = text.index("7 8\n") + 3
    with pytest.raises(BvhError) as info:
        parse_bvh(text, filename="bad.bvh")
    first = info.value.first
    assert first.code == code
    assert words in first.message
    assert first.location is not None
    assert (first.location.file, first.location.line, first.location.column) == (
        "bad.bvh",
        *locate(text, offset),
    )


def test_error_text_has_source_line_and_caret() -> None:
    text = VALID.replace("OFFSET 0 10 0", "OFFSET 0 1O 0")
    with pytest.raises(BvhError) as info:
        parse_bvh(text)
    assert str(info.value).splitlines() == [
        "<string>:8:14: error: bad number '1O' in the OFFSET of 'Chest' [B101]",
        "        OFFSET 0 1O 0",
        "    " + " " * 13 + "^",
    ]


def test_unclosed_block_hint_names_the_opening_line() -> None:
    with pytest.raises(BvhError) as info:
        parse_bvh(VALID.replace("}\nMOTION", "MOTION"))
    assert info.value.first.hint == "the block of 'Hips' opened at line 3 is not closed"


def test_crlf_error_location_matches_lf() -> None:
    text = VALID.replace("7 8 9\n", "7 8\n")
    with pytest.raises(BvhError) as lf:
        parse_bvh(text)
    with pytest.raises(BvhError) as crlf:
        parse_bvh(text.replace("\n", "\r\n"))
    assert lf.value.location == crlf.value.location
    assert (lf.value.location.line, lf.value.location.column) == (29, 34)  # type: ignore[union-attr]


@pytest.mark.parametrize(("declared", "found"), [(3, 2), (1, 2)])
def test_frame_count_mismatch_warns(declared: int, found: int) -> None:
    bvh = parse_bvh(VALID.replace("Frames: 2", f"Frames: {declared}"), filename="x.bvh")
    assert bvh.n_frames == found
    (warning,) = bvh.diagnostics
    assert (warning.code, warning.severity) == ("B103", "warning")
    assert f"'Frames: {declared}' but the motion block has {found} frames" in warning.message
    assert str(warning.location) == "x.bvh:26:9"


def test_a_gzipped_clip_and_a_byte_order_mark_read_like_the_plain_text(tmp_path: Path) -> None:
    import gzip

    zipped, marked = tmp_path / "clip.bvh.gz", tmp_path / "bom.bvh"
    zipped.write_bytes(gzip.compress(VALID.encode()))
    marked.write_bytes(b"\xef\xbb\xbf" + VALID.encode())
    plain = parse_bvh(VALID)
    for path in (zipped, marked):
        assert np.array_equal(read_bvh(path).frames, plain.frames)
    zipped.write_bytes(gzip.compress(VALID.encode()) + b"\n")  # something appended: said
    (warning,) = read_bvh(zipped).diagnostics
    assert warning.code == "V108" and "1 byte after the gzip data" in warning.message


def _chain(depth: int) -> str:
    """A BVH clip whose joints hang one under the other, ``depth`` of them."""
    lines = [
        "HIERARCHY",
        "ROOT j0",
        "{",
        "OFFSET 0 0 0",
        "CHANNELS 3 Zrotation Xrotation Yrotation",
    ]
    for i in range(1, depth):
        lines += [f"JOINT j{i}", "{", "OFFSET 0 1 0", "CHANNELS 1 Zrotation"]
    lines += ["}"] * depth + ["MOTION", "Frames: 1", "Frame Time: 0.04"]
    return "\n".join([*lines, " ".join(["0"] * (depth + 2))]) + "\n"


def test_a_hierarchy_deeper_than_any_skeleton_is_refused_where_it_goes_too_deep() -> None:
    assert len(parse_bvh(_chain(90)).joints) == 90
    with pytest.raises(BvhError) as error:
        parse_bvh(_chain(1000))  # once a RecursionError in the converter
    (found,) = error.value.diagnostics
    assert (
        found.code == "B101"
        and "joints nested deeper than 90 levels (under 'j89')" in found.message
    )
    assert found.location is not None and found.source_line == "JOINT j90"


def test_a_gzip_clip_inflating_past_the_bvh_cap_is_refused(tmp_path: Path, monkeypatch) -> None:
    """A clip is bounded well below the 2 GiB of other inputs: a 900 kB gzip bomb took
    15 s and 5.4 GB to refuse; at the cap it stops once it inflates past it."""
    import gzip

    from vrmltools.mocap import bvh

    monkeypatch.setattr(bvh, "MAX_BVH_BYTES", 1000)
    bomb = tmp_path / "bomb.bvh"
    bomb.write_bytes(gzip.compress(VALID.encode() + b" " * 5000))
    with pytest.raises(InputError) as error:
        read_bvh(bomb)
    assert "inflates past 1000 bytes" in str(error.value)


@pytest.mark.parametrize(
    "codec, named",
    [
        ("utf-16", "UTF-16LE"),  # with its byte order mark, as editors write it
        ("utf-16-be", "UTF-16BE"),  # without one
        ("utf-32", "UTF-32LE"),
    ],
)
def test_a_wide_clip_is_said_to_be_in_its_encoding(tmp_path: Path, codec, named) -> None:
    clip = tmp_path / "wide.bvh"
    clip.write_bytes(VALID.encode(codec))
    with pytest.raises(BvhError) as error:
        read_bvh(clip)
    assert f"the clip is {named} text" in str(error.value)
    assert error.value.diagnostics[0].code == "B101"


def test_joint_names_that_make_one_vrml_name_are_refused_at_the_second() -> None:
    text = VALID.replace("JOINT Chest", "JOINT left.Eye").replace("JOINT Leg", "JOINT left_Eye")
    with pytest.raises(BvhError) as error:
        parse_bvh(text)
    (found,) = error.value.diagnostics
    assert found.message == (
        "joint names 'left.Eye' (line 6) and 'left_Eye' make one VRML name, 'left_Eye'"
    )
    assert found.source_line == "  JOINT left_Eye"

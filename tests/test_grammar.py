"""Lexical and syntactic rules of the VRML97 UTF-8 encoding (ISO/IEC 14772-1 clause 5)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import vrmltools
from vrmltools.errors import VrmlSyntaxError
from vrmltools.syntax.grammar import vrml97_parser

H = "#VRML V2.0 utf8\n"


def one(body: str) -> vrmltools.Node:
    return vrmltools.parse(H + body).nodes[0]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("1", 1.0),
        ("-1", -1.0),
        ("+1", 1.0),
        (".5", 0.5),
        ("5.", 5.0),
        ("-.5e-3", -0.0005),
        ("1E+06", 1e6),
        ("4.78e-005", 4.78e-05),
        ("0.7", 0.7),
        ("-0", -0.0),
        ("1e-310", 1e-310),
    ],
)
def test_every_float_form(text, expected):
    value = one(f"Sphere {{ radius {text} }}")["radius"]
    assert value == expected and np.signbit(value) == np.signbit(expected)


_SEPARATORS = st.sampled_from([" ", "  ", "\n", "\r\n", "\t", ", ", " ,\n", "\f"])


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(allow_nan=False, width=64), min_size=1, max_size=40), st.data())
def test_a_run_of_numbers_reads_as_float_reads_each(values: list[float], data) -> None:
    # every way a writer spells a double (repr, fixed, exponent), between any separators
    forms = [repr, lambda v: f"{v:.17g}", lambda v: f"{v:e}", lambda v: f"{v:.3f}"]
    words = [data.draw(st.sampled_from(forms))(v) for v in values]
    words = [w if "inf" not in w else ("1e999" if w[0] != "-" else "-1e999") for w in words]
    if data.draw(st.booleans()):  # a long run as well as a short one: each has its reader
        words *= 1 + 1100 // len(" ".join(words))
    text = words[0] + "".join(data.draw(_SEPARATORS) + w for w in words[1:])
    got = one(f"ScalarInterpolator {{ keyValue [ {text} ] }}")["keyValue"].tolist()
    want = [float(w) for w in words]
    assert got == want  # == and, below, the signs of zeros
    assert [np.signbit(v) for v in got] == [np.signbit(v) for v in want]


def test_hex_integers_only_for_ints():
    assert one("Switch { whichChoice 0x1F }")["whichChoice"] == 31
    assert one("Switch { whichChoice -0x1 }")["whichChoice"] == -1  # signed, as 5.7 allows
    assert one("Switch { whichChoice +0x10 }")["whichChoice"] == 16
    with pytest.raises(vrmltools.VrmlError, match="hexadecimal"):
        one("Sphere { radius 0x1F }")


def test_commas_and_comments_are_whitespace_even_inside_lists():
    node = one("Coordinate { point [ 0 0 0, 1 1 1, # a comment, 9 9 9\n 2 2 2, ] }")
    assert node["point"].tolist() == [[0, 0, 0], [1, 1, 1], [2, 2, 2]]


def test_a_comment_with_numbers_in_it_ends_a_number_run():
    node = one("Transform { translation 0 0 0 #(send :locate 0 0 0) j7\n scale 1 2 3 }")
    assert node["translation"] == (0.0, 0.0, 0.0) and node["scale"] == (1.0, 2.0, 3.0)


@pytest.mark.parametrize("name", ["_", "a|b", "(x)", "a:b", "@at", "caf\u00e9", "x-1", "Z+"])
def test_identifier_characters(name):
    scene = vrmltools.parse(H + f"DEF {name} Group {{ }}")
    assert name in scene.defs


@pytest.mark.parametrize("bad", ["DEF 1a Group { }", "DEF -x Group { }", "DEF a.b Group { }"])
def test_identifiers_cannot_start_with_digit_sign_or_hold_a_dot(bad):
    with pytest.raises(VrmlSyntaxError):
        vrmltools.parse(H + bad)


def test_the_name_pattern_outside_the_parser_is_the_grammars_id():
    """X3D IDs read back and stream channel records are held to model.names.NAME: the
    names the parser itself takes, character for character (below U+0800 and a few more)."""
    from vrmltools.model.names import NAME

    grammar = (Path(__file__).resolve().parents[1] / "grammars" / "vrml97.lark").read_text()
    identifier = re.compile(re.search(r"^ID: /(.*)/$", grammar, re.M).group(1))
    for code in [*range(0x800), 0x2028, 0x3000, 0xFEFF, 0x1F600]:
        for text in (chr(code), "a" + chr(code)):
            assert bool(NAME.fullmatch(text)) == bool(identifier.fullmatch(text)), repr(text)


def test_strings_escape_only_quote_and_backslash():
    node = one('WorldInfo { title "a\\"b\\\\c\\nd" info [ "x", "multi\nline" ] }')
    assert node["title"] == 'a"b\\c\\nd'
    assert node["info"] == ["x", "multi\nline"]


def test_a_backslash_that_escapes_nothing_is_kept_and_warned_where_it_is():
    scene = vrmltools.parse(H + 'WorldInfo { info [ "ok \\\\", "caf\u00e9\n  x\\qy\\w" ] }')
    (node,) = scene.nodes
    assert node["info"] == ["ok \\", "caf\u00e9\n  x\\qy\\w"]
    assert all(type(s) is str for s in node["info"])  # no parser type leaks into the model
    (found,) = scene.diagnostics  # the first one of the string only
    assert (found.code, found.severity) == ("V205", "warning")
    assert (found.location.line, found.location.column) == (3, 4)
    assert '"\\q"' in found.message


def test_inline_script_code_keeps_its_own_backslashes_without_a_warning():
    scene = vrmltools.parse(H + "Script { url \"javascript: function f() { s = '\\n'; }\" }")
    assert scene.diagnostics == []
    assert "'\\n'" in scene.nodes[0]["url"][0]


def test_single_mf_value_without_brackets():
    node = one('WorldInfo { info "only" } ')
    assert node["info"] == ["only"]
    assert one("PositionInterpolator { key 0.5 }")["key"].tolist() == [0.5]


def test_sfimage_hex_pixels():
    image = one("PixelTexture { image 2 1 3 0xFF0000 0x00ff00 }")["image"]
    assert (image.width, image.height, image.components) == (2, 1, 3)
    assert image.pixels.tolist() == [0xFF0000, 0x00FF00]


def test_mixed_and_signed_pixels_read_as_one_at_a_time():
    image = one("PixelTexture { image 4 1 1 0xff 7, 0X0a # c\n 007 }")["image"]
    assert image.pixels.tolist() == [255, 7, 10, 7]  # 007: base 0 refuses it, the slow path not


# The NUMBERS terminal without its _HEXES loop: the general tail the loop must agree with.
_GENERAL_TAIL = re.compile(
    r"(?:[+-]?0[xX][0-9a-fA-F]+|[+\-.0-9](?:[0-9.+\-eE \t\r\n,]*[0-9.])?(?![xX]))"
    r"(?:(?:[ \t\r\n,]|#[^\n\r]*(?![^\n\r]))+"
    r"[+-]?(?:0[xX][0-9a-fA-F]+|(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?))*"
)
_PIECES = ["0x1F", "0Xa", "-0x2", "12", "-.5", "1e3", " ", ",", "\n", "# c\n", "x", "G", "DEF", "}"]


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from(_PIECES), min_size=1, max_size=12))
def test_hex_loop_takes_what_the_general_tail_takes(pieces: list[str]) -> None:
    text = "3 " + " ".join(pieces)
    numbers = next(t for t in vrml97_parser().terminals if t.name == "NUMBERS")
    ours = re.compile(numbers.pattern.to_regexp()).match(text)
    general = _GENERAL_TAIL.match(text)
    assert ours is not None and general is not None and ours.end() == general.end()


def test_layout_is_free():
    node = one("Shape\n{\nappearance\nAppearance{material Material{}}geometry Box{size 1 2 3}}")
    assert node["geometry"]["size"] == (1.0, 2.0, 3.0)


def test_keywords_as_names_are_flagged():
    # Lark's contextual lexer reads a keyword as a name where only a name can go; the
    # resolver then reports the reserved word.
    scene = vrmltools.parse(H + "DEF TRUE Group { }")
    assert [d.code for d in scene.diagnostics] == ["V314"]
    with pytest.raises(VrmlSyntaxError):
        vrmltools.parse(H + "Group { children [ DEF ] }")


def test_syntax_error_is_located_with_caret():
    with pytest.raises(VrmlSyntaxError) as caught:
        vrmltools.parse(H + "Group {\n  children [ Shape { ] \n}", "w.wrl")
    text = str(caught.value)
    assert text.startswith("w.wrl:3:22: error: unexpected ']'")
    assert text.splitlines()[2].index("^") == 4 + 21


def test_an_unexpected_token_is_named_by_its_kind_and_text():
    with pytest.raises(VrmlSyntaxError) as caught:
        vrmltools.parse(H + "DEF TS TimeSensor { }\nPositionInterpolator key [ 0 ] }", "w.wrl")
    assert str(caught.value).startswith("w.wrl:3:22: error: unexpected name 'key'; expected '{'")
    with pytest.raises(VrmlSyntaxError) as caught:
        vrmltools.parse(H + "Group 3", "w.wrl")
    assert "unexpected number '3'; expected '{'" in str(caught.value)


def test_unexpected_end_of_file():
    with pytest.raises(VrmlSyntaxError) as caught:
        vrmltools.parse(H + "Group { children [")
    assert caught.value.first.code == "V202"


def test_unterminated_string():
    with pytest.raises(VrmlSyntaxError) as caught:
        vrmltools.parse(H + 'WorldInfo { title "abc }\n')
    assert caught.value.first.code == "V203"


def test_value_reader_for_defaults():
    assert vrmltools.read_value("0 0 1 0", "SFRotation") == (0.0, 0.0, 1.0, 0.0)
    assert vrmltools.read_value('["WALK", "ANY"]', "MFString") == ["WALK", "ANY"]
    assert vrmltools.read_value("[]", "MFVec3f").shape == (0, 3)


def test_columns_count_characters_not_bytes():
    with pytest.raises(vrmltools.VrmlError) as caught:
        vrmltools.parse(H + 'WorldInfo { title "caf\u00e9 \u2013 \u65e5\u672c" info 1 }')
    diagnostic = caught.value.first
    assert diagnostic.location.column == 36  # the "1", counted in characters
    assert str(diagnostic).splitlines()[2].index("^") == 4 + 35

"""X3D XML attribute encodings of field values (ISO/IEC 19776-1 clause 5), as a mirrored pair.

``ENCODERS`` turns a typed value (see :mod:`vrmltools.model.scene`) into attribute text and
``DECODERS`` reads it back, both keyed by the field kind of :mod:`vrmltools.spec.fieldtypes`.
Numbers are written in the shortest form that reads back to the same double, tuples of an MF
value separated by ``", "``; SFBool is ``true``/``false``; MFString is a list of quoted strings
with ``\\"`` and ``\\\\`` escaped.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import numpy as np

from vrmltools.model.scene import Image
from vrmltools.spec.fieldtypes import FieldType
from vrmltools.syntax.values import ValueTypeError, image_of
from vrmltools.writers.numbers import format_float, format_floats

_QUOTED = re.compile(r'"((?:\\.|[^"\\])*)"')
_UNESCAPE = re.compile(r"\\(.)", re.DOTALL)
_POINT_ZERO = re.compile(r"\.0(?=,|$)")
_HEX_DIGITS = np.frombuffer(b"0123456789ABCDEF", np.uint8)
# From this many pixels on, an SFImage's hex is laid out by numpy; below it the fixed cost of
# the array passes is more than formatting each pixel costs.
VECTOR_MIN = 400


class DecodeError(ValueError):
    """An attribute's text does not fit the field's type; the message says why."""


# encoding ------------------------------------------------------------------------------


def quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _floats_text(values: np.ndarray | list[float], width: int) -> str:
    """Shortest round-trip text of each number; one ``repr`` of the whole list (C speed; the
    numpy digits of ``format_run`` measured slower on the many decimals of real worlds)."""
    flat = np.asarray(values, dtype=np.float64).ravel().tolist()
    if not flat:
        return ""
    text = repr(flat)[1:-1]
    if "n" in text:  # inf or nan: the careful path
        text = ", ".join(format_floats(flat))
    elif ".0" in text:
        text = _POINT_ZERO.sub("", text)
    if width <= 1:
        return text.replace(",", "")
    texts = text.split(", ")
    return ", ".join(map(" ".join, zip(*[iter(texts)] * width, strict=True)))


def _hex_text(pixels: np.ndarray, digits: int) -> str | None:
    """``0x`` and ``digits`` upper-case hex digits per pixel, space separated, from one byte
    matrix (None: a pixel needs more digits, or is negative)."""
    if pixels.min() < 0 or int(pixels.max()) >= 16**digits:
        return None
    values = pixels.astype(np.uint64)
    matrix = np.empty((values.size, digits + 3), np.uint8)
    matrix[:, 0], matrix[:, 1], matrix[:, -1] = ord("0"), ord("x"), ord(" ")
    for j in range(digits):
        shift = np.uint64(4 * (digits - 1 - j))
        matrix[:, 2 + j] = _HEX_DIGITS[(values >> shift) & np.uint64(15)]
    return matrix.tobytes()[:-1].decode("ascii")


def encode_bool(value: Any, ftype: FieldType) -> str:
    if ftype.multi:  # MFBool (X3D)
        return " ".join("true" if v else "false" for v in value)
    return "true" if value else "false"


def encode_int(value: Any, ftype: FieldType) -> str:
    if ftype.multi:
        return repr(np.asarray(value).ravel().tolist())[1:-1].replace(",", "")
    return str(int(value))


def encode_float(value: Any, ftype: FieldType) -> str:
    if ftype.multi:
        return _floats_text(value, ftype.width)
    if ftype.width == 1:  # SF values: without numpy's fixed cost
        return format_float(float(value))
    return " ".join(format_floats([float(v) for v in value]))


def encode_string(value: Any, ftype: FieldType) -> str:
    if ftype.multi:
        return " ".join(quote(s) for s in value)
    return str(value)


def encode_image(value: Image, ftype: FieldType) -> str:
    head = f"{value.width} {value.height} {value.components}"
    digits = 2 * max(value.components, 1)
    pixels = np.asarray(value.pixels)
    text = _hex_text(pixels, digits) if pixels.size >= VECTOR_MIN else None
    if text is None:
        return " ".join([head, *(f"0x{p:0{digits}X}" for p in pixels.tolist())])
    return head + " " + text


ENCODERS: dict[str, Callable[[Any, FieldType], str]] = {
    "bool": encode_bool,
    "int": encode_int,
    "float": encode_float,
    "string": encode_string,
    "image": encode_image,
}


def encode(value: Any, ftype: FieldType) -> str:
    return ENCODERS[ftype.kind](value, ftype)


# decoding ------------------------------------------------------------------------------


# what an X3D number may not be made of: Python's float() also takes "1_000" and digits of
# other scripts (and nan, inf: not finite), which X3D's number syntax (and VRML97's) does not
_NOT_NUMBER = re.compile(r"[^0-9eE+\-.,\s]")


def _numbers(text: str, dtype: type) -> np.ndarray:
    words = text.replace(",", " ").split()
    if "_" in text or not text.isascii():  # two C scans; the regex finds the word
        raise DecodeError(f"{_word_at(text, _NOT_NUMBER.search(text))!r} is not a number")
    try:
        values = np.array(words, dtype=np.float64)
    except ValueError:
        raise DecodeError("expected numbers") from None
    finite = np.isfinite(values)
    if not finite.all():
        raise DecodeError(f"{words[int(np.argmin(finite))][:20]!r} is not a number")
    return values.astype(dtype)


def _word_at(text: str, found: re.Match[str] | None) -> str:
    """The word (between spaces or commas) holding ``found``."""
    at = 0 if found is None else found.start()
    words = text.replace(",", " ")
    start = max(words.rfind(c, 0, at) for c in " \t\r\n")
    return words[start + 1 :].split(maxsplit=1)[0][:20]


def decode_bool(text: str, ftype: FieldType) -> Any:
    if ftype.multi:  # MFBool (X3D)
        single = FieldType("SFBool", "bool", 0, False)
        return [decode_bool(w, single) for w in text.replace(",", " ").split()]
    word = text.strip()
    if word in ("true", "TRUE"):
        return True
    if word in ("false", "FALSE"):
        return False
    raise DecodeError(f"expected true or false, found {word[:20]!r}")


_INTEGER = re.compile(r"[+-]?(?:0[xX][0-9a-fA-F]+|[0-9]+(?:\.0*)?(?:[eE]\+?[0-9]+)?)\Z")


def _int(token: str) -> int:
    if not _INTEGER.match(token):
        raise ValueError(token)
    if "x" in token or "X" in token:
        return int(token, 16)
    try:
        return int(token)
    except ValueError:
        number = float(token)  # the schema admits an exponent: 1e3
        if not number.is_integer():
            raise
        return int(number)


def decode_int(text: str, ftype: FieldType) -> Any:
    try:
        values = np.array([_int(t) for t in text.replace(",", " ").split()], dtype=np.int64)
    except (ValueError, OverflowError):
        raise DecodeError("expected integers") from None
    if ftype.multi:
        small = values.size == 0 or (values.min() >= -(2**31) and values.max() < 2**31)
        return values.astype(np.int32) if small else values
    if values.size != 1:
        raise DecodeError(f"expected one integer, found {values.size} numbers")
    return int(values[0])


def decode_float(text: str, ftype: FieldType) -> Any:
    values = _numbers(text, np.float64)
    if ftype.multi:
        if values.size % ftype.width:
            raise DecodeError(f"expected a multiple of {ftype.width} numbers")
        return values if ftype.width == 1 else values.reshape(-1, ftype.width)
    if values.size != ftype.width:
        raise DecodeError(f"expected {ftype.width} numbers, found {values.size}")
    return float(values[0]) if ftype.width == 1 else tuple(values.tolist())


def decode_string(text: str, ftype: FieldType) -> Any:
    if not ftype.multi:
        return text
    if not text.strip():
        return []
    items = [_UNESCAPE.sub(_escaped, m.group(1)) for m in _QUOTED.finditer(text)]
    if not items:  # a single unquoted string, as some writers leave it
        return [text]
    rest = _QUOTED.sub(" ", text).replace(",", " ").strip()
    if rest:  # an unclosed quote, or words between strings: they would be lost
        raise DecodeError(f"text outside the quoted strings: {rest[:40]!r}")
    return items


def _escaped(match: re.Match[str]) -> str:
    """``\\"`` and ``\\\\`` are the escapes; a backslash before anything else stays."""
    char = match.group(1)
    return char if char in '"\\' else match.group(0)


def odd_escape(text: str) -> str | None:
    """The first backslash pair in an MFString's quoted strings that escapes nothing."""
    for quoted in _QUOTED.finditer(text):
        for escape in _UNESCAPE.finditer(quoted.group(1)):
            if escape.group(1) not in '"\\':
                return escape.group(0)
    return None


def decode_image(text: str, ftype: FieldType) -> Any:
    try:
        return image_of(decode_int(text, FieldType("MFInt32", "int", 1, True)))
    except ValueTypeError as mistake:  # the VRML97 reader's rule
        raise DecodeError(str(mistake)) from None


DECODERS: dict[str, Callable[[str, FieldType], Any]] = {
    "bool": decode_bool,
    "int": decode_int,
    "float": decode_float,
    "string": decode_string,
    "image": decode_image,
}


def decode(text: str, ftype: FieldType) -> Any:
    decoder = DECODERS.get(ftype.kind)
    if decoder is None:  # SFNode / MFNode: child elements, never attribute text
        raise DecodeError("a node field takes child elements, not attribute text")
    return decoder(text, ftype)

"""X3D attribute encodings: decode(encode(value)) is the value, bit for bit, for every kind."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from vrmltools.model.scene import Image
from vrmltools.spec.fieldtypes import FIELD_TYPES
from vrmltools.x3d.encoding import VECTOR_MIN, DecodeError, decode, encode

FINITE = st.floats(allow_nan=False, allow_infinity=False)


@pytest.mark.parametrize("type_name", ["MFFloat", "MFVec2f", "MFVec3f", "MFRotation"])
@given(data=st.data())
def test_mf_floats_read_back_exactly(type_name, data):
    ftype = FIELD_TYPES[type_name]
    shape = (data.draw(st.integers(0, 20)),) + ((ftype.width,) if ftype.width > 1 else ())
    value = data.draw(arrays(np.float64, shape, elements=FINITE))
    assert np.array_equal(decode(encode(value, ftype), ftype), value)
    assert decode(encode(value, ftype), ftype).tobytes() == value.tobytes()  # -0 kept


@given(arrays(np.int32, st.integers(0, 30)))
def test_mf_int32_reads_back(value):
    ftype = FIELD_TYPES["MFInt32"]
    assert np.array_equal(decode(encode(value, ftype), ftype), value)


@given(st.lists(st.text()))
def test_mf_strings_read_back(value):
    ftype = FIELD_TYPES["MFString"]
    assert decode(encode(value, ftype), ftype) == value


@given(st.tuples(FINITE, FINITE, FINITE, FINITE), st.booleans(), FINITE)
def test_sf_values_read_back(rotation, flag, number):
    assert (
        decode(encode(rotation, FIELD_TYPES["SFRotation"]), FIELD_TYPES["SFRotation"]) == rotation
    )
    assert decode(encode(flag, FIELD_TYPES["SFBool"]), FIELD_TYPES["SFBool"]) is flag
    assert encode(flag, FIELD_TYPES["SFBool"]) in ("true", "false")
    assert decode(encode(number, FIELD_TYPES["SFTime"]), FIELD_TYPES["SFTime"]) == number


def test_mfstring_is_a_quoted_list_with_escapes():
    assert encode(['a "b"', "c\\d"], FIELD_TYPES["MFString"]) == '"a \\"b\\"" "c\\\\d"'


@pytest.mark.parametrize(
    ("text", "type_name"), [("1 2", "SFVec3f"), ("yes", "SFBool"), ("x", "MFInt32")]
)
def test_bad_text_is_a_decode_error(text, type_name):
    with pytest.raises(DecodeError):
        decode(text, FIELD_TYPES[type_name])


@pytest.mark.parametrize("components", [0, 1, 2, 3, 4])
@pytest.mark.parametrize("count", [1, VECTOR_MIN - 1, VECTOR_MIN, 3 * VECTOR_MIN])
def test_sfimage_hex_is_per_pixel_formatting(components, count):
    """The numpy layout of long images gives what formatting each pixel gives."""
    digits = 2 * max(components, 1)
    rng = np.random.default_rng(components * 1000 + count)
    pixels = rng.integers(0, min(16**digits, 2**32), count).astype(np.uint32)
    pixels[-1] = min(16**digits, 2**32) - 1
    text = encode(Image(count, 1, components, pixels), FIELD_TYPES["SFImage"])
    expected = [f"{count} 1 {components}", *(f"0x{p:0{digits}X}" for p in pixels.tolist())]
    assert text == " ".join(expected)
    assert decode(text, FIELD_TYPES["SFImage"]) == Image(count, 1, components, pixels)


def test_sfimage_pixel_wider_than_its_components_keeps_its_digits():
    pixels = np.full(VECTOR_MIN, 0x1FF, np.uint32)
    assert encode(Image(VECTOR_MIN, 1, 1, pixels), FIELD_TYPES["SFImage"]).split()[3] == "0x1FF"

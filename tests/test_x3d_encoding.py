"""X3D attribute encodings: decode(encode(value)) is the value, bit for bit, for every kind."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from vrmltools.spec.fieldtypes import FIELD_TYPES
from vrmltools.x3d.encoding import DecodeError, decode, encode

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

"""The vectorised number writer gives exactly the text of the per-number path."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from vrmltools import Image, Scene, parse
from vrmltools.spec.fieldtypes import FIELD_TYPES
from vrmltools.writers.numbers import decimal_digits, format_float, format_run, format_runs
from vrmltools.writers.vrml97 import INDENT, PER_LINE, _wrap, iter_dump, sf_image

# values as VRML files hold them: short decimals, plus every awkward double
decimals = st.builds(lambda m, k: m / 10**k, st.integers(-(10**9), 10**9), st.integers(0, 9))
awkward = st.floats(allow_nan=False, width=64) | st.sampled_from([-0.0, 1e-5, 1e15, 1e300])
floats = decimals | awkward


def slow_run(values: np.ndarray, width: int, indent: str) -> str:
    texts = [format_float(v) for v in values.ravel().tolist()]
    items = [" ".join(texts[i : i + width]) for i in range(0, len(texts), width)]
    return _wrap(items, width, indent)


@settings(max_examples=300, deadline=None)
@given(
    st.integers(1, 4).flatmap(
        lambda w: st.tuples(st.just(w), st.lists(st.tuples(*[floats] * w), min_size=9, max_size=60))
    )
)
def test_floats_read_as_repr_writes_them(case: tuple[int, list[tuple[float, ...]]]) -> None:
    width, rows = case
    values = np.array(rows, dtype=np.float64).reshape(len(rows), width)
    fast = "[\n" + format_run(values, width, PER_LINE[width], INDENT) + "\n]"
    assert fast == slow_run(values, width, "")


@given(hnp.arrays(np.int64, st.integers(9, 80), elements=st.integers(-(2**31), 2**31 - 1)))
def test_ints_read_as_str_writes_them(values: np.ndarray) -> None:
    fast = "[\n" + format_run(values, 1, PER_LINE[1], INDENT) + "\n]"
    assert fast == _wrap([str(v) for v in values.tolist()], 1, "")


@given(floats)
def test_every_written_number_reads_back_exactly(value: float) -> None:
    text = format_run(np.array([value]), 1, 1, "")
    assert float(text) == value
    assert text == format_float(value)


def test_values_repr_writes_with_an_exponent_are_special() -> None:
    _, _, special = decimal_digits(np.array([1e-5, 0.0001, 0.5, 1e16, np.inf, 0.1 + 0.2]))
    assert special.tolist() == [True, False, False, True, True, True]


def _long_world(title: str) -> str:
    points = " ".join(f"{i * 0.25} {-i} {i / 8}" for i in range(5000))
    return (
        "#VRML V2.0 utf8\n"
        f'WorldInfo {{ title "{title}" }}\n'
        f"Shape {{ geometry PointSet {{ coord Coordinate {{ point [ {points} ] }} }} }}\n"
    )


def test_long_lists_stream_out_in_pieces_and_read_back() -> None:
    scene = parse(_long_world("big"))
    pieces = list(iter_dump(scene))
    assert len(pieces) > 1  # the 15 000 numbers were formatted as they went out
    again = parse("".join(pieces))
    assert np.array_equal(again.nodes[1]["geometry"]["coord"]["point"], _points(scene))


def test_a_nul_in_a_string_does_not_confuse_the_stream() -> None:
    scene = parse(_long_world("big"))
    scene.nodes[0].fields["title"] = "a\0b"  # set through the API: a NUL inside a string
    text = "".join(iter_dump(scene))
    assert '"a\0b"' in text
    assert np.array_equal(parse(text).nodes[1]["geometry"]["coord"]["point"], _points(scene))


def _points(scene: Scene) -> np.ndarray:
    return np.asarray(scene.nodes[1]["geometry"]["coord"]["point"])


run_cases = st.lists(
    st.one_of(
        st.integers(1, 4).flatmap(
            lambda w: st.tuples(
                hnp.arrays(np.float64, st.tuples(st.integers(0, 40), st.just(w)), elements=floats),
                st.just(w),
            )
        ),
        st.tuples(
            hnp.arrays(np.int64, st.integers(0, 40), elements=st.integers(-(2**31), 2**31)),
            st.just(1),
        ),
    ),
    max_size=12,
)


@settings(max_examples=200, deadline=None)
@given(run_cases, st.sampled_from(["", "  ", "      "]))
def test_runs_formatted_together_read_as_one_by_one(
    cases: list[tuple[np.ndarray, int]], indent: str
) -> None:
    runs = [(values, width, PER_LINE[width], indent) for values, width in cases]
    assert list(format_runs(runs)) == [format_run(*run) for run in runs]


@given(
    st.integers(0, 4).flatmap(
        lambda c: st.tuples(
            st.just(c),
            hnp.arrays(np.uint32, st.integers(1, 30), elements=st.integers(0, 2**32 - 1)),
        )
    )
)
def test_hex_pixels_read_as_one_at_a_time(case: tuple[int, np.ndarray]) -> None:
    components, pixels = case
    digits = 2 * max(components, 1)
    image = Image(pixels.size, 1, components, pixels)
    slow = " ".join(f"0x{p:0{digits}X}" for p in pixels.tolist())
    assert sf_image(image, FIELD_TYPES["SFImage"]) == f"{pixels.size} 1 {components} {slow}"

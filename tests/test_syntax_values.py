"""Typing raw values: the all-at-once integer reader agrees with one number at a time."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from vrmltools.syntax.values import run_ints

numbers = st.one_of(
    st.integers(-(2**40), 2**40).map(str),
    st.integers(-(2**40), 2**40).map(lambda v: f"{'-' if v < 0 else ''}0x{abs(v):X}"),
    st.sampled_from(["007", "1.5", "1e3", "+5", "-0", "0X0f", "0xFFFFFFFFFFFFFFFFFFFF"]),
)


def one_at_a_time(text: str) -> np.ndarray | None:
    try:
        ints = [int(t, 16) if "x" in t or "X" in t else int(t) for t in text.split()]
        return np.array(ints, dtype=np.int64)
    except (ValueError, OverflowError):
        return None


@given(st.lists(numbers, max_size=20), st.sampled_from([" ", "\n", "  \t"]))
def test_run_ints_reads_what_int_reads(words: list[str], sep: str) -> None:
    text = sep.join(words)
    fast, slow = run_ints(text), one_at_a_time(text)
    if fast is not None:  # None: the caller reads one at a time
        assert slow is not None and fast.dtype == slow.dtype and fast.tolist() == slow.tolist()

"""Hostile input: truncations, byte flips and token deletions of corpus files end in a located
VrmlError or a scene -- never another exception, never a hang."""

from __future__ import annotations

import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import vrmltools
from corpus import vrml97_files
from vrmltools.errors import VrmlError

SMALL = sorted(
    (e for e in vrml97_files() if e.gzip == "no" and e.path.stat().st_size < 20_000),
    key=lambda e: e.rel,
)
pytestmark = pytest.mark.skipif(not SMALL, reason="../shared/corpus is absent")
SEEDS = [e.path.read_bytes() for e in SMALL]
LIMIT_S = 3.0  # "no input runs longer than a few seconds"


def attempt(data: bytes) -> None:
    start = time.perf_counter()
    try:
        scene = vrmltools.parse(data, "fuzz.wrl")
    except VrmlError as error:
        assert error.diagnostics and all(d.location is not None for d in error.diagnostics)
        assert str(error).startswith("fuzz.wrl")
    else:
        vrmltools.dump(scene)  # whatever was read can be written
    assert time.perf_counter() - start < LIMIT_S


seed = st.sampled_from(SEEDS) if SEEDS else st.just(b"")
common = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@common
@given(seed, st.floats(0, 1))
def test_truncations(data, fraction):
    attempt(data[: int(len(data) * fraction)])


@common
@given(seed, st.lists(st.tuples(st.floats(0, 1), st.integers(0, 255)), min_size=1, max_size=8))
def test_byte_flips(data, flips):
    buffer = bytearray(data)
    for where, value in flips:
        if buffer:
            buffer[min(int(where * len(buffer)), len(buffer) - 1)] = value
    attempt(bytes(buffer))


@common
@given(seed, st.lists(st.floats(0, 1), min_size=1, max_size=6))
def test_token_deletions(data, wheres):
    tokens = data.split(b" ")
    for where in wheres:
        if len(tokens) > 1:
            del tokens[min(int(where * len(tokens)), len(tokens) - 1)]
    attempt(b" ".join(tokens))


@common
@given(st.binary(max_size=400))
def test_arbitrary_bytes_after_a_header(junk):
    attempt(b"#VRML V2.0 utf8\n" + junk)


def test_deep_nesting_is_refused_or_read_not_crashed():
    attempt(b"#VRML V2.0 utf8\n" + b"Group { children [ " * 3000 + b"] }" * 3000)

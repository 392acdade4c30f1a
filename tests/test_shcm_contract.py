"""The culling contract, for paper mode and our method, over random packets and budgets:
edge frames kept, kept frames a subset of the input, budget met whenever the empty packet
fits (BudgetError otherwise), channels dropped only when edge frames alone are over
(except with rd's early drops, which trade a channel against frames), and the same answer
every time and for any input order."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shcm_strategies import packets

from vrmltools.shcm import DROPPED, BudgetError, SimpleSizeModel, apply_cull, paper_cull, rd_cull
from vrmltools.shcm.quantize import CodedSizeModel, Coding
from vrmltools.shcm.types import edges


def plain_callable(channels):
    """A size model that is only a callable (no per-channel methods)."""
    return 80 + sum(40 + c.n * (16 + 24 * c.width) for c in channels)


MODELS = [
    SimpleSizeModel(),
    plain_callable,
    CodedSizeModel(Coding(), packet_header_bits=64, channel_header_bits=24),
    CodedSizeModel(Coding(rotation_bits=8, vector_bits=None, frame_rate=None, constants=False)),
]


def cull(method, channels, model, budget, seed):
    early = method == "rd-early"
    if method == "paper":
        priorities = {c.id: float((c.id * 7 + seed) % 5) for c in channels}
        return paper_cull(channels, priorities, model, budget)
    weights = {c.id: float((c.id * 3 + seed) % 4) for c in channels}
    return rd_cull(channels, model, budget, weights, dynamic=bool(seed % 2), early_drops=early)


@pytest.mark.parametrize("method", ["paper", "rd", "rd-early"])
@settings(max_examples=120, deadline=None)
@given(
    channels=packets(),
    share=st.one_of(st.floats(0.0, 1.1), st.floats(0.7, 1.0)),
    model=st.sampled_from(MODELS),
    seed=st.integers(0, 9),
)
def test_culling_contract(method, channels, share, model, seed):
    empty, full = model([]), model(channels)
    edges_only = model([c.subset(edges(c.n)) for c in channels])
    budget = int(empty + share * (full - empty)) - (1 if share == 0.0 and seed == 0 else 0)
    if budget < empty:
        with pytest.raises(BudgetError):
            cull(method, channels, model, budget, seed)
        return
    result = cull(method, channels, model, budget, seed)
    assert set(result) == {c.id for c in channels}
    for c in channels:
        kept = result[c.id]
        if kept == DROPPED:
            # early drops trade a whole channel against frames elsewhere, by design
            assert method == "rd-early" or edges_only > budget, "dropped though edges fit"
            continue
        assert list(kept) == sorted(set(kept)) and set(kept) <= set(range(c.n))
        assert set(edges(c.n)) <= set(kept)
    assert model(apply_cull(channels, result)) <= budget
    assert cull(method, channels, model, budget, seed) == result
    assert cull(method, channels[::-1], model, budget, seed) == result


@settings(max_examples=40, deadline=None)
@given(channels=packets(), share=st.floats(0.3, 1.0))
def test_additive_models_are_measured_the_same_way_as_callables(channels, share):
    model = SimpleSizeModel()
    as_callable = lambda cs: model(cs)  # noqa: E731
    budget = int(model([]) + share * (model(channels) - model([])))
    for early in (False, True):
        fast = rd_cull(channels, model, budget, early_drops=early)
        assert rd_cull(channels, as_callable, budget, early_drops=early) == fast
    priorities = {c.id: float(c.id % 3) for c in channels}
    assert paper_cull(channels, priorities, model, budget) == paper_cull(
        channels, priorities, as_callable, budget
    )

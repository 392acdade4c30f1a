"""Python's cycle collector held off while a reader or writer builds a world, and while a
world is split into its stream and the stream written.

Reading a world makes hundreds of thousands of objects that all live on (nodes, fields,
tokens, locations), and the collector walks every one of them again and again as they pile
up, finding nothing: on a structure-heavy 1.4 MB world (22,000 nodes) its passes took a
third of the read.  Splitting walks them again, with the packets and culls it makes: in
the guarded paper-scene split at three rates, 125-165 ms of full passes, 8% of it.
What these stages throw away is freed when its last reference goes, so nothing waits for
the collector; it runs again, as it was, once the stage returns.
"""

from __future__ import annotations

import functools
import gc
from collections.abc import Callable
from typing import ParamSpec, TypeVar

P = ParamSpec("P")
R = TypeVar("R")


def collector_paused(stage: Callable[P, R]) -> Callable[P, R]:
    """``stage`` run with the cycle collector off (left off if it was off already)."""

    @functools.wraps(stage)
    def paused(*args: P.args, **kwargs: P.kwargs) -> R:
        was_on = gc.isenabled()
        try:  # disabled inside: a signal between the two would leave it off
            gc.disable()
            return stage(*args, **kwargs)
        finally:
            if was_on:
                gc.enable()

    return paused

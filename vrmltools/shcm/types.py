"""The neutral data interface between packets and the culling methods.

A packet's content is a list of :class:`ChannelFrames`; frames ``0`` and ``n - 1`` are the
packet's two edge frames and are never removed.  A culling method returns a
:data:`CullResult`: for each channel id the sorted kept frame indices (always containing
``0`` and ``n - 1``) or :data:`DROPPED`.  Sizes come from a caller-supplied
:data:`SizeBits` callable (the stream format knows its own framing);
:class:`SimpleSizeModel` is a plain stand-in for tests.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np

Kind = Literal["rotation", "vector", "scalar"]
KINDS: tuple[str, ...] = ("rotation", "vector", "scalar")
_FIXED_WIDTH = {"rotation": 4, "scalar": 1}  # SFRotation x y z angle; SFFloat

DROPPED: Literal["dropped"] = "dropped"
Kept = tuple[int, ...] | Literal["dropped"]
CullResult = dict[int, Kept]


@dataclass(frozen=True, eq=False)
class ChannelFrames:
    """One channel's frames inside one packet.

    ``times`` (n,) seconds, non-decreasing; ``values`` (n, width): SFRotation axis-angle
    ``(x, y, z, angle)`` for ``"rotation"``, any width for ``"vector"`` (position, scale,
    colour, coordinates, normals), width 1 for ``"scalar"``.
    """

    id: int
    kind: Kind
    times: np.ndarray
    values: np.ndarray

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=np.float64)
        values = np.asarray(self.values, dtype=np.float64)
        if values.ndim == 1:
            values = values[:, None]
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)
        _check(self)

    # cached (the arrays never change): culling asks for these tens of thousands of times
    @functools.cached_property
    def n(self) -> int:
        return int(self.times.shape[0])

    @functools.cached_property
    def width(self) -> int:
        return int(self.values.shape[1])

    def subset(self, kept: Sequence[int]) -> ChannelFrames:
        """The channel with only the frames ``kept`` (sorted indices)."""
        index = np.asarray(kept, dtype=np.intp)
        if index.size == 0 or index[0] != 0 or index[-1] != self.n - 1:
            raise ValueError(f"channel {self.id}: a subset keeps both edge frames")
        if np.any(np.diff(index) <= 0):
            raise ValueError(f"channel {self.id}: kept frames must be sorted and distinct")
        return self._take(index)

    def _take(self, index: np.ndarray) -> ChannelFrames:
        # a subset of a checked channel needs no new checks (culling makes thousands)
        out = object.__new__(ChannelFrames)
        for name, value in (
            ("id", self.id),
            ("kind", self.kind),
            ("times", self.times[index]),
            ("values", self.values[index]),
        ):
            object.__setattr__(out, name, value)
        return out


def _check(channel: ChannelFrames) -> None:
    where = f"channel {channel.id}"
    if channel.kind not in KINDS:
        raise ValueError(f"{where}: kind {channel.kind!r} is not one of {KINDS}")
    if channel.times.ndim != 1 or channel.n < 1:
        raise ValueError(f"{where}: times must be a non-empty 1-d array")
    if channel.values.ndim != 2 or channel.values.shape[0] != channel.n:
        raise ValueError(f"{where}: values must have shape (n, width) with n = {channel.n}")
    width = _FIXED_WIDTH.get(channel.kind)
    if width is not None and channel.width != width:
        raise ValueError(f"{where}: a {channel.kind} channel has width {width}")
    # array methods, not np.any(np.diff(...)): a stream culls thousands of these a second
    if (channel.times[1:] < channel.times[:-1]).any():
        raise ValueError(f"{where}: times must be non-decreasing")
    if not (np.isfinite(channel.times).all() and np.isfinite(channel.values).all()):
        raise ValueError(f"{where}: times and values must be finite")


def channels_of(
    ids: Sequence[int],
    kinds: Sequence[Kind],
    times: np.ndarray,
    sizes: Sequence[int],
    values: Sequence[np.ndarray],
) -> list[ChannelFrames]:
    """The :class:`ChannelFrames` of blocks whose ``times`` lie end to end in one float64
    array (``sizes`` each), checked together: a packet's blocks in a few numpy passes,
    not a dozen calls each.  Should any check fail, each block is made on its own, which
    raises the error naming its channel."""
    ends = np.cumsum(np.asarray(sizes, dtype=np.intp))
    starts = ends - sizes
    if not _fine(kinds, times, values, sizes, starts):
        parts = np.split(times, ends[:-1]) if len(sizes) else []
        return [ChannelFrames(*c) for c in zip(ids, kinds, parts, values, strict=True)]
    out = []
    for id, kind, a, b, v in zip(ids, kinds, starts.tolist(), ends.tolist(), values, strict=True):
        mine = object.__new__(ChannelFrames)
        # the fields, and the cached ``n`` and ``width`` known already, in one update
        mine.__dict__.update(
            id=id, kind=kind, times=times[a:b], values=v, n=b - a, width=v.shape[1]
        )
        out.append(mine)
    return out


def _fine(
    kinds: Sequence[Kind],
    times: np.ndarray,
    values: Sequence[np.ndarray],
    sizes: Sequence[int],
    starts: np.ndarray,
) -> bool:
    """Whether every block passes :func:`_check` as it is (values float64 (n, width))."""
    if not len(sizes):
        return True
    if times.dtype != np.float64 or times.ndim != 1 or len(times) != sum(sizes):
        return False
    for kind, v, n in zip(kinds, values, sizes, strict=True):
        if kind not in KINDS or n < 1 or v.dtype != np.float64 or v.ndim != 2:
            return False
        if v.shape[0] != n or _FIXED_WIDTH.get(kind, v.shape[1]) != v.shape[1]:
            return False
    falls = times[1:] < times[:-1]
    falls[starts[1:] - 1] = False  # from one block's last time to the next block's first
    if falls.any() or not np.isfinite(times).all():
        return False
    return bool(np.isfinite(np.concatenate([v.ravel() for v in values])).all())


def check_packet(channels: Sequence[ChannelFrames]) -> None:
    """Channel ids must be unique within a packet (they name the channels in a result)."""
    ids = [c.id for c in channels]
    if len(ids) != len(set(ids)):
        raise ValueError(f"channel ids used twice in one packet: {sorted(ids)}")


SizeBits = Callable[[Sequence[ChannelFrames]], int]


@runtime_checkable
class AdditiveSize(Protocol):
    """A size model whose packet size is ``empty_bits() + sum(channel_bits(c))``.

    Optional: a model that also offers these two methods lets culling measure each
    channel subset once instead of the whole packet per probe (much faster)."""

    def __call__(self, channels: Sequence[ChannelFrames]) -> int: ...

    def empty_bits(self) -> int: ...

    def channel_bits(self, channel: ChannelFrames) -> int: ...


@runtime_checkable
class CountedSize(AdditiveSize, Protocol):
    """An additive size model in which a channel's bits depend only on how many of its
    frames are kept, not which: ``count_bits(channel, counts)`` is, for each count ``m``,
    ``channel_bits`` of any ``m`` of the channel's frames (edges included).

    Optional: culling then sizes every state of a removal schedule at once instead of
    building and measuring channel subsets."""

    def count_bits(self, channel: ChannelFrames, counts: np.ndarray) -> np.ndarray: ...


class BudgetError(ValueError):
    """Even a packet with every channel dropped is over the budget (the rate is too low
    for the packet framing itself)."""

    def __init__(self, budget_bits: int, empty_bits: int) -> None:
        self.budget_bits = budget_bits
        self.empty_bits = empty_bits
        super().__init__(
            f"a budget of {budget_bits} bits is below the {empty_bits} bits of an empty packet"
        )


def edges(n: int) -> tuple[int, ...]:
    """The edge frames of a channel of ``n`` frames."""
    return (0,) if n == 1 else (0, n - 1)


def apply_cull(channels: Sequence[ChannelFrames], result: CullResult) -> list[ChannelFrames]:
    """The packet after culling: kept frames only, dropped channels left out, input order."""
    out = []
    for channel in channels:
        kept = result[channel.id]
        if kept != DROPPED:
            full = len(kept) == channel.n
            out.append(channel if full else channel._take(np.asarray(kept, dtype=np.intp)))
    return out


def full_result(channels: Sequence[ChannelFrames]) -> CullResult:
    """Every frame of every channel kept."""
    return {c.id: tuple(range(c.n)) for c in channels}


@dataclass(frozen=True)
class SimpleSizeModel:
    """A stand-in framing for tests: fixed bits per packet and per channel, then per frame
    ``time_bits`` plus ``value_bits`` per value (so a rotation frame costs ``32 + 4 * 32``)."""

    packet_header_bits: int = 96
    channel_header_bits: int = 48
    time_bits: int = 32
    value_bits: int = 32

    def __call__(self, channels: Sequence[ChannelFrames]) -> int:
        return self.empty_bits() + sum(self.channel_bits(c) for c in channels)

    def empty_bits(self) -> int:
        return self.packet_header_bits

    def channel_bits(self, channel: ChannelFrames) -> int:
        return self.channel_header_bits + channel.n * (
            self.time_bits + channel.width * self.value_bits
        )

    def count_bits(self, channel: ChannelFrames, counts: np.ndarray) -> np.ndarray:
        per_frame = self.time_bits + channel.width * self.value_bits
        return self.channel_header_bits + np.asarray(counts, dtype=np.int64) * per_frame


def size_of(channels: Sequence[ChannelFrames], result: CullResult, size_bits: SizeBits) -> int:
    """The size of the culled packet by the caller's model."""
    return int(size_bits(apply_cull(channels, result)))


def ordered_ids(priorities: Mapping[int, float], channels: Sequence[ChannelFrames]) -> list[int]:
    """Channel ids from the lowest priority up; ties broken by channel id."""
    missing = [c.id for c in channels if c.id not in priorities]
    if missing:
        raise ValueError(f"no priority given for channels {missing}")
    return sorted((c.id for c in channels), key=lambda i: (priorities[i], i))

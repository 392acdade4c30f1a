"""The guard of ``split --rate``: one character's worst joint error held to a limit.

rd spends a packet's bits where the summed visual error is least, so the character nearest
the viewpoint can still have a bad second: shoulder, elbow and wrist each a little off at
once.  The maximum builds along the chain, and per-channel costs cannot see that
(``docs/shcm.md``).  The guard closes the loop instead.  It culls the stream as usual, then
for each level in turn:

1. it decodes the level from its packets as written (quantized, as a player would) and
   poses the guarded Humanoid's Joints by forward kinematics at every frame;
2. in each packet where some Joints are over the limit, it multiplies the rd weights of the
   chains that move them (each such Joint and every Joint above it) by ``e^0.5``, a
   ``+0.5`` hand correction of their Final Priority, and culls that packet again at that
   level alone;
3. it repeats, at most :data:`ROUNDS` times; a packet still over then goes as the best cut
   a round made of it (the one whose worst Joint was least), and a warning names the
   packets still over.

The rounds never drop a channel that the packet's first cull sends: its drop is ordered
after every other key, and the first cull's channels fit the budget with every removal
their own greedies make, down to their edge frames (the first cull took no more).  So
the guard takes frames from the other characters, never a whole limb.  Where the budget
is short it holds what it can, at a cost to the others that grows as the budget shrinks
(``docs/shcm.md``).

Each level is guarded on its own: its corrections come from its own errors, so a level
within the limit keeps its packets and the other rates asked for change nothing in it.
Every packet still fits its budget, since this is the same culling with other weights.
So the levels are guarded side by side, in ``RateOptions.jobs`` processes
(:mod:`vrmltools.stream.fanout`), dealt by :func:`level_shares` lowest rate first (it has
the most rounds, and this process takes it) to the process with the least guessed work.
The first cull is :func:`~vrmltools.stream.cull.cull_stream`'s, made by the same
:class:`~vrmltools.stream.cull.Reculls` as the rounds, so the packets culled in this
process keep their size models and greedies for them (and forked guards inherit them; the
time it saves is in ``docs/shcm.md``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from vrmltools.anim.channels import Channel
from vrmltools.anim.diff import animated_fields, world_positions
from vrmltools.errors import Diagnostic
from vrmltools.hanim.discovery import Part, collect_humanoid, role_of
from vrmltools.model.scene import Node, Scene
from vrmltools.shcm.scene import ScenePriorities
from vrmltools.stream.cull import Importance, RateOptions, Reculls, cull_stream, worth_jobs
from vrmltools.stream.fanout import Outcome, fan_out
from vrmltools.stream.packets import (
    QUANTIZED,
    DataPacket,
    Frames,
    Level,
    Stream,
    channels_from_packets,
)
from vrmltools.stream.qcode import PacketTime
from vrmltools.stream.qread import body_frames, read_body
from vrmltools.stream.qwrite import encode_bodies

ROUNDS = 8  # the paper scene: 5 hold the nearest one to 5 cm at 10 kbit/s, 8 not all at 6k
Fields = dict[tuple[int, str], np.ndarray]  # (node id, field) -> values at each sample

STEP = 0.5  # each round's correction of Final Priority: weights times e^0.5


class GuardError(ValueError):
    """``--max-error`` or ``--guard`` cannot be applied to this scene (a usage mistake)."""


@dataclass(frozen=True, eq=False)
class Guarded:
    """The guarded Humanoid: its node, its Joints' DEF names, its channels' numbers and,
    per Joint, the channels of the chain from the root down to it (what moves it)."""

    node: Node
    joints: tuple[str, ...]
    channels: frozenset[int]
    chains: dict[str, frozenset[int]]

    @property
    def name(self) -> str:
        """How warnings name it: its DEF name, else its H-Anim ``name``, else its type."""
        name = self.node.get("name", "")
        return self.node.name or (name if name and isinstance(name, str) else self.node.type)


def guarded_humanoid(
    scene: Scene, channels: Sequence[Channel], ranks: ScenePriorities, name: str | None
) -> Guarded:
    """The Humanoid named ``name`` (a DEF), else the one nearest the viewpoint in the first
    packet; only one with animated Joints can be guarded."""
    found = []
    for node in scene.walk(unique=True):
        if role_of(node.spec) != "Humanoid":
            continue
        parts = [p for p in collect_humanoid(node).parts if p.role == "Joint" and p.node.name]
        roots = {p.node.name for p in parts if p.parent_joint is None}
        mine = [i for i, seat in enumerate(ranks.seats) if seat.anchor in roots]
        found.append((node, parts, mine))
    if name is not None:
        found = [f for f in found if f[0].name == name]
        if not found:
            raise GuardError(f"--guard {name}: the scene has no Humanoid of that name")
    found = [f for f in found if f[1] and f[2]]
    if not found:
        where = f"Humanoid {name}" if name else "scene"
        raise GuardError(f"the guard: the {where} has no animated H-Anim Joints to guard")
    node, parts, mine = min(found, key=lambda f: ranks.distances[0, f[2]].min())
    own = [channels[i] for i in mine]
    return Guarded(
        node,
        tuple(str(p.node.name) for p in parts),
        frozenset(c.number for c in own),
        _chains(parts, own),
    )


def _chains(parts: Sequence[Part], channels: Sequence[Channel]) -> dict[str, frozenset[int]]:
    """Each Joint's DEF name to the channels of it and of every Joint above it."""
    own: dict[str, set[int]] = {}
    for c in channels:
        own.setdefault(c.object, set()).add(c.number)
    out = {}
    for part in parts:
        chain: set[int] = set()
        above: Part | None = part
        while above is not None:
            chain |= own.get(str(above.node.name), set())
            above = above.parent_joint
        out[str(part.node.name)] = frozenset(chain)
    return out


def guarded_cull(
    scene: Scene,
    channels: Sequence[Channel],
    stream: Stream,
    options: RateOptions,
    ranks: ScenePriorities,
    precision: Importance | None,
) -> tuple[list[DataPacket], list[Diagnostic]]:
    """:func:`~vrmltools.stream.cull.cull_stream` of ``stream``'s packets with the guard of
    ``options.max_error`` (the module notes); ``scene`` is the world before stripping,
    ``channels`` its channels as extracted, and ``ranks`` their priorities."""
    if options.method != "rd":
        raise GuardError(
            "the guard (--max-error, --guard) is for --method rd: paper mode is section 3.2 "
            "as written"
        )
    packets = [p for p in stream.packets if isinstance(p, DataPacket)]
    rows = {c.number: c for c in stream.channels}
    try:
        target = guarded_humanoid(scene, channels, ranks, options.guard)
        errors = _PacketErrors(scene, channels, stream, target, options)
    except GuardError:
        if options.guard_required or options.guard is not None:
            raise  # asked for: a scene with nothing to guard is a mistake then
        return list(cull_stream(packets, rows, options, ranks.weights, precision)), []
    levels = options.levels()
    reculls = Reculls(packets, rows, levels[0], precision, options)  # every level's, as in split

    def first(start: int, stop: int) -> Outcome:  # cull_stream's cull, its work kept here
        return Outcome(reculls.cull(range(start, stop), ranks.weights, levels))

    jobs = worth_jobs(packets, options.jobs)
    runs = fan_out(first, len(packets), jobs)
    culled = [packet for outcome in runs for packet in outcome.packets]
    # the lowest rate first: its warning first, and it has the most to redo
    shares = level_shares(sorted(levels, key=_by_rate), jobs)

    def guard(first: int, stop: int) -> Outcome:  # the packets its rounds changed alone
        out: list[DataPacket] = []
        places: list[int] = []
        missed: list[Diagnostic] = []
        of_levels: list[int] = []  # each warning's level
        for level in sorted(itertools.chain(*shares[first:stop]), key=_by_rate):
            mine, over = _guard_level(culled, level, errors, reculls, ranks, target)
            for i, packet in enumerate(mine):
                at = i * len(levels) + level.level  # a time's levels side by side
                if packet is not culled[at]:
                    out.append(packet)
                    places.append(at)
            notes = _warning(over, target, options, level.level, packets)
            missed.extend(notes)
            of_levels.extend([level.level] * len(notes))
        return Outcome(out, tuple(missed), tuple(places), tuple(of_levels))

    parts = fan_out(guard, len(shares), len(shares))
    for outcome in parts:
        for at, packet in zip(outcome.places, outcome.packets, strict=True):
            culled[at] = packet
    notes = [(k, n) for o in parts for k, n in zip(o.order, o.notes, strict=True)]
    return culled, [note for _, note in sorted(notes, key=lambda kn: _by_rate(levels[kn[0]]))]


def _by_rate(level: Level) -> tuple[float, int]:
    return level.parameter, level.level


def level_shares(order: list[Level], jobs: int) -> list[list[Level]]:
    """``order``'s levels dealt to ``jobs`` processes for their rounds, the slowest first
    to the least loaded (each process's share in ``order``): a level's rounds take longer
    the lower its rate, as more of its packets are over, so the time of each is guessed as
    ``1 / rate^2`` (on the paper scene 6, 8 and 10 kbit/s took 0.75, 0.44 and 0.22 s, 14 to
    40 kbit/s a check of about 0.06 s each)."""
    loads = [0.0] * max(1, min(jobs, len(order)))
    shares: list[list[Level]] = [[] for _ in loads]
    for level in order:  # lowest rate first
        k = loads.index(min(loads))
        shares[k].append(level)
        loads[k] += 1.0 / max(level.parameter, 1.0) ** 2
    return shares


def _guard_level(
    culled: list[DataPacket],
    level: Level,
    errors: _PacketErrors,
    reculls: Reculls,
    ranks: ScenePriorities,
    target: Guarded,
) -> tuple[list[DataPacket], dict[int, list[str]]]:
    """One level's packets after its rounds (the others' as ``culled`` has them), and the
    packets still over the limit, with their Joints over.  Where the rounds run out, a
    packet still over goes as the best cut a round made of it (its worst Joint least)."""
    mine = [p for p in culled if p.level == level.level]
    guard = _LevelGuard(reculls, level, ranks, mine)
    worst = errors.worst(mine, level.level)
    best, least = list(mine), worst.max(axis=1)
    over = errors.over_limit(worst)
    for _ in range(ROUNDS):
        if not over:
            break
        guard.favour(over, target)
        for i, packet in zip(over, guard.cull(list(over)), strict=True):
            mine[i] = packet
        worst = errors.worst(mine, level.level)
        over = errors.over_limit(worst)
        now = worst.max(axis=1)
        for i in np.flatnonzero(now < least).tolist():
            best[i] = mine[i]
        least = np.minimum(least, now)
    # the chains a round raises take bits from the character's other chains, so a packet
    # the budget cannot hold can swing between them: its last cut need not be its best
    swapped = [i for i in over if best[i] is not mine[i]]
    if swapped:
        for i in swapped:
            mine[i] = best[i]
        over = errors.over_limit(errors.worst(mine, level.level))
    return mine, over


class _LevelGuard:
    """One level's corrections, per packet and channel, and its culls with them."""

    def __init__(
        self, reculls: Reculls, level: Level, ranks: ScenePriorities, first: list[DataPacket]
    ):
        self.reculls, self.level, self.ranks = reculls, level, ranks
        self.corrections: list[dict[int, float]] = [{} for _ in first]
        # the channels each packet's first cull sends: the rounds never drop them
        self.sent = [frozenset(f.channel for f in packet.frames) for packet in first]

    def favour(self, over: dict[int, list[str]], target: Guarded) -> None:
        """Raise the chains above each packet's Joints that are over by :data:`STEP`."""
        for i, joints in over.items():
            mine = self.corrections[i]
            for n in frozenset().union(*(target.chains[j] for j in joints)):
                mine[n] = mine.get(n, 0.0) + STEP

    def weights(self, i: int) -> dict[int, float]:
        out = self.ranks.weights(i)
        return {n: w * math.exp(self.corrections[i].get(n, 0.0)) for n, w in out.items()}

    def cull(self, which: list[int]) -> list[DataPacket]:
        """The packets ``which``, each culled at this level alone with its corrections,
        every channel its first cull sends still sent (their quantizers, size models and
        each channel's own greedy are kept from the packet's first cull in this process,
        or made again the first time a packet is culled again: none of them depends on
        the weights the guard scales)."""
        return self.reculls.cull(which, self.weights, [self.level], self.sent.__getitem__)


class _PacketErrors:
    """The guarded Humanoid's Joints that are over the limit in each packet of a level,
    against the original channels, at every frame of ``options.frame_rate`` and at each
    packet's start.

    A round changes few packets, so the checks keep what they can: each culled packet is
    written and read back once, the decoded level is rebuilt and sampled again only in
    the channels the new packets change and where they reach, and the Joints are posed
    again only at the samples where some animated field changed since that level's last
    check."""

    def __init__(
        self,
        scene: Scene,
        channels: Sequence[Channel],
        stream: Stream,
        target: Guarded,
        options: RateOptions,
    ) -> None:
        assert options.max_error is not None
        self.scene, self.stream, self.target = scene, stream, target
        self.limit = options.max_error
        packets = [p for p in stream.packets if isinstance(p, DataPacket)]
        frames = max(1, round(stream.duration * options.frame_rate))
        starts = np.array([p.time for p in packets])
        self.t = np.union1d(np.linspace(0.0, stream.duration, frames + 1), starts)
        self.starts = np.searchsorted(self.t, starts)  # each packet's first sample, its start
        self.levels = options.levels()
        fields = self._fields([c for c in channels if c.number in target.channels])
        where = world_positions(target.node, fields, self.t.size, target.joints)
        self.joints = [j for j in target.joints if j in where]  # the ones FK places
        if not self.joints:
            raise GuardError(f"the guard: {target.name} has no Joint that FK can place")
        self.reference = np.stack([where[j] for j in self.joints], axis=1)
        self.read: dict[int, tuple[DataPacket, DataPacket]] = {}  # id -> (culled, as read)
        self.blocks: dict[tuple[object, ...], tuple[Frames, Frames]] = {}  # -> (culled, read)
        self.short = any(  # a cycle of the Humanoid's shorter than the stream (_reach)
            c.timing.cycle_interval < stream.duration
            for c in stream.channels
            if c.number in target.channels
        )
        self.checked: dict[int, _Checked] = {}  # level -> its last check

    def _fields(self, channels: list[Channel], at: np.ndarray | None = None) -> Fields:
        """The channels' fields at every sample, or at the samples ``at``."""
        return animated_fields(self.scene, channels, self.t if at is None else self.t[at])

    def worst(self, culled: Sequence[DataPacket], level: int) -> np.ndarray:
        """Each packet's largest error of each Joint (packets, joints), at ``level``, as a
        player decodes the level's packets."""
        mine = self._as_read([p for p in culled if p.level == level])
        read = [p for p in mine.packets if isinstance(p, DataPacket)]
        error = self._errors(level, mine, read)
        return np.maximum.reduceat(error, self.starts, axis=0)

    def over_limit(self, worst: np.ndarray) -> dict[int, list[str]]:
        """Packet index to the names of its Joints whose ``worst`` is over the limit."""
        over = worst > self.limit
        return {
            int(i): [self.joints[j] for j in np.flatnonzero(over[i])]
            for i in np.flatnonzero(over.any(axis=1))
        }

    def _as_read(self, packets: list[DataPacket]) -> Stream:
        """The level's packets, with the guarded Humanoid's channels only, as a player reads
        them from the file: the new ones' bodies written and read back together (a block
        is coded from its own frames alone, so the other channels need not be written,
        nor the packets' framing, which changes no value)."""
        mine = self.target.channels
        rows = {c.number: c for c in self.stream.channels if c.number in mine}
        own = replace(self.stream, channels=list(rows.values()), levels=self.levels)
        new = [p for p in packets if id(p) not in self.read]
        if new:
            level = self.levels[new[0].level]
            kept = [[f for f in p.frames if f.channel in mine] for p in new]
            if level.coding == QUANTIZED:
                kept = self._read_back_once(kept, new, rows, level)
            # (float64 frames are written as they are: they read back the same)
            for packet, frames in zip(new, kept, strict=True):
                back = DataPacket(packet.time, packet.duration, frames, packet.level)
                self.read[id(packet)] = (packet, back)
        return replace(own, packets=[self.read[id(p)][1] for p in packets])

    def _read_back_once(
        self,
        blocks: list[list[Frames]],
        packets: list[DataPacket],
        rows: dict[int, Channel],
        level: Level,
    ) -> list[list[Frames]]:
        """:func:`_read_back`, each block once: a round's packets keep most of their
        blocks, and a level's first cull sends many of another level's (a block is coded
        from its own frames and its packet's times alone, the levels alike)."""
        coding = (level.coding, level.rotation_bits, level.vector_bits, level.frame_rate)
        keys = [
            [(id(f), p.time, p.duration, coding) for f in mine]
            for mine, p in zip(blocks, packets, strict=True)
        ]
        todo: list[tuple[DataPacket, list[Frames]]] = []
        for mine, p, ks in zip(blocks, packets, keys, strict=True):
            unread = [f for f, k in zip(mine, ks, strict=True) if k not in self.blocks]
            if unread:
                todo.append((p, unread))
        done = _read_back([t[1] for t in todo], [t[0] for t in todo], rows, level) if todo else []
        for (p, unread), back in zip(todo, done, strict=True):
            for f, b in zip(unread, back, strict=True):
                self.blocks[id(f), p.time, p.duration, coding] = (f, b)  # f: its id held
        return [[self.blocks[k][1] for k in ks] for ks in keys]

    def _errors(self, level: int, mine: Stream, read: list[DataPacket]) -> np.ndarray:
        """Each Joint's distance from where it belongs (samples, joints), posed again only
        where the fields differ from the level's last check (each sample's pose depends on
        its own field values alone), looked for only at the samples the packets changed
        since then can reach (:meth:`_reach`), in the channels they changed."""
        last = self.checked.get(level)
        fields = None
        if last is not None:
            at, changed = self._reach(last.packets, read)
            if changed is None:  # every channel at every sample
                fields = self._fields(self._decoded(mine, level))
                if fields.keys() == last.fields.keys():
                    return self._posed_again(level, read, last, at, fields)
            elif (decoded := self._changed_decoded(mine, level, changed)) is not None:
                some = self._fields(decoded, at)
                if some.keys() <= last.fields.keys():
                    return self._posed_again(level, read, last, at, some)
        if fields is None:
            fields = self._fields(self._decoded(mine, level))
        error = np.empty(self.reference.shape[:2])
        self._pose(error, np.arange(self.t.size), fields)
        self.checked[level] = _Checked(read, fields, error)
        return error

    def _decoded(self, mine: Stream, level: int) -> list[Channel]:
        """The level's channels with keys, rebuilt from its packets as read."""
        return [c for c in channels_from_packets(mine, level) if c.keys.size]

    def _changed_decoded(
        self, mine: Stream, level: int, changed: frozenset[int]
    ) -> list[Channel] | None:
        """The channels ``changed`` and the ones that drive the same fields (the first of
        a field wins it), rebuilt as :meth:`_decoded` does; None if one of them has no
        keys left."""
        driven = {(c.object, c.field) for c in mine.channels if c.number in changed}
        rows = [c for c in mine.channels if (c.object, c.field) in driven]
        if not rows:
            return []
        out = channels_from_packets(replace(mine, channels=rows), level)
        return out if all(c.keys.size for c in out) else None

    def _posed_again(
        self, level: int, read: list[DataPacket], last: _Checked, at: np.ndarray, fields: Fields
    ) -> np.ndarray:
        """The last check's errors, posed again at the samples ``at`` where ``fields``
        (some of the fields, at those samples) differ from the last check's."""
        changed = np.zeros(at.size, dtype=bool)
        for key, values in fields.items():
            changed |= (values != last.fields[key][at]).any(axis=1)
        full = dict(last.fields)
        for key, values in fields.items():
            full[key] = last.fields[key].copy()
            full[key][at] = values
        error = last.error.copy()
        self._pose(error, at[changed], full)
        self.checked[level] = _Checked(read, full, error)
        return error

    def _pose(self, error: np.ndarray, at: np.ndarray, fields: Fields) -> None:
        """``error`` at the samples ``at``, the Joints posed from ``fields`` there."""
        if at.size:
            mine = {key: values[at] for key, values in fields.items()}
            where = world_positions(self.target.node, mine, at.size, self.joints)
            posed = np.stack([where[j] for j in self.joints], axis=1)
            error[at] = np.linalg.norm(posed - self.reference[at], axis=2)

    def _reach(
        self, before: list[DataPacket], packets: list[DataPacket]
    ) -> tuple[np.ndarray, frozenset[int] | None]:
        """The samples whose decoded values can differ from the last check's, whose packets
        were ``before``, and the channels whose blocks changed (None: any may have).

        A channel's frames in a packet give its values over the packet's span, ends
        included.  A channel missing from a packet holds the value it showed last, so a
        change reaches on through the packets after it that lack the channel, unless the
        packet ends on the same frame as before; and before its first packet a channel
        holds its first value, so a change there reaches back to the start, and to the
        last sample, where a looping channel whose cycle ends with the stream shows its
        first frame again.  That holds while each of the Humanoid's cycles lasts as long
        as the stream: a shorter loop shows its first cycle's frames again later on, and
        a shorter clock that ran once holds its last frame to the end, so then every
        sample is reached, by any channel (and whenever a frame is past cycle 0, then or
        now)."""
        mine = self.target.channels
        if self.short or any(
            f.cycles.size and f.cycles[-1] != 0 for p in (*before, *packets) for f in p.frames
        ):
            return np.arange(self.t.size), None
        present = [_blocks(p, mine) for p in packets]
        changed: set[int] = set()
        shown = _first_packets(present), _first_packets([_blocks(p, mine) for p in before])
        bounds = np.append(self.starts, self.t.size - 1)  # packet k spans bounds[k]..[k + 1]
        reach = np.zeros(self.t.size, dtype=bool)
        for i, (old, new) in enumerate(zip(before, packets, strict=True)):
            if old is new:
                continue
            was, now = _blocks(old, mine), present[i]
            differ = _changed(was, now)
            changed |= differ
            for c in differ:
                first, last = i, i
                if any(i <= earliest.get(c, i) for earliest in shown):  # none before shows it
                    first = 0
                if not (c in was and c in now and _same_end(was[c], now[c])):
                    while last + 1 < len(packets) and c not in present[last + 1]:
                        last += 1
                reach[bounds[first] : bounds[last + 1] + 1] = True
                if first == 0:  # a loop's cycle ending with the stream starts again there
                    reach[-1] = True
        return np.flatnonzero(reach), frozenset(changed)


def _read_back(
    blocks: list[list[Frames]],
    packets: list[DataPacket],
    rows: dict[int, Channel],
    level: Level,
) -> list[list[Frames]]:
    """Each packet's ``blocks`` as a player decodes them: their quantized bodies written
    and read back, every packet's together."""
    at = [PacketTime(p.time, p.duration) for p in packets]
    written = encode_bodies(list(zip(blocks, [rows] * len(at), at, strict=True)), level)
    return body_frames(
        [read_body(data, rows, level, when) for data, when in zip(written, at, strict=True)]
    )


def _blocks(packet: DataPacket, mine: frozenset[int]) -> dict[int, Frames]:
    """The packet's blocks of the channels ``mine``, by channel."""
    return {f.channel: f for f in packet.frames if f.channel in mine}


def _first_packets(present: list[dict[int, Frames]]) -> dict[int, int]:
    """Each channel's first packet among ``present``."""
    out: dict[int, int] = {}
    for i, blocks in enumerate(present):
        for c in blocks:
            out.setdefault(c, i)
    return out


def _changed(a: dict[int, Frames], b: dict[int, Frames]) -> set[int]:
    """The channels whose frames differ between two cuts of one packet (one missing from
    either counts)."""
    return {c for c in a.keys() | b.keys() if c not in a or c not in b or not _same(a[c], b[c])}


def _same(a: Frames, b: Frames) -> bool:
    """Whether two cuts of a block hold the same frames (most blocks a round keeps are the
    very same: of 7,084 compared at the bench's eight levels, 4,266)."""
    return a is b or (
        np.array_equal(a.keys, b.keys)
        and np.array_equal(a.cycles, b.cycles)
        and np.array_equal(a.values, b.values)
    )


def _same_end(a: Frames, b: Frames) -> bool:
    """Whether two cuts of a block end on the same frame: what the packets after it that
    lack the channel hold."""
    return bool(
        a.keys[-1] == b.keys[-1]
        and a.cycles[-1] == b.cycles[-1]
        and np.array_equal(a.values[-1], b.values[-1])
    )


@dataclass(frozen=True, eq=False)
class _Checked:
    """A level's last check: its packets as read, the decoded fields at every sample and
    each Joint's error there."""

    packets: list[DataPacket]
    fields: Fields
    error: np.ndarray


def _warning(
    over: dict[int, list[str]],
    target: Guarded,
    options: RateOptions,
    level: int,
    packets: list[DataPacket],
) -> list[Diagnostic]:
    """The packets the guard could not hold at a level."""
    if not over:
        return []
    assert options.max_error is not None
    bad = sorted(over)
    times = ", ".join(f"{packets[i].time:g}" for i in bad[:5])
    more = f" and {len(bad) - 5} more" if len(bad) > 5 else ""
    return [
        Diagnostic(
            "S105",
            f"{target.name}'s Joints stay over {options.max_error * 100:g} cm at "
            f"{options.rates[level]:g} bit/s (level {level}) in {len(bad)} packet(s), at "
            f"{times} s{more}: the guard holds what the budget allows",
        )
    ]

"""BVH (Biovision Hierarchy) motion-capture reader: ``read_bvh`` / ``parse_bvh`` -> :class:`Bvh`.

The format (Biovision, as documented by M. Meredith and S. Maddock, "Motion Capture File
Formats Explained", 2001) has two sections::

    HIERARCHY
    ROOT Hips
    {
        OFFSET 0 0 0
        CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
        JOINT LeftUpLeg { OFFSET ... CHANNELS 3 ... End Site { OFFSET ... } }
    }
    MOTION
    Frames: 2
    Frame Time: 0.0083333
    <one line per frame: every joint's channel values, in hierarchy order>

The header is read token by token (it is small); the MOTION block, which is most of the file,
is converted by numpy in one call and checked per line by vectorised counting.  Every error is
a :class:`~vrmltools.errors.BvhError` located at the offending token (``file:line:col``):
B101 for syntax, B102 for motion data that does not fit the hierarchy.  A ``Frames:`` count
that differs from the number of motion lines is the warning B103 on ``Bvh.diagnostics``; the
lines present are used.

Only ``\\n`` ends a line (``\\r`` is whitespace), so CRLF, LF and mixed files read alike.
Numbers are decimal floats with optional exponent (``-2.47945e-15``, ``-0``, ``.0083333``);
``nan``, ``inf`` and other spellings are rejected as bad numbers.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from os import PathLike

import numpy as np

from vrmltools.errors import BvhError, Diagnostic, Location
from vrmltools.io import UTF8_BOM, read_bytes, wide_encoding
from vrmltools.model.names import as_name

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
CHANNEL_NAMES = POSITION_CHANNELS + ROTATION_CHANNELS

_TOKEN = re.compile(r"[{}]|[^\s{}]+")
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")
_INTEGER = re.compile(r"\d+\Z")
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")
MAX_FRAME_TIME = 3600.0  # seconds a frame; real clips take 1/120 to 1/24
MIN_FRAME_TIME = 1e-5  # 100,000 frames a second, past any capture system
MAX_BVH_BYTES = 256 * 1024**2  # a clip of 400,000 frames at 120 fps is about 120 MB
MAX_JOINT_DEPTH = 90  # H-Anim's deepest chain is about 30; a written Joint nests one level
# Bytes that may appear in the MOTION block: whitespace (<= 32), digits, sign, point, exponent.
_MOTION_BYTES = np.zeros(256, dtype=bool)
_MOTION_BYTES[:33] = True
_MOTION_BYTES[[ord(c) for c in "0123456789+-.eE"]] = True


@dataclass(frozen=True, eq=False)
class Joint:
    """One ROOT or JOINT: ``offset`` from the parent (3,), channels in file order.

    ``parent`` is the index of the parent joint in ``Bvh.joints`` (-1 for the root);
    ``end_site`` is the End Site's offset (3,) or None.
    """

    name: str
    parent: int
    offset: np.ndarray
    channels: tuple[str, ...]
    end_site: np.ndarray | None = None
    place: tuple[Location, str] | None = None  # where its name is, and that line's text

    @property
    def rotation_order(self) -> str:
        """The rotation axes in channel order, e.g. ``"ZYX"`` for Zrotation Yrotation Xrotation."""
        return "".join(c[0] for c in self.channels if c in ROTATION_CHANNELS)

    @property
    def position_axes(self) -> str:
        """The translated axes in channel order, e.g. ``"XYZ"`` (``""`` for most joints)."""
        return "".join(c[0] for c in self.channels if c in POSITION_CHANNELS)


@dataclass(frozen=True, eq=False)
class Bvh:
    """A parsed BVH file: the joints in hierarchy (depth-first) order, and the frames.

    ``frames`` has shape (n_frames, n_channels); row f holds every joint's channel values
    for frame f, joint after joint in ``joints`` order, each joint's in its channel order.
    Angles are degrees, lengths are in the file's own unit.  A parent always precedes
    its children in ``joints``.
    """

    joints: tuple[Joint, ...]
    frame_time: float
    frames: np.ndarray
    diagnostics: list[Diagnostic] = field(default_factory=list)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def n_channels(self) -> int:
        return int(self.frames.shape[1])

    @property
    def frame_rate(self) -> float:
        return 1.0 / self.frame_time

    @property
    def duration(self) -> float:
        """``Frames × Frame Time`` (the BVH convention, as in MANIFEST.tsv)."""
        return self.n_frames * self.frame_time

    def index(self, name: str) -> int:
        """The index of the joint called ``name`` (KeyError if there is none)."""
        for i, joint in enumerate(self.joints):
            if joint.name == name:
                return i
        raise KeyError(name)

    def children(self, j: int) -> list[int]:
        return [i for i, joint in enumerate(self.joints) if joint.parent == j]

    def channel_slice(self, j: int) -> slice:
        """The columns of ``frames`` holding joint ``j``'s channels."""
        start = sum(len(joint.channels) for joint in self.joints[:j])
        return slice(start, start + len(self.joints[j].channels))

    def rotation_columns(self, j: int) -> np.ndarray:
        """Column indices of joint ``j``'s rotation channels, in channel order."""
        return self._columns(j, ROTATION_CHANNELS)

    def position_columns(self, j: int) -> np.ndarray:
        """Column indices of joint ``j``'s position channels, in channel order."""
        return self._columns(j, POSITION_CHANNELS)

    def rotations(self, j: int) -> np.ndarray:
        """Joint ``j``'s Euler angles in degrees, (n_frames, k), in ``rotation_order``."""
        return self.frames[:, self.rotation_columns(j)]

    def translations(self, j: int) -> np.ndarray:
        """Joint ``j``'s position channels as (n_frames, 3) x y z (0 where absent)."""
        out = np.zeros((self.n_frames, 3))
        joint = self.joints[j]
        for axis, column in zip(joint.position_axes, self.position_columns(j), strict=True):
            out[:, "XYZ".index(axis)] = self.frames[:, column]
        return out

    def slice_frames(self, start: int = 0, stop: int | None = None) -> Bvh:
        """The same skeleton with ``frames[start:stop]`` (e.g. to drop a T-pose frame 0)."""
        return replace(self, frames=self.frames[start:stop], diagnostics=list(self.diagnostics))

    def _columns(self, j: int, kinds: tuple[str, ...]) -> np.ndarray:
        start = self.channel_slice(j).start
        picked = [start + k for k, c in enumerate(self.joints[j].channels) if c in kinds]
        return np.array(picked, dtype=np.intp)


def read_bvh(path: str | PathLike[str]) -> Bvh:
    """Read a BVH file (UTF-8, falling back to Latin-1); see :func:`parse_bvh`."""
    name = str(path)
    found: list[Diagnostic] = []
    data = read_bytes(name, MAX_BVH_BYTES, found)  # gzip too, as every reader here
    encoding = wide_encoding(data)
    if encoding is not None:
        raise BvhError(
            f"the clip is {encoding.name} text, which BVH readers do not take",
            Location(name, 1, 1),
            code="B101",
            hint="save it as UTF-8 or ASCII",
        )
    if data.startswith(UTF8_BOM):
        data = data[len(UTF8_BOM) :]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    clip = parse_bvh(text, filename=name)
    clip.diagnostics[:0] = found
    return clip


def parse_bvh(text: str, filename: str | None = None) -> Bvh:
    """Parse BVH text into a :class:`Bvh`; raises :class:`BvhError` (B101/B102) when malformed."""
    if "\r" in text:  # CRLF, and old Mac line ends (CR alone, maybe with a last LF)
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    cursor = _Cursor(text, filename)
    cursor.expect("HIERARCHY")
    joints = _parse_hierarchy(cursor)
    n_channels = sum(len(j.channels) for j in joints)
    if n_channels == 0:
        raise cursor.error("the hierarchy declares no channels", cursor.last, code="B102")
    frames_token, declared, frame_time = _parse_motion_header(cursor)
    frames = _parse_frames(cursor, n_channels, frames_token)
    diagnostics = list(cursor.notes.values())
    if frames.shape[0] != declared:
        diagnostics.append(_frame_count_warning(cursor, frames_token, declared, frames.shape[0]))
    return Bvh(tuple(joints), frame_time, frames, diagnostics)


# --- header --------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Token:
    text: str
    offset: int  # character offset in the text


class _Cursor:
    """The header tokens in order, and the locating of offsets for error messages."""

    def __init__(self, text: str, filename: str | None) -> None:
        self.text = text
        self.filename = filename
        self._tokens: Iterator[re.Match[str]] = _TOKEN.finditer(text)
        self.last = _Token("", 0)
        self.pending: _Token | None = None  # the rest of a token split after a keyword
        self.notes: dict[str, Diagnostic] = {}  # B111, once per spelling

    def next(self, wanted: str) -> _Token:
        """The next token; at the end of the text, an error saying ``wanted`` was expected."""
        if self.pending is not None:
            self.last, self.pending = self.pending, None
            return self.last
        match = next(self._tokens, None)
        if match is None:
            raise self.error(f"unexpected end of file, expected {wanted}", self.end_token())
        self.last = _Token(match.group(), match.start())
        return self.last

    def matches(self, token: _Token, word: str) -> bool:
        """Whether ``token`` is the keyword ``word``, in any case (B111 when not as BVH
        writes it: legacy exporters wrote 'hierarchy' and 'End site')."""
        if token.text == word:
            return True
        if token.text.lower() != word.lower():
            return False
        self._note(token, f"{token.text!r} read as {word!r}")
        return True

    def expect(self, word: str) -> _Token:
        token = self.next(repr(word))
        if self.matches(token, word):
            return token
        if word.endswith(":") and token.text.lower().startswith(word.lower()):  # Frames:174
            rest = token.text[len(word) :]
            self.pending = _Token(rest, token.offset + len(word))
            self._note(token, f"{token.text!r} read as {word!r} then {rest!r}")
            return _Token(token.text[: len(word)], token.offset)
        raise self.error(f"expected {word!r}, found {token.text!r}", token)

    def _note(self, token: _Token, what: str) -> None:
        if token.text not in self.notes:
            location, line_text = self.location(token.offset)
            self.notes[token.text] = Diagnostic(
                "B111",
                what,
                location,
                source_line=line_text,
            )

    def number(self, what: str) -> float:
        token = self.next(what)
        if not _NUMBER.match(token.text):
            raise self.error(f"bad number {token.text!r} in {what}", token)
        value = float(token.text)
        if not math.isfinite(value):
            raise self.error(f"{token.text} in {what} is too large for a double", token)
        return value

    def end_token(self) -> _Token:
        return _Token("", len(self.text))

    def end_of(self, token: _Token) -> int:
        return token.offset + len(token.text)

    def location(self, offset: int) -> tuple[Location, str]:
        """The 1-based line and column of a character offset, and that line's text."""
        line_start = self.text.rfind("\n", 0, offset) + 1
        line_end = self.text.find("\n", offset)
        line_text = self.text[line_start : None if line_end < 0 else line_end].rstrip("\r")
        line = self.text.count("\n", 0, offset) + 1
        return Location(self.filename, line, offset - line_start + 1), line_text

    def error(
        self, message: str, token: _Token, *, code: str = "B101", hint: str | None = None
    ) -> BvhError:
        return self.error_at(message, token.offset, code=code, hint=hint)

    def error_at(
        self, message: str, offset: int, *, code: str = "B101", hint: str | None = None
    ) -> BvhError:
        location, line_text = self.location(offset)
        return BvhError(message, location, code=code, source_line=line_text, hint=hint)


@dataclass
class _Builder:
    """A joint while its block is being read."""

    name: str
    parent: int
    brace: _Token
    at: int  # the offset of its name
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    channels: tuple[str, ...] = ()
    end_site: np.ndarray | None = None

    def freeze(self, cursor: _Cursor) -> Joint:
        end_site = None if self.end_site is None else _frozen(self.end_site)
        offset, place = _frozen(self.offset), cursor.location(self.at)
        return Joint(self.name, self.parent, offset, self.channels, end_site, place)


def _parse_hierarchy(cursor: _Cursor) -> list[Joint]:
    """``ROOT name { ... }`` with nested JOINT and End Site blocks, read without recursion."""
    cursor.expect("ROOT")
    builders = [_open_joint(cursor, "ROOT", parent=-1)]
    named = {as_name(builders[0].name): 0}
    stack = [0]
    while stack:
        token = cursor.next(f"'}}' closing {builders[stack[-1]].name!r}")
        if cursor.matches(token, "JOINT"):
            if len(stack) >= MAX_JOINT_DEPTH:
                raise cursor.error(
                    f"joints nested deeper than {MAX_JOINT_DEPTH} levels (under "
                    f"{builders[stack[-1]].name!r}): no skeleton is that deep, and the world "
                    "would nest past the 100 levels VRML readers take",
                    token,
                )
            joint = _open_joint(cursor, "JOINT", parent=stack[-1])
            # joints are mapped by their names, and DEF'd by them made VRML names
            twin = named.setdefault(as_name(joint.name), len(builders))
            if twin != len(builders):
                first = builders[twin]
                line = cursor.location(first.at)[0].line
                raise cursor.error_at(
                    f"joint name {joint.name!r} given twice (first on line {line})"
                    if first.name == joint.name
                    else f"joint names {first.name!r} (line {line}) and {joint.name!r} make "
                    f"one VRML name, {as_name(joint.name)!r}",
                    joint.at,
                    hint="rename one of them",
                )
            builders.append(joint)
            stack.append(len(builders) - 1)
        elif cursor.matches(token, "End"):
            _read_end_site(cursor, builders[stack[-1]], token)
        elif token.text == "}":
            stack.pop()
        else:
            raise _unclosed(cursor, builders[stack[-1]], token)
    return [b.freeze(cursor) for b in builders]


def _unclosed(cursor: _Cursor, joint: _Builder, token: _Token) -> BvhError:
    opened, _ = cursor.location(joint.brace.offset)
    return cursor.error(
        f"expected JOINT, End Site or '}}' in joint {joint.name!r}, found {token.text!r}",
        token,
        hint=f"the block of {joint.name!r} opened at line {opened.line} is not closed",
    )


def _open_joint(cursor: _Cursor, keyword: str, parent: int) -> _Builder:
    name = cursor.next(f"a joint name after {keyword}")
    if name.text in "{}":
        raise cursor.error(f"expected a joint name after {keyword}, found {name.text!r}", name)
    if _CONTROL.search(name.text):
        raise cursor.error(f"joint name {name.text!r} holds a control character", name)
    brace = cursor.expect("{")
    joint = _Builder(name.text, parent, brace, name.offset)
    cursor.expect("OFFSET")
    joint.offset = _read_vector(cursor, f"the OFFSET of {name.text!r}")
    cursor.expect("CHANNELS")
    joint.channels = _read_channels(cursor, name.text)
    return joint


def _read_vector(cursor: _Cursor, what: str) -> np.ndarray:
    return np.array([cursor.number(what) for _ in range(3)])


def _read_channels(cursor: _Cursor, joint: str) -> tuple[str, ...]:
    count = cursor.next("a channel count")
    if not _INTEGER.match(count.text) or int(count.text) > 6:
        raise cursor.error(
            f"bad channel count {count.text!r} for {joint!r}",
            count,
            hint="CHANNELS takes a count from 0 to 6, then the channel names",
        )
    names: list[str] = []
    for _ in range(int(count.text)):
        token = cursor.next("a channel name")
        if token.text not in CHANNEL_NAMES:
            raise cursor.error(
                f"bad channel name {token.text!r} for {joint!r}",
                token,
                hint=f"CHANNELS {count.text} needs {count.text} of " + ", ".join(CHANNEL_NAMES),
            )
        if token.text in names:
            raise cursor.error(f"channel {token.text!r} given twice for {joint!r}", token)
        names.append(token.text)
    return tuple(names)


def _read_end_site(cursor: _Cursor, joint: _Builder, end: _Token) -> None:
    cursor.expect("Site")
    if joint.end_site is not None:
        raise cursor.error(f"a second End Site in joint {joint.name!r}", end)
    cursor.expect("{")
    cursor.expect("OFFSET")
    joint.end_site = _read_vector(cursor, f"the End Site OFFSET of {joint.name!r}")
    cursor.expect("}")


def _parse_motion_header(cursor: _Cursor) -> tuple[_Token, int, float]:
    """``MOTION Frames: n Frame Time: t``; returns the count token, the count and the time."""
    token = cursor.next("'MOTION'")
    if cursor.matches(token, "ROOT"):
        raise cursor.error("a second ROOT is not supported", token)
    if not cursor.matches(token, "MOTION"):
        raise cursor.error(f"expected 'MOTION' after the hierarchy, found {token.text!r}", token)
    cursor.expect("Frames:")
    count = cursor.next("the number of frames")
    if not _INTEGER.match(count.text):
        raise cursor.error(f"bad frame count {count.text!r}", count)
    cursor.expect("Frame")
    cursor.expect("Time:")
    frame_time = cursor.number("Frame Time")
    if not MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:
        raise cursor.error(
            f"Frame Time must be from {MIN_FRAME_TIME:g} to {MAX_FRAME_TIME:g} s, found "
            f"{cursor.last.text}",
            cursor.last,
        )
    return count, int(count.text), frame_time


def _frame_count_warning(cursor: _Cursor, token: _Token, declared: int, found: int) -> Diagnostic:
    location, line_text = cursor.location(token.offset)
    message = f"'Frames: {declared}' but the motion block has {found} frames; using {found}"
    return Diagnostic("B103", message, location, source_line=line_text)


# --- motion block --------------------------------------------------------------------------


def _parse_frames(cursor: _Cursor, n_channels: int, frames_token: _Token) -> np.ndarray:
    """The motion lines after ``Frame Time`` as an (n_frames, n_channels) float64 array."""
    start = cursor.end_of(cursor.last)
    body = cursor.text[start:]
    raw = _ascii_bytes(cursor, body, start)
    counts, token_starts = _values_per_line(raw)
    data_lines = np.flatnonzero(counts)
    if data_lines.size == 0:
        raise cursor.error("the motion block has no frames", frames_token, code="B102")
    wrong = data_lines[counts[data_lines] != n_channels]
    if wrong.size:
        raise _wrong_count(cursor, start, raw, token_starts, counts, int(wrong[0]), n_channels)
    if not _MOTION_BYTES[raw].all():
        raise _bad_number(cursor, body, start)
    try:
        values = np.array(body.split(), dtype=np.float64)
    except ValueError:
        raise _bad_number(cursor, body, start) from None
    if not np.isfinite(values).all():
        raise _bad_number(cursor, body, start)
    return _frozen(values.reshape(data_lines.size, n_channels))


def _ascii_bytes(cursor: _Cursor, body: str, start: int) -> np.ndarray:
    try:
        return np.frombuffer(body.encode("ascii"), dtype=np.uint8)
    except UnicodeEncodeError as exc:
        raise _bad_number(cursor, body, start, exc.start) from None


def _values_per_line(raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Whitespace-separated values on each ``\\n``-ended line (vectorised), and value starts.

    Line 0 is the rest of the ``Frame Time`` line.
    """
    space = raw <= 32
    starts = np.flatnonzero(space[:-1] & ~space[1:]) + 1
    if raw.size and not space[0]:
        starts = np.concatenate([[0], starts])
    newlines = np.flatnonzero(raw == 10)
    counts = np.bincount(np.searchsorted(newlines, starts), minlength=newlines.size + 1)
    return counts, starts


def _wrong_count(
    cursor: _Cursor,
    start: int,
    raw: np.ndarray,
    token_starts: np.ndarray,
    counts: np.ndarray,
    line: int,
    n_channels: int,
) -> BvhError:
    """B102 at the first surplus value, or at the end of a short line."""
    frame = int(np.count_nonzero(counts[:line]))
    first = int(counts[:line].sum())
    if counts[line] > n_channels:
        offset = int(token_starts[first + n_channels])
    else:
        last = int(token_starts[first + counts[line] - 1])
        offset = last + int(np.argmax(np.append(raw[last:] <= 32, True)))
    where, _ = cursor.location(start + offset)
    return cursor.error_at(
        f"motion line {where.line} (frame {frame}, counting from 0) has {counts[line]} values, "
        f"but the hierarchy declares {n_channels} channels",
        start + offset,
        code="B102",
    )


def _bad_number(cursor: _Cursor, body: str, start: int, at: int | None = None) -> BvhError:
    """B101 at the first value of the motion block that is not a decimal number."""
    for match in re.finditer(r"\S+", body):
        word = match.group()
        huge = bool(_NUMBER.match(word)) and not math.isfinite(float(word))
        if not _NUMBER.match(word) or huge or (at is not None and match.end() > at):
            why = " (too large for a double)" if huge else ""
            return cursor.error_at(
                f"bad number {word!r} in the motion block{why}", start + match.start()
            )
    raise AssertionError("no bad number found")  # pragma: no cover


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array

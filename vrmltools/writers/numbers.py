"""Runs of numbers as text, vectorised: the writer's hot path for big worlds.

Large worlds are mostly numbers, and ``repr(float)`` plus joining costs ~0.7 µs a number in
Python.  Here the digits of a whole array are computed with numpy and laid out in a byte
matrix, one row per number (sign, integer digits, point, fraction digits, separator); a mask
keeps the bytes each number needs.  The text is the same as ``repr`` gives (minus a trailing
``.0``): the fewest decimals that read back to the same double, checked exactly (an integer
below 2**53 divided by an exact power of ten is correctly rounded).  Values ``repr`` would
write with an exponent, or that need more than 15 decimals, return ``None`` so the caller
falls back to ``repr``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Iterator
from itertools import pairwise

import numpy as np

MAX_DECIMALS = 15
_POW10 = 10 ** np.arange(19, dtype=np.int64)
_EXACT = float(2**53)
_POINT_ZERO = re.compile(r"\.0(?=[ ,]|$)")
_SPACE, _COMMA, _NEWLINE, _MINUS, _POINT = b" ,\n-."


def format_float(value: float) -> str:
    """One number as VRML text: ``repr`` without a trailing ``.0``; infinity as 1e999."""
    if math.isfinite(value):
        text = repr(float(value))
        return text[:-2] if text.endswith(".0") else text
    if math.isnan(value):
        raise ValueError("NaN cannot be written in VRML97")
    return "1e999" if value > 0 else "-1e999"  # reads back as infinity


def format_floats(values: list[float]) -> list[str]:
    """Shortest round-trip text of each float (for short lists; long ones use format_run)."""
    texts = [repr(v) for v in values]
    joined = " ".join(texts)
    if "n" in joined:  # inf or nan (there is no 'n' in finite reprs)
        return [format_float(v) for v in values]
    if ".0" in joined:
        texts = _POINT_ZERO.sub("", joined).split(" ")
    return texts


def decimal_digits(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per value the fewest decimals ``k`` that read back exactly, ``m = |v| * 10**k``, and
    which values are special: ``repr`` writes them with an exponent (or they need more than
    MAX_DECIMALS decimals, or are not finite)."""
    a = np.abs(values)
    special = ~((a == 0) | ((a >= 1e-4) & (a < 1e15)))  # true for inf and nan too
    decimals = np.zeros(a.shape, np.int64)
    mantissa = np.zeros(a.shape, np.int64)
    todo = np.flatnonzero(~special)
    for k in range(MAX_DECIMALS + 1):
        if not todo.size:
            break
        scale = 10.0**k
        rest = a[todo]
        candidate = np.rint(rest * scale)
        good = (candidate < _EXACT) & (candidate / scale == rest)
        done = todo[good]
        decimals[done] = k
        mantissa[done] = candidate[good]
        todo = todo[~good]
    special[todo] = True
    return decimals, mantissa, special


def _write_digits(out: np.ndarray, number: np.ndarray) -> None:
    """The last ``out.shape[1]`` decimal digits of each number into ``out`` as ASCII.

    Nine digits at a time go through uint32, where numpy divides by a constant about ten
    times faster than in int64 (most of the writer's time went to int64 divmod), and each
    digit place is written as one contiguous row, then transposed in one copy."""
    digits = np.empty((out.shape[1], number.size), np.uint8)  # a digit's row is contiguous
    rest = number
    for end in range(out.shape[1], 0, -9):
        start = max(end - 9, 0)
        if start:
            rest, low = np.divmod(rest, 10**9)
        else:
            low = rest  # below 10**9: every number has at most out.shape[1] digits
        chunk = low.astype(np.uint32)
        for j in range(end - 1, start - 1, -1):
            quotient = chunk // 10
            digits[j] = chunk - quotient * 10
            chunk = quotient
    digits += ord("0")
    out[...] = digits.T


def number_bytes(
    negative: np.ndarray,
    decimals: np.ndarray,
    mantissa: np.ndarray,
    special: np.ndarray,
    separators: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The byte matrix of each number's text and its separator (``separators``: bytes and
    mask per number, from the tables below), and the mask of the bytes used; a special number
    is one NUL byte, a placeholder for its ``repr``."""
    integer = mantissa // _POW10[decimals]
    fraction = mantissa - integer * _POW10[decimals]
    int_width = np.searchsorted(_POW10, integer, side="right").clip(1)  # digits, at least 1
    n_int, n_frac = int(int_width.max(initial=1)), int(decimals.max(initial=0))
    point = 1 + n_int
    width = point + (1 + n_frac if n_frac else 0)
    matrix = np.empty((mantissa.size, width + 2), np.uint8)
    matrix[:, 0] = np.where(special, 0, _MINUS)
    _write_digits(matrix[:, 1:point], integer)
    if n_frac:
        matrix[:, point] = _POINT
        # left-align the fraction digits: pad on the right to n_frac digits
        _write_digits(matrix[:, point + 1 : width], fraction * _POW10[n_frac - decimals])
    matrix[:, width:] = separators[:, 0, :]
    # A number's digits and point are one span of its row: right-aligned integer digits,
    # then the point and fraction digits if it has decimals (none for a special number).
    first = np.where(special, point, point - int_width)
    last = np.where(special | (decimals == 0), point, point + 1 + decimals)
    columns = np.arange(width + 2)[:, None]  # compared column by column: numpy's inner loop
    mask = np.ascontiguousarray(((columns >= first) & (columns < last)).T)  # runs long
    mask[:, 0] = negative | special
    mask[:, width:] = separators[:, 1, :]
    return matrix, mask


def separator_codes(count: int, width: int, per_line: int) -> np.ndarray:
    """After each number: 0 nothing (last), 1 inside a tuple, 2 between tuples, 3 line end."""
    position = np.arange(count)
    codes = np.where(position % width < width - 1, 1, 2)
    line_end = (position + 1) % (width * per_line) == 0
    codes[line_end] = 3
    if count:
        codes[-1] = 0
    return codes


_SEPARATORS = np.array(
    [
        [[0, 0], [0, 0]],
        [[_SPACE, 0], [1, 0]],
        [[_COMMA, _SPACE], [1, 1]],
        [[_COMMA, _NEWLINE], [1, 1]],
    ],
    np.uint8,
)
_SEPARATORS_1 = _SEPARATORS.copy()  # one number per tuple: no commas
_SEPARATORS_1[2] = [[_SPACE, 0], [1, 0]]
_SEPARATORS_1[3] = [[_NEWLINE, 0], [1, 0]]


CHUNK = 1 << 16  # numbers per byte matrix: bounds the matrix to a few MB


def format_run(values: np.ndarray, width: int, per_line: int, indent: str) -> str:
    """Wrapped lines of a run of numbers, ``per_line`` tuples of ``width`` a line, each line
    starting with ``indent``: the text ``format_float`` gives each number."""
    flat = values.ravel()
    if flat.dtype.kind == "f":
        decimals, mantissa, special = decimal_digits(flat)
        negative = np.signbit(flat)
    else:
        mantissa = np.abs(flat.astype(np.int64))
        decimals = np.zeros(flat.size, np.int64)
        special = np.zeros(flat.size, bool)
        negative = flat < 0
    codes = separator_codes(flat.size, width, per_line)
    step = CHUNK - CHUNK % (width * per_line)  # chunks end at line ends
    chunks = [slice(i, i + step) for i in range(0, flat.size, step)]
    columns = (negative, decimals, mantissa, special, codes)
    body = b"".join(_compact(*(c[s] for c in columns), width=width) for s in chunks)
    text = body.decode("ascii")
    if special.any():
        pieces = text.split("\0")
        reprs = [format_float(v) for v in flat[special].tolist()] + [""]
        text = "".join(p + r for p, r in zip(pieces, reprs, strict=True))
    return indent + text.replace("\n", "\n" + indent)


# After each number of a batch of runs: the codes of separator_codes, with a width-1 run's
# 2 and 3 moved to 1 (space) and 4 (newline only), so one table serves every width.
_BATCH_SEPARATORS = np.concatenate([_SEPARATORS, _SEPARATORS_1[3:4]])


def format_runs(runs: Iterable[tuple[np.ndarray, int, int, str]]) -> Iterator[str]:
    """``format_run(*run)`` for each run in turn, with short runs formatted together (numpy's
    fixed cost per call, ~0.2 ms, outweighs the work on runs of a few hundred numbers).
    Lazy: at most CHUNK numbers' texts are held at a time."""
    batch: list[tuple[np.ndarray, int, int, str]] = []
    total = 0
    for run in runs:
        size = run[0].size
        if batch and (total + size > CHUNK or size > CHUNK // 4 or not _batchable(run[0])):
            yield from _format_batch(batch)
            batch, total = [], 0
        if size > CHUNK // 4 or not _batchable(run[0]):
            yield format_run(*run)
            continue
        batch.append(run)
        total += size
    yield from _format_batch(batch)


def _batchable(values: np.ndarray) -> bool:
    """Doubles and integers mix in one batch exactly (a float32 run would be widened)."""
    return values.dtype == np.float64 or values.dtype.kind in "iu"


def _format_batch(runs: list[tuple[np.ndarray, int, int, str]]) -> list[str]:
    """The runs' texts from one byte matrix; each run is cut out by its numbers' lengths."""
    if not runs:
        return []
    flats = [values.ravel() for values, _, _, _ in runs]
    sizes = np.array([f.size for f in flats], np.int64)
    starts = np.cumsum(sizes) - sizes
    negative, decimals, mantissa, special = _batch_columns(flats, sizes)
    codes = _batch_codes(runs, sizes, starts)
    matrix, mask = number_bytes(negative, decimals, mantissa, special, _BATCH_SEPARATORS[codes])
    body = matrix[mask].tobytes().decode("ascii")
    ends = (starts + sizes)[sizes > 0] - 1
    cuts = [0, *np.cumsum(mask.sum(axis=1))[ends].tolist()]
    pieces = iter(body[a:b] for a, b in pairwise(cuts))
    texts = []
    for flat, (_, _, _, indent), start in zip(flats, runs, starts.tolist(), strict=True):
        text = next(pieces) if flat.size else ""
        if "\0" in text:  # exponent forms: repr writes them
            reprs = [format_float(v) for v in flat[special[start : start + flat.size]].tolist()]
            parts = text.split("\0")
            text = "".join(p + r for p, r in zip(parts, [*reprs, ""], strict=True))
        texts.append(indent + text.replace("\n", "\n" + indent))
    return texts


def _batch_columns(
    flats: list[np.ndarray], sizes: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sign, decimals, mantissa and special of every number of a batch (as format_run)."""
    count = int(sizes.sum())
    is_float = np.repeat([f.dtype.kind == "f" for f in flats], sizes).astype(bool)
    negative, special = np.zeros(count, bool), np.zeros(count, bool)
    decimals, mantissa = np.zeros(count, np.int64), np.zeros(count, np.int64)
    if is_float.any():
        floats = np.concatenate([f for f in flats if f.dtype.kind == "f"])
        decimals[is_float], mantissa[is_float], special[is_float] = decimal_digits(floats)
        negative[is_float] = np.signbit(floats)
    if not is_float.all():
        ints = np.concatenate([f.astype(np.int64) for f in flats if f.dtype.kind != "f"])
        mantissa[~is_float] = np.abs(ints)
        negative[~is_float] = ints < 0
    return negative, decimals, mantissa, special


def _batch_codes(
    runs: list[tuple[np.ndarray, int, int, str]], sizes: np.ndarray, starts: np.ndarray
) -> np.ndarray:
    """separator_codes of each run, laid end to end (width-1 runs moved to codes 1 and 4)."""
    position = np.arange(int(sizes.sum())) - np.repeat(starts, sizes)
    width = np.repeat([w for _, w, _, _ in runs], sizes)
    per_line = np.repeat([p for _, _, p, _ in runs], sizes)
    codes = np.where(position % width < width - 1, 1, 2)
    codes[(position + 1) % (width * per_line) == 0] = 3
    single = width == 1
    codes[single & (codes == 2)] = 1
    codes[single & (codes == 3)] = 4
    codes[(starts + sizes)[sizes > 0] - 1] = 0
    return codes


def _compact(
    negative: np.ndarray,
    decimals: np.ndarray,
    mantissa: np.ndarray,
    special: np.ndarray,
    codes: np.ndarray,
    *,
    width: int,
) -> bytes:
    separators = (_SEPARATORS if width > 1 else _SEPARATORS_1)[codes]
    matrix, mask = number_bytes(negative, decimals, mantissa, special, separators)
    return matrix[mask].tobytes()

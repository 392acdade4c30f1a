"""Typing raw values: one reader per field kind, dispatched through a table.

Each reader takes the raw value the grammar produced and the :class:`FieldType`, and returns
the typed value, or raises :class:`ValueTypeError` with a message for the diagnostic.  Node
kinds (SFNode/MFNode) are typed by the resolver, which owns the DEF/USE scopes.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import repeat
from typing import Any

import numpy as np

from vrmltools.model.scene import Image
from vrmltools.spec.fieldtypes import FieldType
from vrmltools.syntax.transform import Numbers, RawList, Word

INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


class ValueTypeError(ValueError):
    """A raw value does not fit the field's type; the message says what was expected."""


def _describe(raw: Any) -> str:
    if isinstance(raw, Numbers):
        n = len(raw)
        return f"{n} number{'s' if n != 1 else ''}"
    if isinstance(raw, bool):
        return "TRUE" if raw else "FALSE"
    if isinstance(raw, str):
        return "a string"
    if raw is None:
        return "NULL"
    if isinstance(raw, RawList):
        return "a [ ] list"
    if isinstance(raw, Word):
        return f"the word {raw.text!r}"
    return "a node"


def _expect(what: str, raw: Any) -> ValueTypeError:
    return ValueTypeError(f"expected {what}, found {_describe(raw)}")


def ints_of(raw: Numbers) -> np.ndarray:
    """The integers of a run (decimal or hex); raises when a number is not an integer."""
    if raw.error is not None:
        raise ValueTypeError(raw.error)
    if raw.text is not None:  # hex present
        fast = run_ints(raw.text)
        if fast is not None:
            return fast
        try:
            return np.array(
                [int(t, 16) if "x" in t or "X" in t else int(t) for t in raw.text.split()],
                dtype=np.int64,
            )
        except ValueError:
            raise ValueTypeError("expected integers, found a non-integer number") from None
    if not raw.integral:
        raise ValueTypeError("expected integers, found a number with a fraction or exponent")
    assert raw.values is not None
    if raw.values.size and not np.all(np.abs(raw.values) < 2.0**63):
        raise ValueTypeError("expected integers, found one too large for 64 bits")
    return raw.values.astype(np.int64)


def mixed_numbers(raw: Numbers) -> np.ndarray | None:
    """A run of hex and decimal numbers together (in a value kept as written) as doubles,
    or None if a number is malformed."""
    try:
        return np.array(
            [
                float(int(t, 16)) if "x" in t or "X" in t else float(t)
                for t in (raw.text or "").split()
            ]
        )
    except ValueError:
        return None


def run_ints(text: str) -> np.ndarray | None:
    """The integers of a run holding hex (``0xFF00FF``: SFImage pixels) in one C loop:
    ``int(t, 0)`` reads both bases, so no Python code runs per pixel.  None when base 0
    refuses a number (``007``, ``1.5``); the caller then reads them one at a time."""
    words = text.split()
    try:
        return np.fromiter(map(int, words, repeat(0)), np.int64, len(words))
    except (ValueError, OverflowError):
        return None


def floats_of(raw: Numbers) -> np.ndarray:
    if raw.error is not None:
        raise ValueTypeError(raw.error)
    if raw.values is None:
        raise ValueTypeError("hexadecimal numbers are only allowed for integers")
    return raw.values


def _flatten_numbers(raw: Any, ftype: FieldType) -> Numbers | None:
    """The numbers of an MF value: a bare run, or the runs of a [ ] list (None if empty)."""
    if isinstance(raw, Numbers):
        return raw
    if not isinstance(raw, RawList):
        raise _expect(f"numbers for {ftype.name}", raw)
    if not raw:
        return None
    if not all(isinstance(item, Numbers) for item in raw):
        bad = next(item for item in raw if not isinstance(item, Numbers))
        raise _expect(f"numbers for {ftype.name}", bad)
    if len(raw) == 1:
        only: Numbers = raw[0]
        return only
    bad = next((item for item in raw if item.error is not None), None)
    if bad is not None:  # its reader raises with its message (error_place finds it)
        return bad
    if any(item.values is None for item in raw):
        text = " ".join(item.text or " ".join(map(repr, item.values.tolist())) for item in raw)
        return Numbers(None, text, all(i.integral for i in raw), raw[0].line, raw[0].column)
    values = np.concatenate([item.values for item in raw])
    return Numbers(values, None, all(i.integral for i in raw), raw[0].line, raw[0].column)


# SF readers ----------------------------------------------------------------------------------


def read_bool(raw: Any, ftype: FieldType) -> bool:
    if isinstance(raw, bool):
        return raw
    raise _expect("TRUE or FALSE", raw)


def _single_numbers(raw: Any, ftype: FieldType) -> Numbers:
    if isinstance(raw, Numbers) and raw.error is not None:
        raise ValueTypeError(raw.error)
    if not isinstance(raw, Numbers):
        raise _expect(f"{ftype.width} number{'s' if ftype.width > 1 else ''}", raw)
    if len(raw) != ftype.width:
        raise _expect(f"{ftype.width} number{'s' if ftype.width > 1 else ''}", raw)
    return raw


def read_sf_int(raw: Any, ftype: FieldType) -> int:
    value = int(ints_of(_single_numbers(raw, ftype))[0])
    if not INT32_MIN <= value <= INT32_MAX:
        raise ValueTypeError(f"{value} is outside the 32-bit integer range")
    return value


def read_sf_float(raw: Any, ftype: FieldType) -> float | tuple[float, ...]:
    values = floats_of(_single_numbers(raw, ftype)).tolist()
    return values[0] if ftype.width == 1 else tuple(values)


def read_sf_string(raw: Any, ftype: FieldType) -> str:
    if isinstance(raw, str):
        return raw
    raise _expect("a string", raw)


def read_image(raw: Any, ftype: FieldType) -> Image:
    if not isinstance(raw, Numbers):
        raise _expect("width height components and pixels", raw)
    return image_of(ints_of(raw))


def image_of(ints: np.ndarray) -> Image:
    """An SFImage from its integers (width, height, components, then the pixels), checked
    as ISO/IEC 14772-1 5.5 has it; the X3D reader's rule too."""
    if ints.size < 3:
        raise ValueTypeError("an SFImage needs width, height and components")
    width, height, components = (int(v) for v in ints[:3])
    if width < 0 or height < 0 or not (0 <= components <= 4):
        raise ValueTypeError(f"bad SFImage size {width} x {height} x {components}")
    pixels = ints[3:]
    if pixels.size != width * height:
        raise ValueTypeError(
            f"SFImage {width} x {height} needs {width * height} pixels, found {pixels.size}"
        )
    if pixels.size and (pixels.min() < 0 or pixels.max() >= 1 << (8 * max(components, 1))):
        raise ValueTypeError(f"SFImage pixel out of range for {components} components")
    return Image(width, height, components, pixels.astype(np.uint32))


# MF readers ----------------------------------------------------------------------------------


def read_mf_int(raw: Any, ftype: FieldType) -> np.ndarray:
    numbers = _flatten_numbers(raw, ftype)
    if numbers is None:
        return np.zeros(0, dtype=np.int32)
    plain = _int32_values(numbers)
    if plain is not None:
        return plain.astype(np.int32)  # exact, and no int64 copy on the way
    ints = ints_of(numbers)
    if ints.size and (ints.min() < INT32_MIN or ints.max() > INT32_MAX):
        return ints  # kept exactly as int64; the resolver warns
    return ints.astype(np.int32)


def _int32_values(numbers: Numbers) -> np.ndarray | None:
    """The doubles of a run of plain integers (no hex, no error) all within int32: they cast
    straight to int32; None for any other run."""
    values = numbers.values
    if values is None or not numbers.integral or numbers.error is not None:
        return None
    fits = not values.size or (values.min() >= INT32_MIN and values.max() <= INT32_MAX)
    return values if fits else None


def read_mf_float(raw: Any, ftype: FieldType) -> np.ndarray:
    numbers = _flatten_numbers(raw, ftype)
    if numbers is None:
        return np.zeros((0, ftype.width) if ftype.width > 1 else 0)
    values = floats_of(numbers)
    if ftype.width == 1:
        return values
    if values.size % ftype.width:
        raise ValueTypeError(
            f"{ftype.name} needs a multiple of {ftype.width} numbers, found {values.size}"
        )
    return values.reshape(-1, ftype.width)


def read_mf_string(raw: Any, ftype: FieldType) -> list[str]:
    if isinstance(raw, str):
        return [raw]
    if isinstance(raw, RawList) and all(isinstance(item, str) for item in raw):
        return list(raw)
    bad = next((i for i in raw if not isinstance(i, str)), raw) if isinstance(raw, list) else raw
    raise _expect("strings", bad)


Reader = Callable[[Any, FieldType], Any]

SF_READERS: dict[str, Reader] = {
    "bool": read_bool,
    "int": read_sf_int,
    "float": read_sf_float,
    "string": read_sf_string,
    "image": read_image,
}

MF_READERS: dict[str, Reader] = {
    "int": read_mf_int,
    "float": read_mf_float,
    "string": read_mf_string,
}


def read_typed(raw: Any, ftype: FieldType) -> Any:
    """Type a non-node raw value."""
    table = MF_READERS if ftype.multi else SF_READERS
    return table[ftype.kind](raw, ftype)

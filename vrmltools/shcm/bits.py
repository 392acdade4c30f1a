"""Fixed-width bit fields, most significant bit first, packed with numpy (no per-bit loops)."""

from __future__ import annotations

import numpy as np


def _as_bits(values: np.ndarray, width: int) -> np.ndarray:
    shifts = np.arange(width - 1, -1, -1, dtype=np.uint64)
    v = np.asarray(values, dtype=np.uint64).reshape(-1, 1)
    return ((v >> shifts) & np.uint64(1)).astype(np.uint8).ravel()


class BitWriter:
    """Collects fields of ``width`` bits each (1..64) and packs them into bytes."""

    def __init__(self) -> None:
        self._parts: list[np.ndarray] = []
        self.bits = 0

    def write(self, values: np.ndarray | int, width: int) -> None:
        if not 1 <= width <= 64:
            raise ValueError(f"a field is 1 to 64 bits wide, not {width}")
        v = np.atleast_1d(np.asarray(values, dtype=np.uint64))
        if width < 64 and np.any(v >> np.uint64(width)):
            raise ValueError(f"a value does not fit in {width} bits")
        self._parts.append(_as_bits(v, width))
        self.bits += width * v.size

    def write_float64(self, values: np.ndarray | float) -> None:
        self.write(np.atleast_1d(np.asarray(values, dtype="<f8")).view("<u8"), 64)

    def to_bytes(self) -> bytes:
        if not self._parts:
            return b""
        return np.packbits(np.concatenate(self._parts)).tobytes()


class BitReader:
    """Reads the fields a :class:`BitWriter` wrote, in the same order and widths."""

    def __init__(self, data: bytes) -> None:
        self._bits = np.unpackbits(np.frombuffer(data, dtype=np.uint8))
        self.position = 0

    def read(self, count: int, width: int) -> np.ndarray:
        end = self.position + count * width
        if end > self._bits.size:
            raise ValueError(f"truncated: needs {end} bits, has {self._bits.size}")
        chunk = self._bits[self.position : end].reshape(count, width).astype(np.uint64)
        self.position = end
        shifts = np.arange(width - 1, -1, -1, dtype=np.uint64)
        return (chunk << shifts).sum(axis=1, dtype=np.uint64)

    def read_int(self, width: int) -> int:
        return int(self.read(1, width)[0])

    def read_float64(self, count: int) -> np.ndarray:
        return self.read(count, 64).astype("<u8").view("<f8")

"""Where each element of an X3D document starts, for findings located to the column.

libxml2 gives an element's line only.  One pass over the bytes finds every start tag (after
skipping comments, CDATA sections, processing instructions and the DOCTYPE), and the k-th
is the k-th element in document order; libxml2's line (where the tag ends) checks it.  When
the count, or any line, disagrees (an internal entity holding markup, line ends libxml2
counts another way, an encoding that is not ASCII-compatible), the places are not used and
findings keep libxml2's lines alone.
"""

from __future__ import annotations

import re

import numpy as np
from lxml import etree

from vrmltools.syntax.resolve import line_starts
from vrmltools.syntax.transform import char_column

_MARKUP = re.compile(
    rb"<!--.*?-->|<!\[CDATA\[.*?\]\]>|<\?.*?\?>|<!DOCTYPE(?:[^\[>]|\[.*?\])*>|<(?=[^/!?])",
    re.DOTALL,
)
_LINE_LIMIT = 65535  # libxml2 may give no line past this one


class Places:
    """Line and column (in characters, as the VRML97 reader counts them) of each element
    of ``root``, parsed from ``data``, and the text of a line."""

    def __init__(self, data: bytes, root: etree._Element) -> None:
        self.data = data
        # lxml makes a Python proxy per element on demand: kept here, the proxies (and so
        # their ids) stay the ones the reader meets
        self.elements = [e for e in root.iter() if isinstance(e.tag, str)]
        self.starts = line_starts(data)
        self.at: dict[int, tuple[int, int]] = {}
        if b"\x00" not in data[:4]:  # UTF-16 or UTF-32: no byte-wise tags to find
            self.at = self._found()

    def _found(self) -> dict[int, tuple[int, int]]:
        tags = [m.start() for m in _MARKUP.finditer(self.data) if m.end() - m.start() == 1]
        if len(tags) != len(self.elements):
            return {}
        offsets = np.array(tags, dtype=np.int64)
        lines = np.searchsorted(self.starts, offsets, side="right")  # 1-based
        heads = self.starts[lines - 1]
        # libxml2's line is where the start tag ends: at or after ours, before the next tag
        nexts = [*tags[1:], len(self.data)]
        out = {}
        for element, line, offset, head, after in zip(
            self.elements, lines.tolist(), tags, heads.tolist(), nexts, strict=True
        ):
            known = element.sourceline
            if (
                known is not None
                and known < _LINE_LIMIT
                and not (line <= known and self.starts[known - 1] <= after)
            ):
                return {}
            out[id(element)] = (line, char_column(self.data[head:offset], offset - head + 1))
        return out

    def of(self, element: etree._Element) -> tuple[int, int] | None:
        """The element's line and column, or None (then its line alone is known)."""
        return self.at.get(id(element))

    def line(self, number: int) -> str | None:
        """The text of line ``number`` (1-based), when the places hold (else None)."""
        if not self.at or not 0 < number <= len(self.starts):
            return None
        start = int(self.starts[number - 1])
        end = self.data.find(b"\n", start)
        return self.data[start : end if end >= 0 else len(self.data)].decode("utf-8", "replace")

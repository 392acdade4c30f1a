"""One exception tree and one diagnostic type for everything vrmltools reads.

Every problem found in an input is a :class:`Diagnostic`: a stable code from
:mod:`vrmltools.codes`, a severity, a message and a :class:`Location`.  Errors are
raised as :class:`VrmlError` (or a subclass) carrying the diagnostics; warnings are
collected on the result (``scene.diagnostics``) and reading goes on.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field

from vrmltools.codes import CODES


@dataclass(frozen=True)
class Location:
    """A place in an input: 1-based line and column (characters), or a byte offset."""

    file: str | None
    line: int = 0
    column: int = 0
    offset: int | None = None  # byte offset, for binary inputs (streams)

    def __str__(self) -> str:
        name = self.file or "<string>"
        if self.line:
            return f"{name}:{self.line}:{self.column}"
        if self.offset is not None:
            return f"{name}:@{self.offset}"
        return name


# An input's control characters printed as they are could move a terminal's cursor or send
# it commands (an ESC in a string, a lone CR): each is shown as one visible character, so a
# caret under a source line keeps its column.  Line feeds and tabs stay: reports are laid
# out with them.
_VISIBLE = (
    {c: 0x2400 + c for c in range(0x20) if c not in (0x09, 0x0A)}  # Control Pictures
    | {0x7F: 0x2421}
    | {c: 0xFFFD for c in range(0x80, 0xA0)}  # C1 controls have no pictures
)


def printable(text: str) -> str:
    """``text`` with its control characters as visible ones, one for one."""
    return text.translate(_VISIBLE)


@dataclass(frozen=True)
class Diagnostic:
    """One located finding with a stable code; ``str()`` gives the compiler-style form."""

    code: str
    message: str
    location: Location | None = None
    severity: str = ""  # "" means the code's own severity
    source_line: str | None = None
    hint: str | None = None

    def __post_init__(self) -> None:
        if self.code not in CODES:
            raise KeyError(f"unknown diagnostic code {self.code}")
        if not self.severity:
            object.__setattr__(self, "severity", CODES[self.code].severity)

    @property
    def is_error(self) -> bool:
        return self.severity == "error"

    def headline(self) -> str:
        where = f"{self.location}: " if self.location else ""
        return printable(f"{where}{self.severity}: {self.message} [{self.code}]")

    def __str__(self) -> str:
        lines = [self.headline()]
        if self.source_line is not None and self.location and self.location.column:
            text = printable(self.source_line.rstrip("\r\n").expandtabs(1))
            if len(text) > 160:  # keep the caret on screen in minified files
                start = max(0, self.location.column - 80)
                text, caret_at = text[start : start + 160], self.location.column - start
            else:
                caret_at = self.location.column
            lines.append(f"    {text}")
            lines.append("    " + " " * (caret_at - 1) + "^")
        if self.hint:
            lines.append(printable(f"    hint: {self.hint}"))
        return "\n".join(lines)

    def as_dict(self) -> dict[str, object]:
        loc = self.location
        return {
            "code": self.code,
            "severity": self.severity,
            "message": self.message,
            "file": loc.file if loc else None,
            "line": loc.line if loc else None,
            "column": loc.column if loc else None,
            "offset": loc.offset if loc else None,
            "hint": self.hint,
        }


@dataclass
class Diagnostics:
    """An ordered collection of findings, with helpers to add located ones."""

    items: list[Diagnostic] = field(default_factory=list)

    def add(self, diagnostic: Diagnostic) -> None:
        self.items.append(diagnostic)

    def extend(self, diagnostics: Iterable[Diagnostic]) -> None:
        self.items.extend(diagnostics)

    @property
    def errors(self) -> list[Diagnostic]:
        return [d for d in self.items if d.is_error]

    @property
    def warnings(self) -> list[Diagnostic]:
        return [d for d in self.items if not d.is_error]

    def __iter__(self) -> Iterator[Diagnostic]:
        return iter(self.items)

    def __len__(self) -> int:
        return len(self.items)


class VrmlError(Exception):
    """Root of every error vrmltools raises on bad input; carries located diagnostics."""

    default_code = "V100"

    def __init__(
        self,
        message: str | None = None,
        location: Location | None = None,
        *,
        code: str | None = None,
        source_line: str | None = None,
        hint: str | None = None,
        diagnostics: Iterable[Diagnostic] = (),
    ) -> None:
        diags = list(diagnostics)
        if message is not None:
            diags.insert(
                0,
                Diagnostic(
                    code or self.default_code,
                    message,
                    location,
                    "error",
                    source_line,
                    hint,
                ),
            )
        if not diags:
            raise ValueError("VrmlError needs a message or diagnostics")
        self.diagnostics = diags
        super().__init__(str(self.first))

    @property
    def first(self) -> Diagnostic:
        errors = [d for d in self.diagnostics if d.is_error]
        return errors[0] if errors else self.diagnostics[0]

    @property
    def location(self) -> Location | None:
        return self.first.location

    def __str__(self) -> str:
        return str(self.first)

    def report(self) -> str:
        """Every diagnostic, one block each (what the CLI prints)."""
        return "\n".join(str(d) for d in self.diagnostics)


class InputError(VrmlError):
    """The bytes could not be read as text: missing file, corrupt gzip, too large."""

    default_code = "V101"


class OutputError(VrmlError):
    """An output could not be written: a read-only or full disk, a folder in the way."""

    default_code = "V107"


class UnsupportedFormatError(VrmlError):
    """The input is another dialect (VRML 1.0, Open Inventor, X3D classic...)."""

    default_code = "V110"


class VrmlSyntaxError(VrmlError):
    """The text does not follow the VRML97 grammar."""

    default_code = "V200"


class VrmlSemanticError(VrmlError):
    """The text parses but breaks a rule of the standard (types, names, ROUTEs, PROTOs)."""

    default_code = "V300"


class BvhError(VrmlError):
    """A BVH motion-capture file is malformed."""

    default_code = "B100"


class StreamError(VrmlError):
    """A .vas stream file is truncated, corrupt or foreign; the location has the byte offset."""

    default_code = "S100"

    def __init__(
        self,
        message: str,
        location: Location | None = None,
        *,
        packet: int | None = None,
        code: str | None = None,
    ) -> None:
        self.packet = packet
        if packet is not None:
            message = f"packet {packet}: {message}"
        super().__init__(message, location, code=code)


def with_source_lines(
    found: list[Diagnostic], name: str | None, line_of: Callable[[int], str | None]
) -> list[Diagnostic]:
    """The findings located in file ``name`` with the text of the line they point at
    (``line_of(number)``, asked once per line: a minified file is one long line)."""
    lines: dict[int, str | None] = {}
    out = []
    for d in found:
        at = d.location
        if d.source_line is None and at is not None and at.file == name and at.line > 0:
            if at.line not in lines:
                lines[at.line] = line_of(at.line)
            if lines[at.line] is not None:
                d = dataclasses.replace(d, source_line=lines[at.line])
        out.append(d)
    return out

"""Bytes in and out: gzip sniffing, text decoding with a cp1252 fallback, atomic writes."""

from __future__ import annotations

import os
import re
import stat
import tempfile
import zlib
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import BinaryIO, NamedTuple

from vrmltools.errors import Diagnostic, InputError, Location, OutputError

GZIP_MAGIC = b"\x1f\x8b"
UTF8_BOM = b"\xef\xbb\xbf"
MAX_BYTES = 2 * 1024**3  # a decompressed input larger than this is refused (gzip bombs)


def read_bytes(
    path: str | os.PathLike[str], max_bytes: int = MAX_BYTES, found: list[Diagnostic] | None = None
) -> bytes:
    """The file's bytes, gunzipped when they start with the gzip magic, whatever the name
    (:func:`gunzip`'s warnings go to ``found``)."""
    name = os.fspath(path)
    try:
        with open(name, "rb") as handle:
            data = _bounded_read(handle, max_bytes)
    except OSError as error:
        raise InputError(f"cannot read file: {error.strerror}", Location(name)) from None
    if data is None:
        raise InputError(f"the input is larger than {max_bytes} bytes", Location(name), code="V103")
    return gunzip(data, name, max_bytes, found) if data[:2] == GZIP_MAGIC else data


def utf8_text(data: bytes, name: str, fail: Callable[[str, Location], Exception]) -> str:
    """``data`` as UTF-8 text (a BOM dropped); else ``fail(message, place)`` is raised, at
    the line and column of the first byte that is not UTF-8."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        bad = f"not UTF-8 (byte 0x{data[error.start]:02X})"
        raise fail(bad, byte_place(data, error.start, name)) from None


def read_magic(
    path: str, magic: bytes, max_bytes: int = MAX_BYTES, found: list[Diagnostic] | None = None
) -> bytes:
    """:func:`read_bytes` of a binary format that starts with ``magic``: a file that does
    not (after gunzip) is read no further than its first bytes, which the format's reader
    then refuses; so a device, or gzip of gigabytes of zeros, costs nothing.  The file is
    opened once, so a pipe or FIFO reads as a file does."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(1 << 16)
            plain = head
            if head[:2] == GZIP_MAGIC:
                try:
                    plain = zlib.decompressobj(wbits=31).decompress(head, len(magic))
                except zlib.error:
                    plain = magic  # gunzip says what is wrong with it
                if len(plain) < len(magic):
                    plain = magic  # cut short: gunzip says so
            if not plain.startswith(magic):
                return plain[: len(magic)]
            rest = _bounded_read(handle, max_bytes, len(head))
    except OSError as error:
        raise InputError(f"cannot read file: {error.strerror}", Location(path)) from None
    if rest is None:
        raise InputError(f"the input is larger than {max_bytes} bytes", Location(path), code="V103")
    data = head + rest
    return gunzip(data, path, max_bytes, found) if data[:2] == GZIP_MAGIC else data


def byte_place(data: bytes, offset: int, name: str | None) -> Location:
    """Line and column (1-based, in characters of the valid text before it) of a byte
    offset into a text file: where a decoding error points."""
    line_start = data.rfind(b"\n", 0, offset) + 1
    head = data[line_start:offset].decode("utf-8", "replace")
    return Location(name, data.count(b"\n", 0, offset) + 1, len(head) + 1)


def _bounded_read(handle: BinaryIO, max_bytes: int, read: int = 0) -> bytes | None:
    """The file's bytes from where ``handle`` is (``read`` bytes in), or None when the
    file is past ``max_bytes``: a file whole, a device or a pipe (/dev/zero has no end) a
    chunk at a time."""
    info = os.fstat(handle.fileno())
    if stat.S_ISREG(info.st_mode):
        return handle.read() if info.st_size <= max_bytes else None
    chunks, total = [], read
    while chunk := handle.read(1 << 20):
        total += len(chunk)
        if total > max_bytes:
            return None
        chunks.append(chunk)
    return b"".join(chunks)


def gunzip(
    data: bytes, name: str | None, max_bytes: int = MAX_BYTES, found: list[Diagnostic] | None = None
) -> bytes:
    """Inflate every gzip member, bounded in size; a corrupt stream is a located error.
    Bytes after the last member that start no other are ignored, as gunzip does, with a
    warning in ``found`` (a file with something appended is not quite what it says)."""
    out: list[bytes] = []
    total, offset = 0, 0
    while data[:2] == GZIP_MAGIC:
        inflater = zlib.decompressobj(wbits=31)
        try:
            chunk = inflater.decompress(data, max_bytes - total + 1)
        except zlib.error as error:
            at = offset + _failing_byte(data, max_bytes - total + 1)
            raise InputError(
                f"corrupt gzip data ({error})", Location(name, offset=at), code="V102"
            ) from None
        total += len(chunk)
        if total > max_bytes or inflater.unconsumed_tail:
            raise InputError(
                f"gzip data inflates past {max_bytes} bytes", Location(name), code="V103"
            )
        if not inflater.eof:
            raise InputError(
                "corrupt gzip data (the compressed stream ends early)",
                Location(name, offset=offset + len(data)),
                code="V102",
            )
        out.append(chunk)
        offset += len(data) - len(inflater.unused_data)
        data = inflater.unused_data
    if data and found is not None:
        found.append(_trailing(data, name, offset))
    return b"".join(out)


def _failing_byte(member: bytes, limit: int, step: int = 4096) -> int:
    """Where in ``member`` zlib finds it corrupt (so the error points there, not at the
    member's start: a wrong CRC is in the trailer): a copy of the inflater is kept before
    each ``step`` bytes, and the failing step is fed again a byte at a time.  Only on the
    error path, so its cost does not matter."""
    inflater = zlib.decompressobj(wbits=31)
    for start in range(0, len(member), step):
        before = inflater.copy()
        try:
            inflater.decompress(member[start : start + step], limit)
        except zlib.error:
            for k in range(start, min(start + step, len(member))):
                try:
                    before.decompress(member[k : k + 1], limit)
                except zlib.error:
                    return k
            return start
        if inflater.eof:
            break
    return 0


def _trailing(data: bytes, name: str | None, offset: int) -> Diagnostic:
    what = ("zero " if not data.strip(b"\0") else "") + ("byte" if len(data) == 1 else "bytes")
    return Diagnostic(
        "V108", f"{len(data)} {what} after the gzip data, ignored", Location(name, offset=offset)
    )


class Encoding(NamedTuple):
    """A text encoding that is not ASCII-compatible, as a file's first bytes show it."""

    name: str  # as people write it: UTF-16LE, EBCDIC
    codec: str  # Python's
    bom: int  # bytes of its byte order mark at the start (0: none)


# the byte order marks of XML 1.0 appendix F (UTF-32's first: FF FE starts both)
_BOMS = (
    (b"\x00\x00\xfe\xff", Encoding("UTF-32BE", "utf-32-be", 4)),
    (b"\xff\xfe\x00\x00", Encoding("UTF-32LE", "utf-32-le", 4)),
    (b"\xfe\xff", Encoding("UTF-16BE", "utf-16-be", 2)),
    (b"\xff\xfe", Encoding("UTF-16LE", "utf-16-le", 2)),
)
# without a mark, the NUL bytes around a first ASCII character (x: not NUL)
_NUL_PATTERNS = (
    (re.compile(rb"\x00\x00\x00[^\x00]"), Encoding("UTF-32BE", "utf-32-be", 0)),
    (re.compile(rb"[^\x00]\x00\x00\x00"), Encoding("UTF-32LE", "utf-32-le", 0)),
    (re.compile(rb"\x00[^\x00]\x00[^\x00]"), Encoding("UTF-16BE", "utf-16-be", 0)),
    (re.compile(rb"[^\x00]\x00[^\x00]\x00"), Encoding("UTF-16LE", "utf-16-le", 0)),
)
EBCDIC = Encoding("EBCDIC", "cp037", 0)
# how VRML97 and XML files start, in EBCDIC (after its space, tab, CR, LF and NEL)
_EBCDIC_STARTS = ("#VRML", "<?xml", "<X3D")
_EBCDIC_SPACE = b"\x40\x05\x0d\x25\x15"


def wide_encoding(data: bytes) -> Encoding | None:
    """The encoding of a text in UTF-16 or UTF-32 (by its byte order mark, or by the NUL
    bytes of its first characters, when they are ASCII) or EBCDIC (by a first ``#VRML``,
    ``<?xml`` or ``<X3D``); None for UTF-8 and the other ASCII-compatible ones."""
    for mark, encoding in _BOMS:
        if data.startswith(mark):
            return encoding
    for pattern, encoding in _NUL_PATTERNS:
        if pattern.match(data) and _is_plain_text(data[:64], encoding.codec):
            return encoding
    if data[:64].lstrip(_EBCDIC_SPACE)[:5].decode("cp037").startswith(_EBCDIC_STARTS):
        return EBCDIC
    return None


def _is_plain_text(head: bytes, codec: str) -> bool:
    """Whether ``head`` reads as text: printable characters and line breaks, as the start
    of a world is (binary data with NUL bytes is not)."""
    text = head.decode(codec, "ignore")
    return "".join(text.split()).isprintable()


def not_read(encoding: Encoding, name: str | None, reads: str) -> InputError:
    """The error for a file in an encoding its reader does not take (V115); ``reads`` says
    which it does."""
    return InputError(
        f"the file is {encoding.name} text; {reads}",
        Location(name, 1, 1),
        code="V115",
        hint="save it as UTF-8",
    )


def nth_line(data: bytes, line: int) -> bytes | None:
    """Line ``line`` (1-based, LF-ended) of ``data``, for an error's source line; None past
    the end."""
    if line <= 0:
        return None
    start = 0
    for _ in range(line - 1):
        start = data.find(b"\n", start) + 1
        if start == 0:
            return None
    end = data.find(b"\n", start)
    return data[start : end if end >= 0 else len(data)]


def lone_cr_as_lf(data: bytes) -> bytes:
    """``data`` with each CR that is not before an LF made an LF: VRML97 ends lines at CR,
    LF or CRLF (old Mac files, and files edited on both), the readers count LFs."""
    if b"\r" not in data or data.count(b"\r") == data.count(b"\r\n"):
        return data
    return re.sub(rb"\r(?!\n)", b"\n", data)


def to_utf8(data: bytes, name: str | None) -> tuple[bytes, list[Diagnostic]]:
    """The input as UTF-8 bytes (a BOM dropped); bytes that are not UTF-8 are read as
    Windows-1252, with a located warning.  Checked in slices, so no decoded copy is kept."""
    if data.startswith(UTF8_BOM):
        data = data[len(UTF8_BOM) :]
    bad = first_non_utf8(data)
    if bad is None:
        return data, []
    line = data.count(b"\n", 0, bad) + 1
    start = data.rfind(b"\n", 0, bad) + 1
    end = data.find(b"\n", bad)
    try:
        text = data.decode("cp1252")
    except UnicodeDecodeError:  # the five bytes cp1252 leaves undefined
        text = data.decode("latin-1")
    source = data[start : end if end >= 0 else len(data)].decode("cp1252", "replace")
    column = len(data[start:bad].decode("cp1252", "replace")) + 1
    warning = Diagnostic(
        "V104",
        f"byte 0x{data[bad]:02X} is not UTF-8; the file is read as Windows-1252",
        Location(name, line, column),
        source_line=source,
    )
    return text.encode("utf-8"), [warning]


def first_non_utf8(data: bytes, chunk: int = 1 << 20) -> int | None:
    """Offset of the first byte that is not valid UTF-8, or None (checked slice by slice)."""
    if data.isascii():
        return None
    offset = 0
    while offset < len(data):
        end = min(offset + chunk, len(data))
        back = 0
        while end < len(data) and back < 3 and 0x80 <= data[end] <= 0xBF:
            end -= 1  # do not cut a character in two
            back += 1
        if end <= offset:
            end = min(offset + chunk, len(data))
        try:
            data[offset:end].decode("utf-8")
        except UnicodeDecodeError as error:
            return offset + error.start
        offset = end
    return None


Data = bytes | Iterable[bytes]


def write_text(path: str | os.PathLike[str], text: str | Iterable[str]) -> None:
    """Write UTF-8 text atomically; ``text`` may come in pieces (written as they come)."""
    pieces = [text] if isinstance(text, str) else text
    write_bytes(path, (piece.encode("utf-8") for piece in pieces))


def write_bytes(path: str | os.PathLike[str], data: Data) -> None:
    """Write atomically: a temporary file beside the target, then a rename; raises
    :class:`OutputError` when it cannot (and leaves nothing behind)."""
    write_files([(path, data)])


def write_files(files: Sequence[tuple[str | os.PathLike[str], Data]]) -> None:
    """Write files that belong together (a structure and its stream) as a set: each to
    a temporary file beside it, and only when all are written, all renamed, so a failed
    write leaves none of them new or replaced."""
    # through a symlink to its file (the link stays a link)
    targets = [(Path(os.path.realpath(path)), data) for path, data in files]
    for target, _ in targets:
        if target.is_dir():
            raise OutputError("cannot write file: it is a folder", Location(str(target)))
    regular = []
    for target, data in targets:
        if _is_device(target):  # /dev/null, a FIFO: written into, never replaced
            _write_into(target, data)
        else:
            regular.append((target, data))
    written: list[tuple[str, Path]] = []
    try:
        for target, data in regular:
            written.append((_temporary(target, data), target))
        for tmp, target in written:
            try:
                os.replace(tmp, target)
            except OSError as error:
                raise _cannot_write(target, error) from None
    finally:
        for tmp, _ in written:
            Path(tmp).unlink(missing_ok=True)


NAME_MAX = 255  # bytes of a file name on the usual file systems


def _temporary_prefix(target: Path) -> str:
    """``.NAME.``, NAME cut so that the temporary name (8 random characters and ``.tmp``
    more) is no longer than a name may be: a target of 255 bytes can be written."""
    room = NAME_MAX - 14  # the two dots, mkstemp's 8 characters and ".tmp"
    return f".{os.fsdecode(os.fsencode(target.name)[:room])}."


def _temporary(target: Path, data: Data) -> str:
    """``data`` in a new temporary file beside ``target``, on disk, with the mode a new
    file gets; its name."""
    try:
        prefix = _temporary_prefix(target)
        fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=".tmp", dir=target.parent)
    except OSError as error:
        raise _cannot_write(target, error) from None
    try:
        with os.fdopen(fd, "wb") as handle:
            for chunk in _chunks(data):
                handle.write(chunk)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, _mode_for(target))  # mkstemp makes 0600
    except BaseException as error:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(error, OSError):
            raise _cannot_write(target, error) from None
        raise
    return tmp


def _mode_for(target: Path) -> int:
    """The mode of the file replaced (--force keeps a private file private), else the
    usual mode of a new file."""
    try:
        return stat.S_IMODE(target.stat().st_mode)
    except OSError:
        return 0o666 & ~_umask()


def _is_device(path: Path) -> bool:
    """An existing output that is neither a regular file nor a folder (a device, a FIFO)."""
    return path.exists() and not path.is_file() and not path.is_dir()


def _write_into(target: Path, data: Data) -> None:
    try:
        with open(target, "wb") as handle:
            for chunk in _chunks(data):
                handle.write(chunk)
    except OSError as error:
        raise _cannot_write(target, error) from None


def _chunks(data: Data) -> Iterable[bytes]:
    return [data] if isinstance(data, bytes | bytearray) else data


def _cannot_write(target: Path, error: OSError) -> OutputError:
    reason = error.strerror or str(error)
    return OutputError(f"cannot write file: {reason}", Location(str(target)))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask

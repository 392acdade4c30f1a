"""From tokens to raw model objects, inside the LALR parser (no parse tree is kept).

The transformer is stateless: it builds :class:`RawNode` objects whose field values are still
*raw* (untyped): :class:`Numbers`, ``str``, ``bool``, ``None`` (NULL), :class:`UseRef`,
:class:`RawNode` or :class:`RawList`.  The resolver gives them their types afterwards, in
document order, with VRML's scoping rules.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np
from lark import Token, Transformer, v_args

from vrmltools.errors import Location
from vrmltools.model.scene import ExternProtoDeclaration, FieldDecl, ProtoDeclaration, Route

_COMMENT = re.compile(rb"#[^\n\r]*")
_ESCAPE = re.compile(r"\\(.)", re.DOTALL)
_WORD = re.compile(r"#[^\n\r]*|[^\s,]+")
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


@dataclass(frozen=True)
class RawPlace(Location):
    """A place as the parser counts it: byte columns and the byte offset, no file name yet
    (the resolver makes a :class:`Location` of it)."""


def char_column(line: bytes, byte_column: int) -> int:
    """The parser counts bytes; people count characters."""
    head = line[: byte_column - 1]
    return byte_column if head.isascii() else len(head.decode("utf-8", "replace")) + 1


@dataclass(eq=False)
class Numbers:
    """A run of numbers as read: doubles (or the text, for hex), and where it starts."""

    values: np.ndarray | None  # float64; None when the run holds hex integers or a bad number
    text: str | None  # kept only for hex runs
    integral: bool  # written without '.', 'e' or 'E'
    line: int
    column: int
    error: str | None = None  # a malformed number ("1..2"), reported when the value is typed

    def __len__(self) -> int:
        if self.values is not None:
            return int(self.values.size)
        return len((self.text or "").split())


@dataclass(eq=False)
class UseRef:
    name: str
    location: Location


class RawList(list[Any]):
    """The items of a ``[ ... ]`` value, before typing; ``nulls`` are where its NULL items
    (None) are, in order."""

    nulls: tuple[Location, ...] = ()


@dataclass(frozen=True)
class _Null:
    """NULL as the parser meets it, with its place; a value holds None (:func:`_value`)."""

    location: Location


def _value(raw: Any) -> Any:
    return None if isinstance(raw, _Null) else raw


@dataclass(eq=False)
class Word:
    """A bare identifier where a value goes (not VRML97; extension nodes and old files)."""

    text: str
    location: Location


@dataclass(eq=False)
class Meta:
    """X3D's ``META "name" "content"`` statement, found in some VRML97 files."""

    name: str
    content: str
    location: Location


@dataclass(eq=False)
class RawNode:
    """A node as written: type, DEF name, body elements in order."""

    type: str
    location: Location  # at the DEF name when there is one, else at the type
    elements: list[Any]  # RawField, RawIs, FieldDecl, Route, PROTO declarations
    name: str | None = None
    type_location: Location | None = None  # at the type, DEF or not


@dataclass(eq=False)
class RawField:
    name: str
    value: Any
    location: Location


@dataclass(eq=False)
class RawIs:
    name: str
    interface_name: str
    location: Location


def numbers_from_text(text: bytes, line: int = 0, column: int = 0) -> Numbers:
    source = text
    if b"#" in text:
        text = _COMMENT.sub(b" ", text)
    if b"," in text:
        text = text.replace(b",", b" ")
    integral = not (b"." in text or b"e" in text or b"E" in text)
    if b"x" in text or b"X" in text:
        return Numbers(None, text.decode("ascii"), integral, line, column)
    try:
        values = _read_numbers(text)
    except ValueError:
        return bad_number(source.decode("utf-8", "replace"), line, column)
    return Numbers(values, None, integral, line, column)


_AS_ONE_LINE = bytes.maketrans(b"\n\r\t\f\v", b"     ")
_LONG_RUN = 1024  # bytes: from about here loadtxt's C parser beats float word by word


def _read_numbers(text: bytes) -> np.ndarray:
    """The numbers of a run of them separated by white space, as ``float`` reads each
    (overflow to inf, which the resolver warns of); ValueError for any other word.  A
    short run (most fields: ``translation 1 2 3``) is split and converted word by word,
    about 1 µs against 2 for ``fromstring`` and 5.5 for ``loadtxt``; a long one goes to
    numpy's ``loadtxt``, 1.6-2.4 times ``fromstring``'s speed on the paper scene's runs,
    as one line (else it counts the fields of each)."""
    if len(text) < _LONG_RUN:
        return np.array(text.split(), dtype=np.float64)
    line = text.translate(_AS_ONE_LINE).decode("latin-1")
    if not line.strip():
        return np.zeros(0)
    return np.loadtxt([line], dtype=np.float64, ndmin=1, comments=None)


def bad_number(source: str, line: int, column: int) -> Numbers:
    """The run holds a malformed number: find it, for a located error."""
    for match in _WORD.finditer(source):
        word = match.group()
        if not word.startswith("#") and not _NUMBER.fullmatch(word):
            before = source[: match.start()]
            newlines = before.count("\n")
            col = match.start() - before.rfind("\n") if newlines else column + match.start()
            return Numbers(None, None, False, line + newlines, col, f"bad number {word!r}")
    return Numbers(None, None, False, line, column, "bad number")


class OddString(str):
    """A string with a backslash before a character other than ``"`` or ``\\``: no escape
    in VRML97 (5.9, SFString), so it is kept as written (a Script's ``"\\n"`` stays for
    JavaScript to read); ``place`` is where the first such backslash is, ``escape`` the two
    characters.  The resolver warns (V205) and keeps a plain ``str``."""

    place: RawPlace
    escape: str


_BYTE_ESCAPE = re.compile(rb"\\(.)", re.DOTALL)


def string_token(token: bytes, line: int, column: int) -> str:
    """The contents of a string token (:func:`decode_string`), an :class:`OddString` when
    a backslash escapes nothing."""
    if b"\\" not in token:  # the usual string: one scan, no escapes to undo
        return token[1:-1].decode("utf-8")
    text = decode_string(token)
    odd = next(
        (m for m in _BYTE_ESCAPE.finditer(token, 1, len(token) - 1) if m[1] not in b'"\\'), None
    )
    if odd is None:
        return text
    start = odd.start()
    newline = token.rfind(b"\n", 0, start)
    out = OddString(text)
    out.place = RawPlace(
        None,
        line + token.count(b"\n", 0, start),
        column + start if newline < 0 else start - newline,
    )
    out.escape = odd[0].decode("utf-8", "replace")
    return out


def decode_string(token: bytes) -> str:
    """The contents of a string token: only ``\\"`` and ``\\\\`` are escapes."""
    body = token[1:-1].decode("utf-8")
    if "\\" not in body:
        return body
    return _ESCAPE.sub(lambda m: m.group(1) if m.group(1) in '"\\' else m.group(0), body)


class Builder(Transformer[Token, Any]):
    """Lark callbacks.  Stateless, so one parser serves every parse; locations carry no file
    name here (the resolver adds it)."""

    def __init__(self) -> None:
        super().__init__(visit_tokens=True)

    @staticmethod
    def _loc(token: Token) -> Location:
        return RawPlace(None, token.line or 0, token.column or 0, token.start_pos)

    # terminals -------------------------------------------------------------------------
    def NUMBERS(self, token: Token) -> Numbers:
        return numbers_from_text(utf8(token), token.line or 0, token.column or 0)

    def STRING(self, token: Token) -> str:
        return string_token(utf8(token), token.line or 0, token.column or 0)

    def TRUE(self, token: Token) -> bool:
        return True

    def FALSE(self, token: Token) -> bool:
        return False

    def NULL(self, token: Token) -> _Null:
        return _Null(self._loc(token))

    # values ------------------------------------------------------------------------------
    def mfvalue(self, items: list[Any]) -> RawList:
        out = RawList(_value(item) for item in items)
        out.nulls = tuple(item.location for item in items if isinstance(item, _Null))
        return out

    @v_args(inline=True)
    def value_start(self, value: Any) -> Any:
        return _value(value)

    @v_args(inline=True)
    def word(self, token: Token) -> Word:
        return Word(_s(token), self._loc(token))

    @v_args(inline=True)
    def meta(self, keyword: Token, name: str, content: str) -> Meta:
        return Meta(name, content, self._loc(keyword))

    # nodes -------------------------------------------------------------------------------
    def node(self, children: list[Any]) -> RawNode:
        type_token = children[0]
        at = self._loc(type_token)
        return RawNode(_s(type_token), at, children[1:], type_location=at)

    @v_args(inline=True)
    def def_node(self, name: Token, node: RawNode) -> RawNode:
        node.name = _s(name)
        node.location = self._loc(name)
        return node

    @v_args(inline=True)
    def use(self, name: Token) -> UseRef:
        return UseRef(_s(name), self._loc(name))

    @v_args(inline=True)
    def field(self, name: Token, value: Any) -> RawField:
        return RawField(_s(name), _value(value), self._loc(name))

    @v_args(inline=True)
    def is_field(self, name: Token, interface_name: Token) -> RawIs:
        return RawIs(_s(name), _s(interface_name), self._loc(name))

    # declarations ------------------------------------------------------------------------
    @v_args(inline=True)
    def event_decl(
        self, kind: Token, ftype: Token, name: Token, is_ref: Token | None = None
    ) -> FieldDecl:
        return FieldDecl(_s(kind), _s(ftype), _s(name), None, _opt(is_ref), self._loc(kind))

    def field_decl(self, children: list[Any]) -> FieldDecl:
        kind, ftype, name, rest = children
        if isinstance(rest, Token) and rest.type == "ID":  # `field T n IS x`
            return FieldDecl(_s(kind), _s(ftype), _s(name), None, _s(rest), self._loc(kind))
        return FieldDecl(_s(kind), _s(ftype), _s(name), _value(rest), None, self._loc(kind))

    @v_args(inline=True)
    def extern_decl(self, kind: Token, ftype: Token, name: Token) -> FieldDecl:
        return FieldDecl(_s(kind), _s(ftype), _s(name), None, None, self._loc(kind))

    def proto(self, children: list[Any]) -> ProtoDeclaration:
        name = children[0]
        interface = [c for c in children[1:] if isinstance(c, FieldDecl)]
        body = [c for c in children[1:] if not isinstance(c, FieldDecl)]
        return ProtoDeclaration(_s(name), interface, body, self._loc(name))

    def externproto(self, children: list[Any]) -> ExternProtoDeclaration:
        name, *decls, urls = children  # the urls are typed later
        return ExternProtoDeclaration(_s(name), decls, _value(urls), self._loc(name))

    @v_args(inline=True)
    def route(self, src: Token, src_field: Token, dst: Token, dst_field: Token) -> Route:
        route = Route(_s(src), _s(src_field), _s(dst), _s(dst_field), self._loc(src))
        route.target_location = self._loc(dst)
        return route

    def start(self, children: list[Any]) -> list[Any]:
        return children


def utf8(token: Token) -> bytes:
    """A token's UTF-8 bytes: the parser reads the file's bytes as Latin-1 (one character a
    byte), so its tokens are plain str slices and its columns count bytes."""
    text: str = token.value
    return text.encode("latin-1")


def _s(token: Token) -> str:
    """The text of a token."""
    return utf8(token).decode("utf-8")


def _opt(token: Token | None) -> str | None:
    return None if token is None else _s(token)

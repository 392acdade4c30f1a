"""VRML97 DEF names as X3D IDs and back.

An X3D DEF is an XML ``ID``: an NCName, unique in the whole document.  VRML97 names may hold
characters an NCName may not (``: ( ) | ! $ ...``), and the same name may be DEFined again or
in each PROTO body.  ``encode_name`` escapes every character outside ``[A-Za-z0-9_-]`` (and a
first character that cannot start a name) as ``_xHHHH_``, like .NET's ``XmlConvert``; a name's
second and later use in a document gets ``.2``, ``.3`` ... (VRML97 names never hold a ``.``).
``decode_id`` undoes both, so the reader gets the VRML97 names back.  (A VRML97 name never
holds a ``.``.)

``as_nmtoken`` makes a string an XML ``NMTOKEN`` (the type of the X3D H-Anim nodes' ``name``),
as the writer writes H-Anim names; unlike an ID this is not undone.
"""

from __future__ import annotations

import re
from functools import cache

from lxml import etree

from vrmltools.model.names import FIRST_CHAR, NAME_CHAR

_ESCAPE = re.compile(r"_x([0-9A-F]{8}|[0-9A-F]{4})_")
_SUFFIX = re.compile(r"\.[1-9][0-9]*\Z")
_PLAIN = re.compile(r"[A-Za-z_][A-Za-z0-9_\-]*\Z")
_PLAIN_TOKEN = re.compile(r"[A-Za-z0-9_.:\-]+\Z")  # the ASCII characters an NMTOKEN holds
_TOKEN_SCHEMA = b"""<xs:schema xmlns:xs="http://www.w3.org/2001/XMLSchema">
<xs:element name="t"><xs:complexType><xs:attribute name="v" type="xs:NMTOKEN"/>
</xs:complexType></xs:element></xs:schema>"""


def escape(char: str) -> str:
    code = ord(char)
    return f"_x{code:04X}_" if code <= 0xFFFF else f"_x{code:08X}_"


def encode_name(name: str) -> str:
    """The NCName for a VRML97 name (the name itself when it already is a plain one)."""
    if _PLAIN.match(name) and "_x" not in name:
        return name
    out = []
    for index, char in enumerate(name):
        plain = char.isascii() and (char.isalnum() or char in "_-")
        if index == 0 and not (char.isascii() and (char.isalpha() or char == "_")):
            plain = False
        if char == "_" and _ESCAPE.match(name, index):
            plain = False  # a literal "_x0041_" must not read back as "A"
        out.append(char if plain else escape(char))
    return "".join(out)


def as_nmtoken(text: str) -> str:
    """``text`` as an XML NMTOKEN (XML 1.0 ``Nmtoken``: one or more name characters): white
    space at either end left out, and each other character no name holds written ``_``
    ("Humanoid Root" is ``Humanoid_Root``); "" when nothing is left (an NMTOKEN cannot be
    empty)."""
    if _PLAIN_TOKEN.match(text):
        return text
    return "".join(c if _token_char(c) else "_" for c in text.strip())


@cache
def _token_char(char: str) -> bool:
    """Whether an NMTOKEN holds ``char``: ASCII ones by the rule; others as libxml2's schema
    check has it (the 4th edition of XML 1.0's name characters, which the 5th edition's
    wider rule also admits), asked once per character."""
    if char.isascii():
        return bool(_PLAIN_TOKEN.match(char))
    element = etree.Element("t")
    try:
        element.set("v", char)
    except ValueError:  # a character XML cannot hold at all
        return False
    return _token_schema().validate(element)


@cache
def _token_schema() -> etree.XMLSchema:
    return etree.XMLSchema(etree.fromstring(_TOKEN_SCHEMA))


def decode_id(value: str, defined: set[str] | frozenset[str] = frozenset()) -> str:
    """The VRML97 name an X3D ID stands for.  ``defined`` holds the IDs met so far: a ``.N``
    suffix is ours only on a name already DEFined (Blender's ``Box.001`` is left alone); a
    remaining ``.`` (not allowed in VRML97 names) becomes ``_``; an escape is undone only
    where its character may stand in a VRML97 name."""
    base = numbered_base(value)
    if base is not None and base in defined:
        value = base
    if "_x" in value:
        value = _ESCAPE.sub(_unescaped, value)
    return value.replace(".", "_")


def numbered_base(x3d_id: str) -> str | None:
    """``Name`` of an ID ``Name.N`` (the writer's way of DEFining ``Name`` again), else None."""
    base = _SUFFIX.sub("", x3d_id)
    return base if base != x3d_id else None


def _unescaped(match: re.Match[str]) -> str:
    """The character of an escape, where a VRML97 name may hold it; else the escape as
    written (a space, a brace, a surrogate, NUL: not one of ours)."""
    code = int(match.group(1), 16)
    char = chr(code) if code <= 0x10FFFF else ""
    rule = FIRST_CHAR if match.start() == 0 else NAME_CHAR
    return char if char and rule.match(char) else match.group(0)


class IdTable:
    """Assigns each DEF'd node its document-unique ID, on first need (DEF, USE or ROUTE)."""

    def __init__(self) -> None:
        self.by_node: dict[int, str] = {}
        self.taken: set[str] = set()
        # encoded name -> the highest number it was given: the n-th DEF of one name is
        # numbered at once, not after trying the n - 1 IDs before it (a world of one name
        # was quadratic).  An encoded name holds no ".", so a base's IDs are taken in order
        self.last: dict[str, int] = {}

    def id_of(self, key: int, name: str) -> str:
        found = self.by_node.get(key)
        if found is not None:
            return found
        base = encode_name(name)
        count = self.last.get(base, 0) + 1
        candidate = base if count == 1 else f"{base}.{count}"
        while candidate in self.taken:
            count += 1
            candidate = f"{base}.{count}"
        self.last[base] = count
        self.taken.add(candidate)
        self.by_node[key] = candidate
        return candidate

"""Telling X3D XML from VRML97 by its first bytes (no XML library needed for that)."""

from __future__ import annotations


def looks_like_x3d_xml(data: bytes) -> bool:
    """An XML document (``<?xml``) or an ``<X3D`` element at the start, after a BOM/space."""
    head = data[:256].removeprefix(b"\xef\xbb\xbf")
    if head.startswith((b"\xff\xfe", b"\xfe\xff")):  # UTF-16, as XML allows (its BOM says which)
        head = head.decode("utf-16", "ignore").encode("utf-8")
    return head.lstrip().startswith((b"<?xml", b"<X3D", b"<!DOCTYPE X3D"))

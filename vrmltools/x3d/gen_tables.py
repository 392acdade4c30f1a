"""Regenerate ``x3d_nodes.tsv`` and ``x3d_fields.tsv`` from the official X3D XML Schema.

Run ``python -m vrmltools.x3d.gen_tables SCHEMA.xsd OUTDIR``.  The tables hold, per concrete
X3D node: its component and level, default ``containerField``, whether ROUTE and
ProtoDeclare statements may stand among its children (``statements``) and the
``containerField`` values the schema admits when it lists them (``containerFields``, space
separated; empty: any NMTOKEN); per attribute: X3D field type, default, value range
(``minInclusive``/``maxInclusive``, and ``minExclusive``/``maxExclusive`` for the bounds
a value may not reach) and the component level it needs when it differs from the node's.
Node-valued fields (``SFNode``/``MFNode``, listed in the schema's ``appinfo``) are rows too,
without a default.
``tests/test_x3d_tables.py`` checks the shipped tables against the schema when it is
present.
"""

from __future__ import annotations

import sys
from pathlib import Path

from lxml import etree

XS = "{http://www.w3.org/2001/XMLSchema}"
NOT_FIELDS = {"DEF", "USE", "class", "containerField", "componentName", "componentLevel"}
NODE_HEADER = ("node", "component", "level", "containerField", "statements", "containerFields")
STATEMENTS = "ChildContentModelSceneGraphStructure"  # ROUTE, ProtoDeclare, IMPORT ...
FIELD_HEADER = (
    "node",
    "field",
    "type",
    "default",
    "min",
    "max",
    "minExclusive",
    "maxExclusive",
    "component",
    "level",
)
BOUNDS = ("minInclusive", "maxInclusive", "minExclusive", "maxExclusive")


def _appinfo(element: etree._Element, name: str) -> str:
    for attr in element.findall(f"{XS}annotation/{XS}appinfo/{XS}attribute"):
        if attr.get("name") == name:
            return attr.get("fixed", "")
    return ""


class Schema:
    def __init__(self, path: str) -> None:
        root = etree.parse(path, etree.XMLParser(resolve_entities=False, no_network=True)).getroot()
        self.simple = {e.get("name"): e for e in root.iter(f"{XS}simpleType") if e.get("name")}
        self.complex = {e.get("name"): e for e in root.findall(f"{XS}complexType")}
        self.elements = {e.get("name"): e for e in root.findall(f"{XS}element")}
        self.groups = {e.get("name"): e for e in root.findall(f"{XS}group")}

    def admits_statements(self, parts: list[etree._Element]) -> bool:
        """Whether these parts of a node's definition hold the statements' group, directly
        or through the groups they refer to."""
        seen: set[str] = set()
        todo = [g.get("ref", "") for part in parts for g in part.iter(f"{XS}group")]
        while todo:
            name = todo.pop()
            if name == STATEMENTS:
                return True
            if name in seen or name not in self.groups:
                continue
            seen.add(name)
            todo.extend(g.get("ref", "") for g in self.groups[name].iter(f"{XS}group"))
        return False

    def field_type(self, attr: etree._Element) -> tuple[str, ...]:
        """(X3D field type, minInclusive, maxInclusive, minExclusive, maxExclusive) of an
        attribute, each bound the nearest restriction's that gives it ("": none)."""
        name = attr.get("type")
        restriction = None
        if name is None:
            restriction = attr.find(f"{XS}simpleType/{XS}restriction")
        else:
            name = name.removeprefix("xs:")
            if not name.startswith(("SF", "MF")) and name in self.simple:
                restriction = self.simple[name].find(f"{XS}restriction")
        bounds = dict.fromkeys(BOUNDS, "")
        while restriction is not None:
            for facet in BOUNDS:
                bounds[facet] = bounds[facet] or _facet(restriction, facet)
            base = (restriction.get("base") or "").removeprefix("xs:")
            if base.startswith(("SF", "MF")) or base not in self.simple:
                name = base
                break
            restriction = self.simple[base].find(f"{XS}restriction")
        if not name or not name.startswith(("SF", "MF")):
            name = "SFString"  # enumerations (NMTOKEN, string choices)
        return (name, *bounds.values())

    def container_fields(self, attr: etree._Element) -> str:
        """The ``containerField`` values a node's attribute admits, when its type lists them
        (space separated), else "" (any NMTOKEN)."""
        name = (attr.get("type") or "").removeprefix("xs:")
        restriction = self.simple[name].find(f"{XS}restriction") if name in self.simple else None
        if restriction is None:
            return ""
        return " ".join(e.get("value", "") for e in restriction.findall(f"{XS}enumeration"))

    def chain(self, element: etree._Element) -> list[etree._Element]:
        """The element's complexType content and every base type it extends, nearest first."""
        found = []
        own = element.find(f"{XS}complexType")
        if own is not None and own.find(f"{XS}complexContent") is None:
            found.append(own)  # a type of its own (MetadataSet), no base
        ext = element.find(f"{XS}complexType/{XS}complexContent/{XS}extension")
        while ext is not None:
            found.append(ext)
            base = self.complex.get(ext.get("base"))
            if base is None:
                break
            found.append(base)
            ext = base.find(f"{XS}complexContent/{XS}extension")
        return found

    def node_rows(self) -> tuple[list[tuple[str, ...]], list[tuple[str, ...]]]:
        nodes: list[tuple[str, ...]] = []
        fields: list[tuple[str, ...]] = []
        for name, element in sorted(self.elements.items()):
            chain = self.chain(element)
            container = next(
                (
                    a
                    for part in chain
                    for a in part.findall(f"{XS}attribute")
                    if a.get("name") == "containerField"
                ),
                None,
            )
            if container is None:
                continue  # not a node (statements, head, meta ...)
            component = _appinfo(element, "componentName")
            level = _appinfo(element, "componentLevel")
            statements = "1" if self.admits_statements([element, *chain]) else ""
            choices = self.container_fields(container)
            nodes.append(
                (name, component, level, container.get("default", ""), statements, choices)
            )
            seen: set[str] = set()
            for part in [element, *chain]:
                for attr in part.findall(f"{XS}attribute"):
                    fname = attr.get("name")
                    if fname in NOT_FIELDS or fname in seen or fname is None:
                        continue
                    seen.add(fname)
                    ftype, *bounds = self.field_type(attr)
                    need = (_appinfo(attr, "componentName"), _appinfo(attr, "componentLevel"))
                    fields.append((name, fname, ftype, attr.get("default", ""), *bounds, *need))
                info = part if part.tag == f"{XS}complexType" else element
                for child in info.findall(f"{XS}annotation/{XS}appinfo/{XS}element"):
                    fname = child.get("name")
                    if fname in ("IS", None) or fname in seen:
                        continue
                    seen.add(fname)
                    node_type = child.get("type", "MFNode")
                    fields.append((name, fname, node_type, "", "", "", "", "", "", ""))
        return nodes, fields


def _facet(restriction: etree._Element, name: str) -> str:
    facet = restriction.find(f"{XS}{name}")
    return "" if facet is None else facet.get("value", "")


def write_tables(schema_path: str, outdir: str) -> None:
    nodes, fields = Schema(schema_path).node_rows()
    out = Path(outdir)
    for filename, header, rows in (
        ("x3d_nodes.tsv", NODE_HEADER, nodes),
        ("x3d_fields.tsv", FIELD_HEADER, fields),
    ):
        text = "\n".join("\t".join(row) for row in [header, *rows]) + "\n"
        (out / filename).write_text(text, encoding="utf-8")


if __name__ == "__main__":  # pragma: no cover
    if len(sys.argv) != 3 or not Path(sys.argv[1]).is_file() or not Path(sys.argv[2]).is_dir():
        sys.exit("usage: python -m vrmltools.x3d.gen_tables SCHEMA.xsd OUTDIR (an existing folder)")
    write_tables(sys.argv[1], sys.argv[2])

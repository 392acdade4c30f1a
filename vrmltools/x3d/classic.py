"""The X3D classic encoding (ISO/IEC 19776-2, ``.x3dv``), written from the X3D XML tree.

The XML writer decides everything once (profile, components, renames, clamps, what is
dropped); this module only re-encodes its tree, as 19776-2 maps one encoding onto the other:
elements become ``Type { ... }``, attributes become fields in classic syntax (typed through the
node tables and the PROTO interfaces met so far), ``containerField`` groups child nodes into
fields, ``field`` declarations keep their X3D access names, ``IS``/``connect`` become
``field IS item``.  Names are the VRML97 ones again (classic names are not XML IDs), but
for a ``:``, which the classic grammar makes a token of its own.
"""

from __future__ import annotations

import re

from lxml import etree

from vrmltools.errors import Diagnostic
from vrmltools.model.scene import Scene
from vrmltools.x3d.encoding import quote
from vrmltools.x3d.ids import decode_id, escape
from vrmltools.x3d.tables import CLASSIC_HEADER, x3d_fields, x3d_nodes
from vrmltools.x3d.writer import to_x3d

INDENT = "  "


class ClassicWriter:
    """Walks one X3D XML tree; remembers PROTO interfaces and the IDs met (for names)."""

    def __init__(self) -> None:
        self.protos: dict[str, dict[str, str]] = {}  # PROTO name -> field -> type
        self.defined: set[str] = set()

    def name(self, x3d_id: str) -> str:
        return classic_id(x3d_id, self.defined)

    def document(self, root: etree._Element) -> str:
        lines = [CLASSIC_HEADER, f"PROFILE {root.get('profile', 'Immersive')}"]
        head = root.find("head")
        if head is not None:
            for component in head.iterfind("component"):
                lines.append(f"COMPONENT {component.get('name')}:{component.get('level')}")
            for meta in head.iterfind("meta"):
                lines.append(f"META {quote(meta.get('name', ''))} {quote(meta.get('content', ''))}")
        lines.append("")
        scene = root.find("Scene")
        if scene is not None:
            lines.extend(self.statement(e, "") for e in _elements(scene))
        return "\n".join(lines) + "\n"

    # statements --------------------------------------------------------------------------

    def statement(self, element: etree._Element, indent: str) -> str:
        tag = element.tag
        if tag == "ROUTE":
            source = self.end(element, "fromNode", "fromField")
            target = self.end(element, "toNode", "toField")
            return f"ROUTE {source} TO {target}"
        if tag == "ProtoDeclare":
            return self.proto(element, indent)
        if tag == "ExternProtoDeclare":
            return self.externproto(element, indent)
        return self.node(element, indent)

    def end(self, route: etree._Element, node: str, field: str) -> str:
        return f"{self.name(route.get(node, ''))}.{classic_id(route.get(field, ''))}"

    def proto(self, element: etree._Element, indent: str) -> str:
        name = classic_id(element.get("name", ""))
        interface = element.find("ProtoInterface")
        fields = [] if interface is None else list(interface.iterfind("field"))
        self.protos[name] = {classic_id(f.get("name", "")): f.get("type", "") for f in fields}
        inner = indent + INDENT
        decls = [inner + self.declaration(f, inner) for f in fields]
        body_element = element.find("ProtoBody")
        body = [] if body_element is None else _elements(body_element)
        lines = [inner + self.statement(e, inner) for e in body]
        head = (
            f"PROTO {name} [\n" + "\n".join(decls) + f"\n{indent}]"
            if decls
            else f"PROTO {name} [ ]"
        )
        return head + f"\n{indent}{{\n" + "\n".join(lines) + f"\n{indent}}}"

    def externproto(self, element: etree._Element, indent: str) -> str:
        name = classic_id(element.get("name", ""))
        fields = list(element.iterfind("field"))
        self.protos[name] = {classic_id(f.get("name", "")): f.get("type", "") for f in fields}
        inner = indent + INDENT
        decls = [inner + self.declaration(f, inner, values=False) for f in fields]
        head = (
            f"EXTERNPROTO {name} [\n" + "\n".join(decls) + f"\n{indent}]"
            if decls
            else f"EXTERNPROTO {name} [ ]"
        )
        return f"{head}\n{indent}[ {element.get('url', '')} ]"

    def declaration(
        self, element: etree._Element, indent: str, *, values: bool = True, is_ref: str = ""
    ) -> str:
        """``access type name [value | IS item]`` (no value in an EXTERNPROTO)."""
        type_name = element.get("type", "")
        head = f"{element.get('accessType')} {type_name} {classic_id(element.get('name', ''))}"
        if is_ref:
            return f"{head} IS {is_ref}"
        if not values or element.get("accessType") in ("inputOnly", "outputOnly"):
            return head
        if element.get("value") is not None:
            return f"{head} {value_text(element.get('value', ''), type_name)}"
        if type_name in ("SFNode", "MFNode"):
            return f"{head} {self.nodes(_elements(element), type_name, indent)}"
        return f"{head} [ ]" if type_name.startswith("MF") else head

    # nodes -------------------------------------------------------------------------------

    def node(self, element: etree._Element, indent: str) -> str:
        instance = element.tag == "ProtoInstance"
        type_name = classic_id(element.get("name", "")) if instance else str(element.tag)
        if element.get("USE") is not None:
            return f"USE {self.name(element.get('USE', ''))}"
        head = f"{type_name} {{"
        if element.get("DEF") is not None:
            head = f"DEF {self.name(element.get('DEF', ''))} {head}"
            self.defined.add(element.get("DEF", ""))
        inner = indent + INDENT
        lines = self.body(element, type_name, instance, inner)
        if not lines:
            return head + " }"
        return head + "\n" + "\n".join(lines) + "\n" + indent + "}"

    def body(
        self, element: etree._Element, type_name: str, instance: bool, inner: str
    ) -> list[str]:
        types = self.protos.get(type_name, {}) if instance else _attribute_types(type_name)
        lines: list[str] = []
        routes: list[str] = []  # after the child nodes, whose DEFs they name
        children: dict[str, list[etree._Element]] = {}
        connects = [
            (classic_id(c.get("nodeField", "")), classic_id(c.get("protoField", "")))
            for c in element.iterfind("IS/connect")
        ]
        for child in _elements(element):
            tag = child.tag
            if tag == "ROUTE":
                routes.append(inner + self.statement(child, inner))
            elif tag in ("ProtoDeclare", "ExternProtoDeclare"):
                lines.append(inner + self.statement(child, inner))
            elif tag == "field":  # a Script declaration: its IS goes on it (19776-2)
                name = classic_id(child.get("name", ""))
                pair = next((p for p in connects if p[0] == name), None)
                if pair is not None:
                    connects.remove(pair)
                ref = pair[1] if pair is not None else ""
                lines.append(inner + self.declaration(child, inner, is_ref=ref))
            elif tag == "IS":
                continue
            elif tag == "fieldValue":
                name = classic_id(child.get("name", ""))
                ftype = types.get(name, "")
                if child.get("value") is not None:
                    lines.append(f"{inner}{name} {value_text(child.get('value', ''), ftype)}")
                else:
                    lines.append(f"{inner}{name} {self.nodes(_elements(child), ftype, inner)}")
            else:
                container = child.get("containerField") or _default_container(child)
                children.setdefault(container, []).append(child)
        if not instance:
            for attribute, text in element.attrib.items():
                if attribute not in ("DEF", "USE", "containerField", "class"):
                    lines.append(f"{inner}{attribute} {value_text(text, types.get(attribute, ''))}")
        lines.extend(f"{inner}{name} IS {item}" for name, item in connects)
        if element.tag == "Script" and element.text and element.text.strip():
            lines.append(f"{inner}url [ {quote(element.text)} ]")
        for container, nodes in children.items():
            multi = types.get(container, "MFNode") != "SFNode"
            lines.append(
                f"{inner}{container} {self.nodes(nodes, 'MFNode' if multi else 'SFNode', inner)}"
            )
        return lines + routes

    def nodes(self, elements: list[etree._Element], type_name: str, indent: str) -> str:
        if type_name == "SFNode":
            return self.node(elements[0], indent) if elements else "NULL"
        if not elements:
            return "[ ]"
        inner = indent + INDENT
        return "[\n" + "\n".join(inner + self.node(e, inner) for e in elements) + f"\n{indent}]"


def classic_id(x3d_id: str, defined: set[str] | frozenset[str] = frozenset()) -> str:
    """The name an X3D ID stands for, as the classic encoding can write it: the VRML97 one,
    with a ``:`` (a token of its own there, as in ``COMPONENT name:level``) escaped as XML IDs
    escape it, and so the ``_`` of a literal escape too (``A_x003A_b`` is not ``A:b``)."""
    name = decode_id(x3d_id, defined)
    if "_x" in name:
        name = _LITERAL_ESCAPE.sub(escape("_"), name)
    return name.replace(":", escape(":"))


_LITERAL_ESCAPE = re.compile(r"_(?=x(?:[0-9A-F]{8}|[0-9A-F]{4})_)")


def value_text(text: str, type_name: str) -> str:
    """An XML attribute's value in classic syntax (the number and string rules are shared)."""
    if type_name == "SFBool":
        return text.strip().upper()
    if type_name == "SFString":
        return quote(text)
    if type_name.startswith("MF"):
        return f"[ {text} ]" if text.strip() else "[ ]"
    return text


def _attribute_types(type_name: str) -> dict[str, str]:
    return {name: f.type for name, f in x3d_fields().get(type_name, {}).items()}


def _default_container(element: etree._Element) -> str:
    if element.tag == "ProtoInstance":
        return "children"
    info = x3d_nodes().get(str(element.tag))
    return info.container if info is not None else "children"


def _elements(element: etree._Element) -> list[etree._Element]:
    return [c for c in element if isinstance(c.tag, str)]


def dump_x3dv(scene: Scene, *, hanim: str = "proto") -> tuple[str, list[Diagnostic]]:
    """The scene in the X3D classic encoding, and the warnings found writing it."""
    root, diagnostics = to_x3d(scene, hanim=hanim)
    return ClassicWriter().document(root), diagnostics

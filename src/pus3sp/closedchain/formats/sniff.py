"""Tell a model file's format from its text: the name of its XML root element.

:func:`pus3sp.closedchain.formats.load_closed_chain` dispatches on it (``<robot>``: URDF,
``<mujoco>``: MJCF, and the root of any reader registered next, e.g. ``<sdf>``).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from xml.parsers import expat

from pus3sp.errors import ModelError

#: How much of the text is looked at: the root element follows at most a declaration, comments and a DOCTYPE.
HEAD_CHARS = 4096
_PROLOGUE = re.compile(r"<\?.*?\?>|<!--.*?-->|<!DOCTYPE[^>]*>", flags=re.S)
_ROOT = re.compile(r"<\s*([^\s>/!?]+)[\s>/]")


def xml_root_tag(text: str) -> str | None:
    """The name of the root element of an XML document (``"robot"``, ``"mujoco"``, ...), or None.

    Only the first :data:`HEAD_CHARS` characters are read, with the XML declaration, processing
    instructions, comments and a DOCTYPE skipped; None when they do not start with an element.
    """
    head = _PROLOGUE.sub("", text[:HEAD_CHARS]).lstrip()
    match = _ROOT.match(head)
    return match.group(1) if match is not None else None


def parse_root(text: str, expected: str, error: type[ModelError], where: str = "") -> ET.Element:
    """The parsed root element of an XML document, which must be ``<expected>``.

    Raises:
        error: not well-formed XML, or another root element (the message starts with ``where: `` if given).
    """
    prefix = f"{where}: " if where else ""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise error(f"{prefix}not well-formed XML: {exc}") from None
    if root.tag != expected:
        raise error(f"{prefix}root element is <{root.tag}>, expected <{expected}>")
    return root


def parse_with_lines(text: str, source: str) -> tuple[ET.Element, dict[int, int]]:
    """The root element and each element's line in the text (by ``id``; the root keeps every element alive).

    Raises:
        ModelError: not well-formed XML, naming ``source`` and the line.
    """
    builder = ET.TreeBuilder()
    parser = expat.ParserCreate()
    lines: dict[int, int] = {}

    def start(tag: str, attrs: dict[str, str]) -> None:
        lines[id(builder.start(tag, attrs))] = parser.CurrentLineNumber

    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = builder.data
    parser.buffer_text = True
    try:
        parser.Parse(text, True)
    except expat.ExpatError as exc:
        raise ModelError(f"{source}, line {exc.lineno}: not well-formed XML: {expat.ErrorString(exc.code)}") from None
    return builder.close(), lines

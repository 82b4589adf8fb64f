"""Two URDF texts compared by value: the same elements, attributes and comments, numbers within a tolerance.

Used to check that a bundled generated model is what its builder or importer writes today, on any CPU (a
rebuild may differ from the bundled file in the last digits of a fitted number)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET


def _parse(text: str) -> ET.Element:
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    parser.feed(text)
    return parser.close()


def _same_value(a: str, b: str, rel: float, abs_: float) -> bool:
    if a == b:
        return True
    ta, tb = a.split(), b.split()
    if len(ta) != len(tb):
        return False
    try:
        pairs = [(float(x), float(y)) for x, y in zip(ta, tb)]
    except ValueError:
        return False
    return all(math.isclose(x, y, rel_tol=rel, abs_tol=abs_) for x, y in pairs)


def urdf_differences(a: str, b: str, rel: float = 1e-9, abs_: float = 1e-12, comments: bool = True,
                     skip=()) -> list[str]:
    """Where URDF texts ``a`` and ``b`` differ (empty: equal by value): element tags, attribute names and text
    must be equal, attribute values equal as text or as numbers within ``rel`` (relative) or ``abs_``.
    ``comments``: compare the comments' text too; ``skip``: tags of elements left out of both."""
    out = []

    def kept(node: ET.Element) -> list:
        return [c for c in node if c.tag not in skip and (comments or c.tag is not ET.Comment)]

    def walk(x: ET.Element, y: ET.Element, where: str) -> None:
        here = f"{where}/{x.get('name') or x.tag if isinstance(x.tag, str) else 'comment'}"
        if x.tag != y.tag:
            out.append(f"{here}: <{x.tag}> vs <{y.tag}>")
            return
        if (x.text or "").strip() != (y.text or "").strip():
            out.append(f"{here}: text {x.text!r} vs {y.text!r}")
        if x.attrib.keys() != y.attrib.keys():
            out.append(f"{here}: attributes {sorted(x.attrib)} vs {sorted(y.attrib)}")
        for k in x.attrib.keys() & y.attrib.keys():
            if not _same_value(x.attrib[k], y.attrib[k], rel, abs_):
                out.append(f"{here} {k}: {x.attrib[k]!r} vs {y.attrib[k]!r}")
        kx, ky = kept(x), kept(y)
        if len(kx) != len(ky):
            out.append(f"{here}: {len(kx)} vs {len(ky)} children")
        for cx, cy in zip(kx, ky):
            walk(cx, cy, here)

    walk(_parse(a), _parse(b), "")
    return out

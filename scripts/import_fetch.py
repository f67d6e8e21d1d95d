"""Produce firewarp's Fetch model (`assets/fetch/`) from a Fetch description.

Reads a spherized Fetch URDF and its SRDF (e.g. the reference copies in ../shared/data/fetch) and
writes a compact model: kinematics and collision spheres only (no meshes, visuals or inertia), and an
SRDF reduced to the planning groups and disabled collision pairs.

    python scripts/import_fetch.py ../shared/data/fetch/fetch_spherized.urdf ../shared/data/fetch/fetch.srdf
"""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import click

ATTRIBUTION = (
    "Fetch kinematics and collision spheres: Fetch Robotics' fetch_description (BSD-3-Clause), "
    "spherized and redistributed by KavrakiLab (robowflex_resources, vamp; MIT). Written by "
    "firewarp's scripts/import_fetch.py: sphere collision geometry and joints only."
)


def _fmt(values: str) -> str:
    return " ".join(f"{float(v):.9g}" for v in values.split())


def compact_urdf(src: Path) -> ET.Element:
    root = ET.parse(src).getroot()
    out = ET.Element("robot", name=root.get("name", "fetch"))
    out.append(ET.Comment(" " + ATTRIBUTION + " "))
    for link in root.findall("link"):
        new = ET.SubElement(out, "link", name=link.get("name"))
        for col in link.findall("collision"):
            sphere = col.find("geometry/sphere")
            if sphere is None:
                raise SystemExit(f"link {link.get('name')} has non-sphere collision geometry")
            origin = col.find("origin")
            c = ET.SubElement(new, "collision")
            xyz = _fmt(origin.get("xyz", "0 0 0")) if origin is not None else "0 0 0"
            ET.SubElement(c, "origin", xyz=xyz, rpy="0 0 0")
            ET.SubElement(ET.SubElement(c, "geometry"), "sphere", radius=f"{float(sphere.get('radius')):.9g}")
    for joint in root.findall("joint"):
        new = ET.SubElement(out, "joint", name=joint.get("name"), type=joint.get("type"))
        origin = joint.find("origin")
        if origin is not None:
            ET.SubElement(new, "origin", xyz=_fmt(origin.get("xyz", "0 0 0")), rpy=_fmt(origin.get("rpy", "0 0 0")))
        ET.SubElement(new, "parent", link=joint.find("parent").get("link"))
        ET.SubElement(new, "child", link=joint.find("child").get("link"))
        axis = joint.find("axis")
        if axis is not None:
            ET.SubElement(new, "axis", xyz=_fmt(axis.get("xyz")))
        limit = joint.find("limit")
        if limit is not None and joint.get("type") in ("revolute", "prismatic"):
            ET.SubElement(new, "limit", {k: f"{float(limit.get(k)):.9g}" for k in ("lower", "upper", "effort", "velocity")})
    return out


def compact_srdf(src: Path) -> ET.Element:
    root = ET.parse(src).getroot()
    out = ET.Element("robot", name=root.get("name", "fetch"))
    out.append(ET.Comment(" " + ATTRIBUTION + " "))
    for group in root.findall("group"):
        new = ET.SubElement(out, "group", name=group.get("name"))
        for joint in group.findall("joint"):
            ET.SubElement(new, "joint", name=joint.get("name"))
    pairs = sorted({tuple(sorted((d.get("link1"), d.get("link2")))) for d in root.findall("disable_collisions")})
    for a, b in pairs:
        ET.SubElement(out, "disable_collisions", link1=a, link2=b)
    return out


@click.command()
@click.argument("urdf", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.argument("srdf", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--out", type=click.Path(file_okay=False, path_type=Path),
              default=Path(__file__).resolve().parents[1] / "assets" / "fetch", show_default=True)
def main(urdf: Path, srdf: Path, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for element, name in ((compact_urdf(urdf), "fetch_spheres.urdf"), (compact_srdf(srdf), "fetch.srdf")):
        ET.indent(element)
        tmp = out / (name + ".tmp")
        ET.ElementTree(element).write(tmp, encoding="utf-8", xml_declaration=True)
        tmp.replace(out / name)
        click.echo(f"wrote {out / name}")


if __name__ == "__main__":
    sys.exit(main())

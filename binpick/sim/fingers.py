"""The long fingertip: the stock Franka fingers with an aluminium extension below each tip.

Each extension is a 6061 aluminium bar 20 mm across, 10 mm thick along the closing direction and its
length plus 10 mm tall, bolted over the lowest 10 mm of the stock fingertip with its inner face flush with the
finger's. The rubber pad (the same 18 x 20 mm patch) moves to the bar's end, and so does the TCP. At
2.70 g/cm^3 a bar weighs 2.7 g per centimetre of height; its mass and centre are added to the finger's.
The stroke, the grasp force and the pads are the stock hand's.

The description is written once per length next to nothing else: into a cache folder, with the meshes
referred to by absolute path.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

from binpick.core.errors import BinpickError, one_line

BAR_ACROSS_M = 0.020
BAR_THICK_M = 0.010
BAR_OVERLAP_M = 0.010
ALUMINIUM_KG_M3 = 2700.0
# The face pad: 2 mm of rubber glued over the bar's inner face. The stock pad stands 0.2 mm proud of the finger, so
# a part whose side leans or curves meets the bare bar above it; on the face pad it meets rubber for the bar's height.
PAD_PROUD_M = 0.002
FINGER_TIP_Z_M = 0.0556  # the stock fingertip's end in the finger link's frame (9 mm below the TCP)
FINGERS = {"panda_leftfinger": 1.0, "panda_rightfinger": -1.0}  # the side its bar stands out to, in y
TCP_JOINT = "panda_grasptarget_hand"


def bar_mass_kg(length_m: float) -> float:
    return ALUMINIUM_KG_M3 * BAR_ACROSS_M * BAR_THICK_M * (length_m + BAR_OVERLAP_M)


def _xyz(el) -> list[float]:
    return [float(v) for v in el.get("xyz", "0 0 0").split()]


def _set_xyz(el, xyz) -> None:
    el.set("xyz", " ".join(f"{v:.6g}" for v in xyz))


def _box(parent, tag: str, xyz, size) -> None:
    el = ET.SubElement(parent, tag)
    ET.SubElement(el, "origin", rpy="0 0 0", xyz=" ".join(f"{v:.6g}" for v in xyz))
    geometry = ET.SubElement(el, "geometry")
    ET.SubElement(geometry, "box", size=" ".join(f"{v:.6g}" for v in size))
    if tag == "visual":
        ET.SubElement(el, "material", name="panda_white")


PAD_SUFFIX = "_pad"


def split_pads(root) -> None:
    """Each finger's rubber pad as a link of its own, fixed to the finger: Bullet gives friction per link, and
    the pad is rubber where the finger and its bar are not (description/materials.py)."""
    for link in list(root.iter("link")):
        name = link.get("name")
        if name not in FINGERS:
            continue
        pads = [c for c in link.findall("collision") if c.get("name") == "pad"]
        if not pads:
            continue
        pad = ET.SubElement(root, "link", name=name + PAD_SUFFIX)
        inertial = ET.SubElement(pad, "inertial")
        ET.SubElement(inertial, "origin", rpy="0 0 0", xyz=pads[0].find("origin").get("xyz"))
        ET.SubElement(inertial, "mass", value="0.001")  # 18 x 20 x 2 mm of rubber: under a gram
        ET.SubElement(inertial, "inertia", ixx="6e-8", ixy="0", ixz="0", iyy="6e-8", iyz="0", izz="6e-8")
        for c in pads:
            link.remove(c)
            pad.append(c)
        joint = ET.SubElement(root, "joint", name=name + PAD_SUFFIX + "_joint", type="fixed")
        ET.SubElement(joint, "parent", link=name)
        ET.SubElement(joint, "child", link=name + PAD_SUFFIX)
        ET.SubElement(joint, "origin", rpy="0 0 0", xyz="0 0 0")


def _lengthen(link, side: float, length_m: float, pads: str) -> None:
    """One finger link: the bar bolted below its tip, the pad moved to the bar's end (grown over its face)."""
    height = length_m + BAR_OVERLAP_M
    centre = (0.0, side * BAR_THICK_M / 2, FINGER_TIP_Z_M - BAR_OVERLAP_M + height / 2)
    for collision in link.findall("collision"):
        if collision.get("name") == "pad":
            origin = collision.find("origin")
            x, y, z = _xyz(origin)
            box = collision.find("geometry/box")
            # The pad's end stays at the bar's end; "face" grows it up the bar and out to the bar's edges.
            size = [float(v) for v in box.get("size").split()]
            end = z + length_m + size[2] / 2
            if pads == "face":  # a rubber sheet on the bar's inner face, standing proud of it
                size = [BAR_ACROSS_M, PAD_PROUD_M, height]
                y = -side * PAD_PROUD_M / 2
            _set_xyz(origin, (x, y, end - size[2] / 2))
            box.set("size", " ".join(f"{v:.6g}" for v in size))
    size = (BAR_ACROSS_M, BAR_THICK_M, height)
    _box(link, "visual", centre, size)
    _box(link, "collision", centre, size)
    inertial = link.find("inertial")
    mass = inertial.find("mass")
    m0, m1 = float(mass.get("value")), bar_mass_kg(length_m)
    origin = inertial.find("origin")
    com = [(m0 * a + m1 * b) / (m0 + m1) for a, b in zip(_xyz(origin), centre)]
    _set_xyz(origin, com)
    mass.set("value", f"{m0 + m1:.6g}")


def long_fingers_urdf(stock: Path, length_m: float, pads: str = "face") -> Path:
    """The robot description `stock` with fingertips `length_m` longer (see the module's docstring), its pads
    links of their own; length 0: the stock fingers. pads "face": the rubber covers the bar's whole inner face
    (20 mm across, its full height), as an integrator who builds long fingers pads them; "tip": the stock
    18 x 20 mm pad at the bar's end only, the rest of the bar bare aluminium."""
    try:
        tree = ET.parse(stock)
    except FileNotFoundError:
        raise BinpickError(f"robot description {stock} not found (robot.urdf)") from None
    except (OSError, ET.ParseError) as exc:
        raise BinpickError(f"robot description {stock} is not a URDF ({one_line(exc)})") from None
    root = tree.getroot()
    for mesh in root.iter("mesh"):
        name = mesh.get("filename")
        mesh.set("filename", str((stock.parent / name.replace("package://", "")).resolve()))
    for link in root.iter("link") if length_m > 0 else ():
        side = FINGERS.get(link.get("name"))
        if side is not None:
            _lengthen(link, side, length_m, pads)
    split_pads(root)
    for joint in root.iter("joint") if length_m > 0 else ():
        if joint.get("name") == TCP_JOINT:
            origin = joint.find("origin")
            x, y, z = _xyz(origin)
            _set_xyz(origin, (x, y, z + length_m))
    text = ET.tostring(root, encoding="unicode")
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    out = Path(tempfile.gettempdir()) / "binpick" / f"{stock.stem}_long_{digest}.urdf"
    if not out.exists():
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            tmp = out.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(text)
            tmp.replace(out)  # atomic: a parallel worker never reads half a file
        except OSError as exc:
            raise BinpickError(f"cannot write the long fingers' description to {out.parent} ({exc.strerror or exc}); "
                               "set TMPDIR to a writable directory") from None  # fmt: skip
    return out


def robot_urdf(robot) -> Path:
    """The robot description a RobotConfig names, with the long fingertips written out when it asks for them."""
    g = robot.gripper
    return long_fingers_urdf(robot.stock_urdf, g.fingertip_m if g.fingers == "long" else 0.0, g.pads)

"""What the simulator knows about a grasp, for judging only: the pad contacts once the fingers have closed,
where the part sits in the jaw, what the fingers hold, how the part moves in the hand, and what the hand met
on its way down. The cell never reads any of this; `cell/referee/forensics.py` turns it into each failed pick's cause.
"""

from __future__ import annotations

import math

import numpy as np

from binpick.core.geometry import pose_matrix


def _span_m(points: list) -> float:
    """The largest distance between two contact points of one pad: the patch it presses on."""
    if len(points) < 2:
        return 0.0
    p = np.asarray(points)
    return float(np.max(np.linalg.norm(p[:, None] - p[None], axis=-1)))


def tcp_matrix(wc) -> np.ndarray:
    return pose_matrix(*wc.robot.tcp_pose())


def body_in_tcp(wc, body: int) -> np.ndarray:
    """The part's pose in the TCP frame (x across the pads, y along the closing line, z along the approach)."""
    return np.linalg.inv(tcp_matrix(wc)) @ pose_matrix(*wc.world.body_pose(body))


def slip_m(a: np.ndarray, b: np.ndarray) -> float:
    """How far the point between the pads moved over the part between two of its poses in the TCP frame:
    the slip itself, whatever the part's origin (a part held at one end turns far at its other)."""
    grip_a = np.linalg.inv(a)[:3, 3]
    grip_b = np.linalg.inv(b)[:3, 3]
    return float(np.linalg.norm(grip_b - grip_a))


def squeeze_n(contacts, closing: np.ndarray) -> float:
    """The contacts' force along the closing line, friction included: the grasp force the hand controls. On a
    leaning side part of it is friction, and the normal force alone reads less."""
    total = np.zeros(3)
    for cp in contacts:
        total += cp[9] * np.asarray(cp[7]) + cp[10] * np.asarray(cp[11]) + cp[12] * np.asarray(cp[13])
    return abs(float(total @ closing))


def pad_forces(wc, body: int) -> list[float]:
    """Each finger's squeeze on the body (N), along the closing line."""
    robot = wc.robot
    closing = tcp_matrix(wc)[:3, 1]
    return [squeeze_n(robot.finger_contacts(i, body), closing) for i in range(len(robot.fingers))]


def embedded_m(wc, body: int) -> float:
    """How deep the body sits inside the source tote's floor or walls (0 when it does not)."""
    hits = [cp for tote in wc.source.bodies for cp in wc.world.client.getContactPoints(body, tote)]
    return max(0.0, max((-cp[8] for cp in hits), default=0.0))


def objects_by_body(wc) -> dict[int, str]:
    return {o.body: o.name for o in wc.objects}


def closed(wc, target: int | None) -> dict:
    """The grasp as the fingers closed on it, from the simulator's state."""
    robot = wc.robot
    names = objects_by_body(wc)
    T = tcp_matrix(wc)
    closing = T[:3, 1]
    touched: list[set[int]] = []
    fingers = []
    points = []
    for i in range(len(robot.fingers)):
        cps = [cp for cp in robot.finger_contacts(i) if cp[2] in names]
        touched.append({cp[2] for cp in cps})
        on = [cp for cp in cps if cp[2] == target]
        points += [[*(round(float(x), 4) for x in (*cp[6], *cp[7])), round(float(cp[9]), 1)] for cp in on]
        # contactNormalOnB points from the part to the finger: the part's surface normal at the pad.
        angles = [math.degrees(math.acos(min(1.0, abs(float(np.dot(cp[7], closing)))))) for cp in on]
        fingers.append({
            "contacts": len(on),
            # What presses on the finger's bare aluminium rather than its rubber pad (points within the contact
            # margin carry no force and do not count).
            "bare_n": round(sum(cp[9] for cp in on if cp[3] != robot.pads[i]), 2),
            "force_n": round(squeeze_n(on, closing), 2),
            "normal_n": round(sum(cp[9] for cp in on), 2),
            "cone_deg": round(max(angles), 1) if angles else None,
            "patch_mm": round(_span_m([cp[6] for cp in on]) * 1000, 1),
        })  # fmt: skip
    both = touched[0] & touched[1]
    if target is not None and target in both:
        holds = "two" if len(touched[0] | touched[1]) > 1 else "target"
    elif both:
        holds = "neighbour"
    elif target is not None and target in touched[0] | touched[1]:
        holds = "one pad"
    else:
        holds = "nothing"
    out = {"holds": holds, "fingers": fingers, "width_m": round(robot.gripper_width(), 4), "pad_points": points}
    if target is None:
        return out
    com = np.linalg.inv(T) @ np.append(wc.world.body_position(target), 1.0)
    out.update(
        com_across_mm=round(float(com[0]) * 1000, 1),
        com_along_mm=round(float(com[1]) * 1000, 1),
        com_depth_mm=round(float(com[2]) * 1000, 1),
        embedded_mm=round(embedded_m(wc, target) * 1000, 2),
        embedded_any_mm=round(max((embedded_m(wc, b) for b in names), default=0.0) * 1000, 2),
        under_neighbour=_under_neighbour(wc, target, names),
    )
    return out


def _under_neighbour(wc, target: int, names: dict[int, str]) -> bool:
    """Another part rests on the target (its contact pushes the target down)."""
    return any(
        cp[2] in names and cp[2] != target and cp[7][2] < -0.7 and cp[9] > 0.05
        for cp in wc.world.client.getContactPoints(bodyA=target)
    )


def _what(wc, body: int, target: int | None, names: dict[int, str]) -> str | None:
    """What a body the hand touches is to the grasp: a tote, the target, a neighbour, or None (anything else)."""
    if body in wc.source.bodies or body in wc.destination.bodies:
        return "tote"
    if body == target:
        return "target"
    return "neighbour" if body in names else None


def first_hit(wc, target: int | None, grasp_z: float) -> dict | None:
    """What the hand touches now, other than the target with its pads: the tote, a neighbour, or the target
    with the palm or the fingers' outer faces. None when it touches nothing else."""
    c, robot = wc.world.client, wc.robot
    names = objects_by_body(wc)
    links = {v: k for k, v in robot.links.items()}
    tcp_z = float(robot.tcp_pose()[0][2])
    for cp in c.getContactPoints(bodyA=robot.body):
        other, link = cp[2], cp[3]
        on_pad = link in (*robot.fingers, *robot.pads)
        if other == target and on_pad and abs(float(np.dot(cp[7], tcp_matrix(wc)[:3, 1]))) > 0.5:
            continue  # a pad on the target: the grasp itself
        what = _what(wc, other, target, names)
        if what is None:
            continue
        return {
            "what": what,
            "name": names.get(other, "source tote" if other in wc.source.bodies else "destination tote"),
            "link": links.get(link, str(link)),
            "above_grasp_mm": round((tcp_z - grasp_z) * 1000, 1),
            "force_n": round(float(cp[9]), 1),
        }
    return None


def hand_contacts(wc, target: int | None) -> list[dict]:
    """Every hand link touching something now: the link, what it touches (target, neighbour, tote) and the normal
    force summed over its points, largest first. Where the collision reflex trips, what the arm pressed on."""
    robot = wc.robot
    names = objects_by_body(wc)
    links = {v: k for k, v in robot.links.items()}
    totals: dict[tuple[str, str], float] = {}
    for cp in wc.world.client.getContactPoints(bodyA=robot.body):
        what = _what(wc, cp[2], target, names)
        if what is None:
            continue
        key = (links.get(cp[3], str(cp[3])), what)
        totals[key] = totals.get(key, 0.0) + float(cp[9])
    rows = [{"link": k[0], "what": k[1], "force_n": round(v, 1)} for k, v in totals.items()]
    return sorted(rows, key=lambda r: -r["force_n"])


def pinned(wc, body: int) -> dict:
    """What holds the body down or in now: neighbours resting on it and its contact with the tote (N)."""
    names = objects_by_body(wc)
    on_top = tote = 0.0
    for cp in wc.world.client.getContactPoints(bodyA=body):
        if cp[2] in names and cp[2] != body and cp[7][2] < -0.5:
            on_top += float(cp[9])
        elif cp[2] in wc.source.bodies:
            tote += float(cp[9])
    return {"neighbours_on_it_n": round(on_top, 1), "tote_n": round(tote, 1)}


__all__ = [
    "closed", "first_hit", "hand_contacts", "pinned", "body_in_tcp", "slip_m", "pad_forces", "embedded_m", "tcp_matrix",
]  # fmt: skip

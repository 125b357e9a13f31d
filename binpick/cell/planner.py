"""Grasps to reachable plans: which proposals are worth trying, and IK for every pose of the pick.

The planner remembers where grasps failed, from what the camera saw: a proposal next to a failed grasp is
skipped while the depth image around that spot has not changed since, and a spot where
`max_attempts_per_spot` grasps have failed is left alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binpick.cell.motion import MotionLimits
from binpick.core.geometry import snap
from binpick.perception import Grasp
from binpick.perception.grasp import HALF_TURN, turn_nearer
from binpick.perception.heightmap import GRID_M
from binpick.planning.motion import Limits, plan
from binpick.sim.scene import SceneObject

UNMOVED_M = 0.01  # a cell of the depth image that changed less than this since a grasp there failed is as it was
MOVED_AREA_M2 = 4e-4  # the spot around a failed grasp changed when this much of it changed height


@dataclass
class Failure:
    point: np.ndarray  # the grasp's position
    then: np.ndarray | None = None  # heights around it in the first top view after the failure
    live: bool = True  # the spot looks as it did then: grasps near it are skipped


@dataclass
class Plan:
    grasp: Grasp
    q_pre: np.ndarray
    q_grasp: np.ndarray
    q_lift: np.ndarray
    q_release: np.ndarray
    target: SceneObject | None
    rotation: np.ndarray  # the TCP rotation IK solved for: the grasp's, or turned by half a turn
    # Joint waypoints (position, velocity) on the straight lines down to the grasp and up from it; None:
    # a joint move, whose TCP path bows out.
    descent: list[tuple[np.ndarray, np.ndarray]] | None = None
    lift: list[tuple[np.ndarray, np.ndarray]] | None = None
    # Blending (motion.blend): contact_m above the grasp on the way down, and straight up on the way out.
    q_near: np.ndarray | None = None
    q_clear: np.ndarray | None = None
    near_m: float | None = None  # how far above the grasp q_near lies
    q_out: np.ndarray | None = None  # motion.lift_slow_m straight up: where the stop-and-go lift speeds up

    @property
    def blends(self) -> bool:
        return self.q_near is not None and self.q_clear is not None and self.descent is None

    def pose(self, back_m: float = 0.0) -> np.ndarray:
        """The TCP pose IK solved for at the grasp, or back_m back along the approach (the pre-grasp: pregrasp_m)."""
        return tcp_pose(self.rotation, self.grasp.position, back_m)


def tcp_pose(rotation: np.ndarray, position: np.ndarray, back_m: float = 0.0) -> np.ndarray:
    """The TCP pose with `rotation` at `position`, or back_m back along its approach axis (its z)."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rotation, position
    if back_m:
        T[:3, 3] -= rotation[:, 2] * back_m
    return T


def flip_order(rotation: np.ndarray, reference: np.ndarray) -> tuple[bool, bool]:
    """Try first whichever of the grasp and its half turn keeps the wrist nearer the reference."""
    return (True, False) if turn_nearer(rotation, reference) else (False, True)


STRAIGHT_STEP_M = 0.02  # waypoint spacing on a straight descent or lift
STRAIGHT_JUMP_RAD = 0.3  # a joint moving this much between waypoints: IK changed branch
RELEASE_WALL_M = 0.08  # release spots stay this far inside the destination's walls
RELEASE_PATTERN = ((0, 0), (1, 1), (-1, -1), (1, -1), (-1, 1), (1, 0), (-1, 0), (0, 1), (0, -1))


class Planner:
    def __init__(self, workcell, referee=None, moves: MotionLimits | None = None):
        """`moves`: the cell's limits (the Cell passes its own); alone, the planner computes the same."""
        self.wc = workcell
        self.referee = referee  # names each candidate's object, for the record only
        self.cfg = workcell.cfg
        self.failed: list[Failure] = []
        self.releases = 0  # objects let go so far: the next one goes to the next release spot
        moves = moves or MotionLimits.of(self.cfg.robot, self.cfg.motion)
        self.limits_fast, self.limits_carry = moves.fast, moves.carry
        self.limits_slow, self.limits_lift = moves.slow, moves.lift

    def release_point(self, grasp_z: float | None = None) -> np.ndarray:
        """Where the TCP lets go: the destination's centre, or with motion.release_spread > 0 the next of
        nine spots over its floor, so that parts land beside the last ones, not on a heap that sheds them."""
        m, dest = self.cfg.motion, self.wc.destination
        reach = np.maximum(dest.half_inner - RELEASE_WALL_M, 0.0) * m.release_spread
        k = RELEASE_PATTERN[self.releases % len(RELEASE_PATTERN)]
        return dest.center + [k[0] * reach[0], k[1] * reach[1], self.release_height(grasp_z)]

    def release_height(self, grasp_z: float | None) -> float:
        """The TCP's height above the destination floor at release. A part grasped this high above the source
        floor hangs at most that far below the fingers, so it clears the rim from lower, and falls less far."""
        m = self.cfg.motion
        if m.release_clearance_m is None or grasp_z is None:
            return m.release_height_m
        hang = max(grasp_z - float(self.wc.source.center[2]), 0.0)
        rim = float(self.wc.destination.cfg.inner_size_m[2])
        return min(m.release_height_m, rim + m.release_clearance_m + hang)

    def remember_failure(self, point) -> None:
        self.failed.append(Failure(np.asarray(point, dtype=float)))

    def look(self, heights: np.ndarray, lo: np.ndarray) -> None:
        """A new top view's heights (`pile.heights`): the first one after a failure is the spot's reference;
        a spot that has changed since is open again."""
        for f in self.failed:
            patch = self._patch(heights, lo, f.point)
            if f.then is None:
                f.then = patch
            elif f.live and np.count_nonzero(np.abs(patch - f.then) > UNMOVED_M) * GRID_M**2 >= MOVED_AREA_M2:
                f.live = False

    def _patch(self, heights: np.ndarray, lo: np.ndarray, point: np.ndarray) -> np.ndarray:
        """Heights within twice the avoid radius of a point, zero-padded where the spot leaves the tote."""
        n = int(np.ceil(2 * self.cfg.episode.avoid_radius_m / GRID_M))
        i, j = np.floor((point[:2] - lo[:2]) / GRID_M).astype(int)
        padded = np.pad(heights, n, constant_values=float(lo[2]))
        return padded[i : i + 2 * n + 1, j : j + 2 * n + 1].copy()

    def near_failure(self, point) -> bool:
        """A grasp close to one that failed where the image has not changed since would fail again, and a
        spot that used up its attempts is left alone."""
        ep = self.cfg.episode
        near = [f for f in self.failed if np.linalg.norm(f.point[:2] - point[:2]) < ep.avoid_radius_m]
        return any(f.live for f in near) or len(near) >= ep.max_attempts_per_spot

    def candidates(self, grasps: list[Grasp], avoid_failures: bool = True) -> list[tuple[Grasp, SceneObject | None]]:
        """Grasps worth planning: not where grasps failed. The object each aims at is looked up for the
        record only (the simulator's judgement); nothing here decides by it."""
        keep = [g for g in grasps if not (avoid_failures and self.near_failure(g.position))]
        return [(g, self.referee.object_at(g.position)) for g in keep]

    def plan(self, tries, reference: np.ndarray | None = None, seed: np.ndarray | None = None) -> Plan | None:
        """IK for pre-grasp, grasp, lift and release; the first grasp (either yaw) that all four reach.

        The yaw nearer `reference` (the observation pose's unless given) is tried first; IK starts from `seed`.
        """
        m, wc = self.cfg.motion, self.wc
        reference = wc.observe_rotation if reference is None else reference
        seed = wc.q_observe if seed is None else seed
        for g, target in tries:
            blocked = g.info.get("camera_blocked", ())  # from the shared checks: a side the camera would hit
            for flip in flip_order(g.rotation, reference):
                if (-1 if flip else 1) in blocked:
                    continue
                R = g.rotation @ HALF_TURN if flip else g.rotation
                T, T_pre = tcp_pose(R, g.position), tcp_pose(R, g.position, m.pregrasp_m)
                q_pre = wc.ik(T_pre, seed)
                if q_pre is None:
                    continue
                q_grasp = wc.ik(T, q_pre)
                T_lift = T.copy()
                T_lift[:3, 3] += self.lift_by(g.position)
                q_lift = None if q_grasp is None else wc.ik(T_lift, q_grasp)
                if q_lift is None:
                    continue
                spot = self.release_point(float(g.position[2]))
                q_rel = self._release_q(T_lift, q_lift, spot)
                if q_rel is None and m.release_spread > 0:  # a spot out of reach: the centre instead
                    q_rel = self._release_q(T_lift, q_lift, np.append(wc.destination.center[:2], spot[2]))
                if q_rel is not None:
                    descent = self.straight(q_pre, T_pre, T, self.limits_slow) if m.straight_moves else None
                    straight_up = m.straight_moves or m.straight_lift
                    lift = self.straight(q_grasp, T, T_lift, self.limits_lift) if straight_up else None
                    plan = Plan(g, q_pre, q_grasp, q_lift, q_rel, target, R, descent, lift)
                    if m.blend:  # at rest where the descent slows (contact_from), and contact_m up on the way out
                        plan.near_m = self.slows_at(g) if m.gentle_contact else m.contact_m
                        plan.q_near = self._contact_poses(T, q_grasp, plan.near_m)[0]
                        plan.q_clear = self._contact_poses(T, q_grasp, m.contact_m)[1]
                    elif m.gentle_contact:  # where the descent slows (not a blend: no q_clear)
                        plan.near_m = self.slows_at(g)
                        plan.q_near = self._contact_poses(T, q_grasp, plan.near_m)[0]
                    if not m.blend and m.lift_slow_m is not None:
                        plan.q_out = self._contact_poses(T, q_grasp, m.lift_slow_m)[1]
                    return plan
        return None

    def lift_by(self, grasp: np.ndarray) -> np.ndarray:
        """Up by lift_m and toward the source's centre by up to lift_inward_m. Seeds 405 and 406: a part leaning
        on the wall and on the target rode up with it and over the sloped wall."""
        m = self.cfg.motion
        inward = self.wc.source.center[:2] - np.asarray(grasp[:2], dtype=float)
        span = float(np.linalg.norm(inward))
        step = inward * (min(m.lift_inward_m, span) / span) if span > 1e-6 else np.zeros(2)
        return np.array([step[0], step[1], m.lift_m])

    def _release_q(self, T_lift: np.ndarray, q_lift: np.ndarray, point: np.ndarray) -> np.ndarray | None:
        """IK at the release point. With motion.release_turn the hand may also turn with the base joint on the
        way (a part lets go the same at any yaw): of that and the lift's own yaw, the one with the quicker
        transfer and return. Else it keeps the lift's yaw, which other joints must undo."""
        T_rel = T_lift.copy()
        T_rel[:3, 3] = point
        keep = self.wc.ik(T_rel, q_lift)
        if not self.cfg.motion.release_turn:
            return keep
        base = np.asarray(self.cfg.robot.base_m, dtype=float)
        a, b = T_lift[:2, 3] - base[:2], point[:2] - base[:2]
        turn = float(np.arctan2(b[1], b[0]) - np.arctan2(a[1], a[0]))
        c, s_ = np.cos(turn), np.sin(turn)
        T_rel[:3, :3] = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]]) @ T_lift[:3, :3]
        seed = q_lift.copy()
        seed[0] += turn
        turned = self.wc.ik(T_rel, seed)
        options = [q for q in (keep, turned) if q is not None]
        if not options:
            return None
        return min(options, key=lambda q: self._transfer_s(q_lift, q))

    def _transfer_s(self, q_lift: np.ndarray, q_rel: np.ndarray) -> float:
        carry, back = self.limits_carry, self.limits_fast
        return plan(q_lift, q_rel, carry).duration_s + plan(q_rel, self.wc.q_observe, back).duration_s

    def slows_at(self, g: Grasp) -> float:
        """How far above the grasp the gentle descent starts: contact_m, or with contact_from "surface"
        contact_margin_m above the first surface the image shows under the hand (never more than contact_m)."""
        m = self.cfg.motion
        first = g.info.get("first_contact_m")
        if m.contact_from == "grasp" or first is None:
            return m.contact_m
        return round(min(max(first + m.contact_margin_m, m.contact_margin_m), m.contact_m), 4)

    def _contact_poses(self, T: np.ndarray, q_grasp: np.ndarray, d: float):
        """The poses d above the grasp: back along the approach (the descent slows there) and straight up (the
        lift speeds up there); None where IK fails."""
        T_near, T_clear = T.copy(), T.copy()
        T_near[:3, 3] -= T[:3, 2] * d
        T_clear[2, 3] += d
        return self.wc.ik(T_near, q_grasp), self.wc.ik(T_clear, q_grasp)

    def joint_velocity(self, q: np.ndarray, v_world, cap: np.ndarray) -> np.ndarray:
        """Joint velocities that move the TCP at v_world without turning it, at most half of `cap` per joint."""
        twist = np.zeros(6)
        twist[:3] = self.wc.base_from_world[:3, :3] @ np.asarray(v_world, dtype=float)
        dq = np.linalg.pinv(self.wc.chain.jacobian(q)[1]) @ twist
        return dq * min(1.0, float(np.min(0.5 * cap / np.maximum(np.abs(dq), 1e-9))))

    def straight(self, q0: np.ndarray, T0: np.ndarray, T1: np.ndarray, limits: Limits):
        """Waypoints that keep the TCP on the line from T0 to T1 at `motion.straight_speed_mps`, ending at
        rest, no joint above half its `limits` velocity (the descent's or the lift's), or None where IK leaves the
        line or jumps between solutions. A joint-space move between the
        same ends bows out by 1-2 cm, and by several cm where the wrist is near a limit: it drags a held
        part sideways through the pile."""
        m, wc = self.cfg.motion, self.wc
        d = T1[:3, 3] - T0[:3, 3]
        length = float(np.linalg.norm(d))
        if length < 1e-6:
            return None
        n = max(int(np.ceil(length / STRAIGHT_STEP_M)), 1)
        qs = [np.asarray(q0)]
        for k in range(1, n + 1):
            T = T0.copy()
            T[:3, 3] = T0[:3, 3] + d * k / n
            q = wc.ik(T, qs[-1])
            if q is None or np.max(np.abs(q - qs[-1])) > STRAIGHT_JUMP_RAD:
                return None
            qs.append(q)
        v = d / length * m.straight_speed_mps
        out = []
        for k, q in enumerate(qs[1:], 1):
            dq = self.joint_velocity(q, v, limits.velocity) if k < n else np.zeros_like(q)
            out.append((q, snap(dq)))
        return out

"""Rung disturb: push the top of the pile (from the depth image) with the closed fingers toward the tote's centre,
then look again; each pass without a delivered pick pushes somewhere else."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from binpick.cell.recovery.rung import CONTACT_LEG_M, GUARD_RAD, LOOK_AGAIN, PUSH_ABOVE_M, Rung, register_rung
from binpick.perception import pile
from binpick.perception.grasp import HALF_TURN, top_down_rotation, turn_nearer

PUSH_BEHIND_M = 0.05  # start the push this far behind the top of the pile
PUSH_DEPTH_M = 0.025  # TCP this far below the top of the pile
FINGERTIP_CLEARANCE_M = 0.015  # TCP above the floor at its lowest
WALL_CLEARANCE_M = 0.01  # the palm's ends this far inside the walls during a push
FINGER_WALL_M = 0.02  # the tilted fingertips' centre this far from the wall behind them
PUSH_TILT_RAD = np.deg2rad(35.0)


@register_rung("disturb")
class Disturb(Rung):
    def __call__(self, frame, reason):
        p = self.p
        wc, ex = p.wc, p.executor
        with self.ladder.record("disturb", reason, "") as rec:
            before = p.sense.request(frame, 1)
            top = pile.highest_point(before, avoid=self.ladder.pushed)
            if top is None:
                rec.detail = "the tote looks empty" if not self.ladder.pushed else "nowhere left to push"
                rec.moved = False
                return None
            path = self.path(top, before)
            if path is None:
                rec.detail = "push out of reach"
                rec.moved = False
            else:
                rec.detail = f"pushed the top of the pile at {np.round(top, 3).tolist()}"
                self.ladder.pushed.append(top[:2])
                q_near = path.pop(1)[0] if self.cfg.contact_speed_mps is not None else None  # the gentle leg's start
                (q_above, _), (q_start, slow), (q_end, _), _ = path
                self.ladder.closed_above(q_above)  # the path's first leg is at the fast limits

                def strokes(q_end=q_end) -> None:
                    # Down onto the pile as a guarded move, its last leg at the contact speed: pressing on past
                    # contact would drive parts into the floor. Blocked, the drag runs at the height where the
                    # fingers met the pile.
                    self.ladder.leg = "way down"
                    if self.ladder.guarded_down(q_near, q_start):
                        rec.detail += " (met the pile on the way down)"
                        q_end = self.ladder.at_tcp_height(q_end)
                    # The drag is guarded too: against a part that does not give, the tilted fingertips wedge it
                    # down with the arm's full torque, which no real hand survives (and Bullet answers by pushing
                    # the part through the floor). Then straight up from wherever the drag ended.
                    self.ladder.leg = "push"
                    if q_end is not None and ex.guarded(q_end, slow, GUARD_RAD, self.cfg.push_guard_n):
                        rec.detail += " (blocked on the drag)"
                    self.ladder.leg = "way up"
                    q_up = self.ladder.at_tcp_height(wc.robot.q(), PUSH_ABOVE_M)
                    ex.move(q_up if q_up is not None else q_above, slow)

                self.ladder.in_contact(rec, q_above, strokes)
                self.ladder.open_back()
                after = ex.capture()
                area = pile.changed_area_m2(before, p.sense.request(after, 1), self.cfg.moved_m)
                rec.moved = area >= self.cfg.moved_area_m2
                rec.detail += f"; {area * 1e4:.1f} cm2 of the pile changed height"
        if rec.moved:
            self.ladder.awaiting = rec
        return LOOK_AGAIN if rec.moved else None

    def path(self, top: np.ndarray, request):
        """Joint targets: above the start, (with recovery.contact_speed_mps) above the pile there where the gentle
        leg starts, down to it, along the push, and up again; None if unreachable.

        The push runs toward the tote's centre. Where the top lies near a wall there is no room behind it
        for the hand, so the start moves inward until the palm clears the wall below the rim: the fingers
        then come down on the object's flank, which knocks an object leaning on the wall flat, before the
        drag."""
        wc, moves = self.p.wc, self.p.moves
        floor = wc.source.center[2]
        toward = wc.source.center[:2] - top[:2]
        u = toward / np.linalg.norm(toward) if np.linalg.norm(toward) > 0.03 else np.array([1.0, 0.0])
        across = np.array([-u[1], u[0]])
        R = top_down_rotation(across)  # fingers side by side across the push: a broader pusher
        if turn_nearer(R, wc.observe_rotation):
            R = R @ HALF_TURN
        # Fingertips tilted toward the wall behind the top, the palm leaning back over the pile: the fingers
        # reach down beside a wall that the level palm would hit below the rim.
        R = Rotation.from_rotvec(PUSH_TILT_RAD * np.append(across, 0.0)).as_matrix() @ R
        hand = request.hand  # the configured hand, as the request carries it
        reach = np.abs(across) * (hand.palm_size_m[1] / 2 + WALL_CLEARANCE_M) + np.abs(u) * FINGER_WALL_M
        inner = np.maximum(wc.source.half_inner - reach, 0.0)
        centre = wc.source.center[:2]
        start_xy = centre + np.clip(top[:2] - u * PUSH_BEHIND_M - centre, -inner, inner)
        z = max(pile.height_at(request, start_xy) - PUSH_DEPTH_M, floor + FINGERTIP_CLEARANCE_M)
        start = np.array([*start_xy, z])
        end = np.array([*(centre + np.clip(start_xy + u * self.cfg.push_m - centre, -inner, inner)), z])
        above = [0.0, 0.0, PUSH_ABOVE_M]
        near = start + [0.0, 0.0, PUSH_DEPTH_M + CONTACT_LEG_M]  # above the pile's top there, where the slow leg ends
        poses = [(start + above, moves.fast), (start, moves.slow), (end, moves.slow), (end + above, moves.slow)]
        if self.cfg.contact_speed_mps is not None:
            poses.insert(1, (near, moves.slow))
        path, seed = [], wc.q_observe
        for at, limits in poses:
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, at
            q = wc.ik(T, seed)
            if q is None:
                return None
            path.append((q, limits))
            seed = q
        return path

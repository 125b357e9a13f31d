"""Rung drag: press the closed fingertips on a part at a wall or in a corner and slide it off toward the tote's
centre, then look again."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from binpick.cell.recovery.rung import CONTACT_LEG_M, LOOK_AGAIN, PUSH_ABOVE_M, Rung, register_rung
from binpick.core.geometry import snap
from binpick.perception import pile, tilted
from binpick.perception.grasp import top_down_rotation
from binpick.perception.heightmap import MIN_OBJECT_M, height_map, inner_heights, tote_bed

DRAG_NEAR_WALL_M = 0.07  # parts with material this close to a wall are dragged off it
DRAG_AVOID_M = 0.04  # each pass drags somewhere else
DRAG_RIM_M = 0.03  # no drag on a part whose top is this near the rim: pressed there, it levers over the wall
DRAG_TRIES = 60  # highest points tried for a reachable drag
DRAG_BAND_M = 0.01  # heights within this of each other count as one top surface
DRAG_HOVER_M = 0.02  # the TCP this far above the part's top before the guarded descent
DRAG_BELOW_M = 0.02  # the guarded descent aims this far below the top: it stops where the fingertips meet it
DRAG_PRESS_M = 0.003  # the drag runs this far below where the fingertips met the part: they press on it
DRAG_GUARD_RAD = 0.02  # a pressing drag lags its reference: only a part that does not give stops it
DRAG_LEANS = tuple(
    (along, np.deg2rad(d)) for along, d in ((False, 35), (False, 50), *((True, d) for d in (35, 45, 55, 65)))
)


def drag_rotations(u: np.ndarray):
    """Hand rotations for a drag along u (horizontal): the approach leans toward -u (the wall), about the
    axis across the drag; the palm lies across the drag, or along it with its wall end raised."""
    across = np.array([-u[1], u[0], 0.0])
    for along, lean in DRAG_LEANS:
        level = top_down_rotation(u if along else across[:2])
        yield snap(Rotation.from_rotvec(lean * across).as_matrix() @ level)


@register_rung("drag")
class Drag(Rung):
    def __call__(self, frame, reason):
        p = self.p
        wc, ex = p.wc, p.executor
        with self.ladder.record("drag", reason, "") as rec:
            before = p.sense.request(frame, 1)
            found = self.path(before)
            if found is None:
                rec.detail, rec.moved = "no part at a wall the fingertips can reach", False
                return None
            top, u, path = found
            self.ladder.dragged.append(top[:2])
            rec.detail = f"dragged the part at {np.round(top, 3).tolist()} off the wall"
            (q_above, q_down), R = path
            gentle = self.cfg.contact_speed_mps is not None
            q_near = self.ladder.ik(R, top + [0.0, 0.0, CONTACT_LEG_M], q_above) if gentle else None
            self.ladder.closed_above(q_above)

            def strokes() -> None:
                # Down onto the part's top until the fingertips meet it (the last leg gently, with
                # recovery.contact_speed_mps), then press a little and slide it toward the tote's centre: the rubber
                # pads grip it better than the tote floor holds it.
                self.ladder.leg = "way down"
                if not self.ladder.guarded_down(q_near, q_down):
                    rec.detail += " (met nothing on the way down)"
                self.ladder.leg = "drag"
                if self.stroke(R, u):
                    rec.detail += " (blocked on the drag)"
                self.ladder.leg = "way up"
                q_up = self.ladder.at_tcp_height(wc.robot.q(), PUSH_ABOVE_M)
                ex.move(q_up if q_up is not None else q_above, p.moves.slow)

            self.ladder.in_contact(rec, q_above, strokes)
            self.ladder.open_back()
            area = pile.changed_area_m2(before, p.sense.request(ex.capture(), 1), self.cfg.moved_m)
            rec.moved = area >= self.cfg.moved_area_m2
            rec.detail += f"; {area * 1e4:.1f} cm2 of the pile changed height"
        if rec.moved:
            self.ladder.awaiting = rec
        return LOOK_AGAIN if rec.moved else None

    def stroke(self, R, u) -> bool:
        """Slide along u from where the fingertips met the part; True where it was blocked. With
        recovery.drag_press_n, at the contact height pressing with that force (Executor.pressing); else
        DRAG_PRESS_M below it under position control."""
        p, press_n = self.p, self.cfg.drag_press_n
        guard_n = self.cfg.push_guard_n
        down = 0.0 if press_n is not None else -DRAG_PRESS_M
        q_end = self.ladder.tcp_moved(R, np.append(u * self.cfg.drag_m, down))
        if q_end is None:
            return False
        if press_n is None:
            return p.executor.guarded(q_end, p.moves.slow, DRAG_GUARD_RAD, guard_n)
        resisted_n = guard_n if guard_n is not None else np.inf
        return p.executor.pressing(q_end, p.moves.slow, press_n, DRAG_GUARD_RAD, resisted_n)

    def path(self, request):
        """The highest point on a part at a wall or in a corner whose top the closed fingertips can reach,
        the direction away from its walls, and ((joint target above it, target below its top), rotation);
        None where there is none. The hand leans its fingertips toward the wall, with the palm back over
        the pile, either with the palm across the drag or (into corners) along it, its wall end raised."""
        wc = self.p.wc
        hmap, seen, lo = height_map(request)
        floor, rim = float(request.roi_min[2]), float(request.roi_max[2])
        inner = inner_heights(hmap, seen, floor, tote_bed(request, hmap.shape))  # as pile.heights, from one height map
        x, y = pile.centres(inner, lo)
        hi = request.roi_max[:2]
        gx = np.broadcast_to(np.minimum(x - lo[0], hi[0] - x)[:, None], inner.shape)  # gaps to the walls
        gy = np.broadcast_to(np.minimum(y - lo[1], hi[1] - y)[None, :], inner.shape)
        near = (inner > floor + MIN_OBJECT_M) & (inner < rim - DRAG_RIM_M) & (np.minimum(gx, gy) < DRAG_NEAR_WALL_M)
        for p in self.ladder.dragged:
            near &= (x[:, None] - p[0]) ** 2 + (y[None, :] - p[1]) ** 2 > DRAG_AVOID_M**2
        centre = wc.source.center[:2]
        # Highest first, by 1 cm bands; within a band, farthest from the walls first, where the hand fits.
        cells = np.argwhere(near)
        band = -np.floor(inner[near] / DRAG_BAND_M)
        room = -np.minimum(gx, gy)[near]
        for k in np.lexsort((room, band))[:DRAG_TRIES]:
            i, j = cells[k]
            top = np.array([x[i], y[j], inner[i, j]])
            # Away from each wall it is near: from a corner, along the diagonal.
            u = np.array([np.sign(centre[0] - x[i]) * (gx[i, j] < DRAG_NEAR_WALL_M),
                          np.sign(centre[1] - y[j]) * (gy[i, j] < DRAG_NEAR_WALL_M)])  # fmt: skip
            u /= np.linalg.norm(u)
            for R in drag_rotations(u):
                hover = top + [0.0, 0.0, DRAG_HOVER_M]
                ups = [(0.0, 0.0, PUSH_ABOVE_M / 2), (0.0, 0.0, PUSH_ABOVE_M)]
                if tilted.hand_gap(hmap, rim, lo, hover, R, 0.0, request.hand, ups) < tilted.CLEAR_M:
                    continue
                # Down to the top and along the drag, the hand's body must clear the walls too.
                moved = [(0.0, 0.0, 0.0), (*(u * self.cfg.drag_m), 0.0)]
                if tilted.hand_gap(hmap, rim, lo, top, R, 0.0, request.hand, moved, fingers=False) < tilted.CLEAR_M:
                    continue
                q_above = self.ladder.ik(R, hover + [0.0, 0.0, PUSH_ABOVE_M], wc.q_observe)
                q_down = None if q_above is None else self.ladder.ik(R, top - [0.0, 0.0, DRAG_BELOW_M], q_above)
                if q_down is not None:
                    return top, u, ((q_above, q_down), R)
        return None

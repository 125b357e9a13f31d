"""The recovery ladder: what the cell does when a look finds nothing it can pick, rung by rung.

1. fallback: the fallback proposers on the same image (no motion; their compute on the clock);
2. tilted: grasps whose approach leans away from the vertical, on the same image, for parts against walls
   and in corners where a level palm meets the wall below the rim;
3. drag: press the closed fingertips on a part at a wall or in a corner and slide it off, then look again;
4. closer_look: look again from `close_height_m` above each quarter of the tote, where the objects are
   larger in the image, and plan from that view;
5. disturb: push the top of the pile (from the depth image) with the closed fingers toward the tote's
   centre, then look again; each pass without a delivered pick pushes somewhere else.

Every rung is executed physically and charged to the cell clock, and decides only from images, joint
states and the gripper. The cell is stuck when `max_passes` passes in a row deliver nothing, or when no
rung is left to try (nothing found, and nowhere left to push).
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Literal

import numpy as np
from pydantic import Field
from scipy.spatial.transform import Rotation

from binpick.cell.clock import charged_slot_s
from binpick.cell.reflex import Reflex
from binpick.core.base_config import Strict
from binpick.core.geometry import snap, top_down_camera
from binpick.description.hand import HandGeometry
from binpick.observe.events import RecoveryDone
from binpick.observe.metrics import Recovery
from binpick.perception import pile, tilted
from binpick.perception.factory import build_proposer
from binpick.perception.grasp import HALF_TURN, top_down_rotation, turn_nearer
from binpick.perception.heightmap import MIN_OBJECT_M, height_map, inner_heights, tote_bed
from binpick.perception.tilted import propose_tilted

STUCK = "stuck"
LOOK_AGAIN = "look again"  # a rung changed the pile: the next look sees something new
PUSH_ABOVE_M = 0.12  # approach and leave the push this far above it
PUSH_BEHIND_M = 0.05  # start the push this far behind the top of the pile
PUSH_DEPTH_M = 0.025  # TCP this far below the top of the pile
FINGERTIP_CLEARANCE_M = 0.015  # TCP above the floor at its lowest
WALL_CLEARANCE_M = 0.01  # the palm's ends this far inside the walls during a push
FINGER_WALL_M = 0.02  # the tilted fingertips' centre this far from the wall behind them
PUSH_TILT_RAD = np.deg2rad(35.0)
GUARD_RAD = 0.008  # a joint this far behind its reference on the way down: the fingers met the pile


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


def _drag_rotations(u: np.ndarray):
    """Hand rotations for a drag along u (horizontal): the approach leans toward -u (the wall), about the
    axis across the drag; the palm lies across the drag, or along it with its wall end raised."""
    across = np.array([-u[1], u[0], 0.0])
    for along, lean in DRAG_LEANS:
        level = top_down_rotation(u if along else across[:2])
        yield snap(Rotation.from_rotvec(lean * across).as_matrix() @ level)


class Ladder:
    def __init__(self, cell):
        self.cell = cell
        self.cfg = cell.cfg.recovery
        rungs = self.cfg.rungs if self.cfg.enabled else []
        self.rungs = rungs
        wants_fallback = "fallback" in rungs
        fallbacks = cell.cfg.perception.fallbacks() if wants_fallback else []
        extra = cell.cfg.perception.rerank_slot_s()  # the cell re-ranks the fallbacks' candidates too
        self.fallbacks = [
            (c.proposer, build_proposer(c), charged_slot_s(cell.cfg.compute, c, extra)) for c in fallbacks
        ]
        self.passes = 0  # passes since the last delivered pick
        self.pushed: list[np.ndarray] = []  # where those passes pushed: the next push goes elsewhere
        self.dragged: list[np.ndarray] = []  # and where they dragged
        self.awaiting = None  # a push that moved the pile, until the next executed pick

    def picked_after_push(self, ev) -> None:
        """The first executed pick after a push that moved the pile is the push's pick."""
        if self.awaiting is not None:
            self.cell.judge.when_judged(ev, self.awaiting)
            self.awaiting = None

    def felt_a_pick(self) -> None:
        """The fingers held a part to the destination: the ladder starts again from its first rung."""
        self.passes, self.pushed, self.dragged = 0, [], []

    def warm_up(self, request) -> None:
        for _, proposer, _ in self.fallbacks:
            proposer(request)

    def recover(self, frame, reason: str):
        """One pass: (plan, record) when a rung found a grasp, None when the pile was disturbed (look
        again), or STUCK."""
        if not self.rungs:
            return STUCK
        self.passes += 1
        if self.passes > self.cfg.max_passes:
            return STUCK
        for kind in self.rungs:
            found = getattr(self, f"_{kind}")(frame, reason)
            if found == LOOK_AGAIN:
                return None
            if found is not None:
                return found
        # A push that moved nothing visible may still have loosened the pile: the next pass pushes elsewhere.
        moved_something = self.pushed or self.dragged
        return None if moved_something and self.passes < self.cfg.max_passes else STUCK

    # ---- rungs ----------------------------------------------------------------------------------
    def _fallback(self, frame, reason):
        for name, proposer, budget in self.fallbacks:
            with self._record("fallback", reason, f"proposer {name}") as rec:
                plan = self._plan_from(frame, [(proposer, budget)])
                rec.found = plan is not None
            if plan is not None:
                return plan, rec
        return None

    def _plan_from(self, frame, proposers):
        """Each (proposer, budget) in turn on the frame, until one gives a plan; the plan or None. The last
        proposal is shown to the observers. A proposer of None is the cell's own, at its own budget."""
        c = self.cell
        for proposer, budget in proposers:
            proposal = c.perceive(frame, proposer, budget)
            plan, _ = c.plan_pick(proposal.grasps)
            if plan is not None:
                break
        c.notify_perceived(frame, proposal, plan)
        return plan

    def _tilted(self, frame, reason):
        with self._record("tilted", reason, "proposer tilted") as rec:
            plan = self._plan_from(frame, [(propose_tilted, self.cfg.tilted_budget_s)])
            rec.found = plan is not None
        return (plan, rec) if plan is not None else None

    def _drag(self, frame, reason):
        c = self.cell
        wc, ex = c.wc, c.executor
        with self._record("drag", reason, "") as rec:
            before = c.request(frame, 1)
            found = self._drag_path(before)
            if found is None:
                rec.detail, rec.moved = "no part at a wall the fingertips can reach", False
                return None
            top, u, path = found
            self.dragged.append(top[:2])
            rec.detail = f"dragged the part at {np.round(top, 3).tolist()} off the wall"
            (q_above, q_down), R = path
            ex.grip(0.0)
            ex.move(q_above, c.fast)

            def strokes() -> None:
                # Down onto the part's top until the fingertips meet it, then press a little and slide it
                # toward the tote's centre: the rubber pads grip it better than the tote floor holds it.
                if not ex.guarded(q_down, c.slow, GUARD_RAD, self.cfg.push_guard_n):
                    rec.detail += " (met nothing on the way down)"
                q_end = self._tcp_moved(R, np.append(u * self.cfg.drag_m, -DRAG_PRESS_M))
                if q_end is not None and ex.guarded(q_end, c.slow, DRAG_GUARD_RAD, self.cfg.push_guard_n):
                    rec.detail += " (blocked on the drag)"
                q_up = self._at_tcp_height(wc.robot.q(), PUSH_ABOVE_M)
                ex.move(q_up if q_up is not None else q_above, c.slow)

            self._in_contact(rec, q_above, strokes)
            ex.grip(c.cfg.robot.gripper.max_width_m)
            ex.move(wc.q_observe, c.fast)
            area = pile.changed_area_m2(before, c.request(ex.capture(), 1), self.cfg.moved_m)
            rec.moved = area >= self.cfg.moved_area_m2
            rec.detail += f"; {area * 1e4:.1f} cm2 of the pile changed height"
        if rec.moved:
            self.awaiting = rec
        return LOOK_AGAIN if rec.moved else None

    def _drag_path(self, request):
        """The highest point on a part at a wall or in a corner whose top the closed fingertips can reach,
        the direction away from its walls, and ((joint target above it, target below its top), rotation);
        None where there is none. The hand leans its fingertips toward the wall, with the palm back over
        the pile, either with the palm across the drag or (into corners) along it, its wall end raised."""
        c = self.cell
        wc = c.wc
        hmap, seen, lo = height_map(request)
        floor, rim = float(request.roi_min[2]), float(request.roi_max[2])
        inner = inner_heights(hmap, seen, floor, tote_bed(request, hmap.shape))  # as pile.heights, from one height map
        x, y = pile.centres(inner, lo)
        hi = request.roi_max[:2]
        gx = np.broadcast_to(np.minimum(x - lo[0], hi[0] - x)[:, None], inner.shape)  # gaps to the walls
        gy = np.broadcast_to(np.minimum(y - lo[1], hi[1] - y)[None, :], inner.shape)
        near = (inner > floor + MIN_OBJECT_M) & (inner < rim - DRAG_RIM_M) & (np.minimum(gx, gy) < DRAG_NEAR_WALL_M)
        for p in self.dragged:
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
            for R in _drag_rotations(u):
                hover = top + [0.0, 0.0, DRAG_HOVER_M]
                ups = [(0.0, 0.0, PUSH_ABOVE_M / 2), (0.0, 0.0, PUSH_ABOVE_M)]
                if tilted.hand_gap(hmap, rim, lo, hover, R, 0.0, request.hand, ups) < tilted.CLEAR_M:
                    continue
                # Down to the top and along the drag, the hand's body must clear the walls too.
                moved = [(0.0, 0.0, 0.0), (*(u * self.cfg.drag_m), 0.0)]
                if tilted.hand_gap(hmap, rim, lo, top, R, 0.0, request.hand, moved, fingers=False) < tilted.CLEAR_M:
                    continue
                q_above = self._ik(R, hover + [0.0, 0.0, PUSH_ABOVE_M], wc.q_observe)
                q_down = None if q_above is None else self._ik(R, top - [0.0, 0.0, DRAG_BELOW_M], q_above)
                if q_down is not None:
                    return top, u, ((q_above, q_down), R)
        return None

    def _ik(self, R, p, seed):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        return self.cell.wc.ik(T, seed)

    def _tcp(self, q: np.ndarray) -> np.ndarray:
        """The TCP pose (world) at joint positions q."""
        wc = self.cell.wc
        return np.linalg.inv(wc.base_from_world) @ wc.chain.fk(q)

    def _tcp_moved(self, R, by) -> np.ndarray | None:
        """The joint target that moves the TCP by `by` (world) from where it is now, at rotation R."""
        q = self.cell.wc.robot.q()
        return self._ik(R, self._tcp(q)[:3, 3] + by, q)

    def _closer_look(self, frame, reason):
        c = self.cell
        wc, ex = c.wc, c.executor
        hx, hy = wc.source.half_inner / 2
        for dx, dy in ((-hx, -hy), (hx, -hy), (-hx, hy), (hx, hy)):
            centre = wc.source.center + [dx, dy, 0.0]
            with self._record("closer_look", reason, f"above {np.round(centre[:2], 3).tolist()}") as rec:
                q = wc.ik(wc.tcp_for_camera(top_down_camera(centre, self.cfg.close_height_m)), wc.q_observe)
                if q is None:
                    rec.detail += ": out of reach"
                    continue
                ex.move(q, c.fast)
                plan = self._plan_from(ex.capture(), [(None, None), *((p, b) for _, p, b in self.fallbacks)])
                rec.found = plan is not None
                if plan is None:
                    ex.move(wc.q_observe, c.fast)
            if plan is not None:
                return plan, rec
        return None

    def _disturb(self, frame, reason):
        c = self.cell
        wc, ex = c.wc, c.executor
        with self._record("disturb", reason, "") as rec:
            before = c.request(frame, 1)
            top = pile.highest_point(before, avoid=self.pushed)
            if top is None:
                rec.detail = "the tote looks empty" if not self.pushed else "nowhere left to push"
                rec.moved = False
                return None
            path = self._push_path(top, before)
            if path is None:
                rec.detail = "push out of reach"
                rec.moved = False
            else:
                rec.detail = f"pushed the top of the pile at {np.round(top, 3).tolist()}"
                self.pushed.append(top[:2])
                ex.grip(0.0)
                (q_above, fast), (q_start, slow), (q_end, _), _ = path
                ex.move(q_above, fast)

                def strokes(q_end=q_end) -> None:
                    # Down onto the pile as a guarded move: pressing on past contact would drive parts into the
                    # floor. Blocked, the drag runs at the height where the fingers met the pile.
                    if ex.guarded(q_start, slow, GUARD_RAD, self.cfg.push_guard_n):
                        rec.detail += " (met the pile on the way down)"
                        q_end = self._at_tcp_height(q_end)
                    # The drag is guarded too: against a part that does not give, the tilted fingertips wedge it
                    # down with the arm's full torque, which no real hand survives (and Bullet answers by pushing
                    # the part through the floor). Then straight up from wherever the drag ended.
                    if q_end is not None and ex.guarded(q_end, slow, GUARD_RAD, self.cfg.push_guard_n):
                        rec.detail += " (blocked on the drag)"
                    q_up = self._at_tcp_height(wc.robot.q(), PUSH_ABOVE_M)
                    ex.move(q_up if q_up is not None else q_above, slow)

                self._in_contact(rec, q_above, strokes)
                ex.grip(c.cfg.robot.gripper.max_width_m)
                ex.move(wc.q_observe, c.fast)
                after = ex.capture()
                area = pile.changed_area_m2(before, c.request(after, 1), self.cfg.moved_m)
                rec.moved = area >= self.cfg.moved_area_m2
                rec.detail += f"; {area * 1e4:.1f} cm2 of the pile changed height"
        if rec.moved:
            self.awaiting = rec
        return LOOK_AGAIN if rec.moved else None

    def _push_path(self, top: np.ndarray, request):
        """Joint targets: above the start, down to it, along the push, and up again; None if unreachable.

        The push runs toward the tote's centre. Where the top lies near a wall there is no room behind it
        for the hand, so the start moves inward until the palm clears the wall below the rim: the fingers
        then come down on the object's flank, which knocks an object leaning on the wall flat, before the
        drag."""
        c = self.cell
        wc = c.wc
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
        hand = HandGeometry.of(c.cfg.robot.gripper)
        reach = np.abs(across) * (hand.palm_size_m[1] / 2 + WALL_CLEARANCE_M) + np.abs(u) * FINGER_WALL_M
        inner = np.maximum(wc.source.half_inner - reach, 0.0)
        centre = wc.source.center[:2]
        start_xy = centre + np.clip(top[:2] - u * PUSH_BEHIND_M - centre, -inner, inner)
        z = max(pile.height_at(request, start_xy) - PUSH_DEPTH_M, floor + FINGERTIP_CLEARANCE_M)
        start = np.array([*start_xy, z])
        end = np.array([*(centre + np.clip(start_xy + u * self.cfg.push_m - centre, -inner, inner)), z])
        above = [0.0, 0.0, PUSH_ABOVE_M]
        poses = [(start + above, c.fast), (start, c.slow), (end, c.slow), (end + above, c.slow)]
        path, seed = [], wc.q_observe
        for p, limits in poses:
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, p
            q = wc.ik(T, seed)
            if q is None:
                return None
            path.append((q, limits))
            seed = q
        return path

    def _in_contact(self, rec, q_back: np.ndarray, strokes) -> None:
        """A push or drag from rest above the pile, under the collision reflex's contact threshold, back to free
        space at rest where `strokes` ends. Where the reflex stops the arm, it holds while the error is cleared,
        then backs away to q_back."""
        c = self.cell
        ex, reflex = c.executor, c.reflex
        reflex.start()
        reflex.stage = rec.kind
        try:
            c.reflex_phase("contact")
            strokes()
            c.reflex_phase("free")
        except Reflex as stop:
            reflex.disarm()
            rec.reflex_n = round(stop.force_n, 1)
            rec.detail += f" (the collision reflex stopped it at {stop.force_n:.0f} N)"
            ex.q_target = c.wc.robot.q()
            ex.hold(c.cfg.robot.reflex.recovery_s)
            c.reflex_phase("free")
            ex.move(q_back, c.slow)
        finally:
            reflex.stop()

    def _at_tcp_height(self, q: np.ndarray, above_m: float = 0.0) -> np.ndarray | None:
        """The joint target reaching q's TCP pose, moved to `above_m` over the TCP's height now."""
        wc = self.cell.wc
        T = self._tcp(q)
        T[2, 3] = self._tcp(wc.robot.q())[2, 3] + above_m
        return wc.ik(T, wc.robot.q())

    # ---- bookkeeping -----------------------------------------------------------------------------
    @contextmanager
    def _record(self, kind: str, reason: str, detail: str):
        """A recovery action on the clock, billed to the recovery phase and told to the observers."""
        clock = self.cell.clock
        rec = Recovery(len(self.cell.metrics.recoveries), kind, reason, clock.now_s, clock.now_s, detail=detail)
        try:
            with clock.attempt(rec), clock.phase("recovery"):
                yield rec
        finally:
            rec.end_s = clock.now_s
            self.cell.observers.notify(RecoveryDone(rec.end_s, rec))


class RecoveryConfig(Strict):
    """What the cell does when a look finds nothing it can pick, as real cells do, rung by rung."""

    enabled: bool = Field(True, description="Recover instead of ending the episode at the first empty look.")
    rungs: list[Literal["fallback", "tilted", "drag", "closer_look", "disturb"]] = Field(
        ["fallback", "tilted", "drag", "disturb"],
        description="In order: fallback = the fallback proposers on the same image; tilted = grasps leaning "
        "away from the vertical on the same image, for parts against walls and in corners; drag = press the closed "
        "fingertips on a part at a wall or in a corner and slide it toward the centre, then look again; "
        "closer_look = look again from closer over each quarter of the tote; disturb = push the highest point of "
        "the pile with the closed fingers, then look again. Behind GraspVDN, [fallback, drag] is faster and clears "
        "less (README, the recovery ladder); the default also serves proposers without a fallback.",
    )
    close_height_m: float = Field(
        0.35, gt=0.15, le=1.0, description="Camera height above the tote floor, closer looks."
    )
    tilted_budget_s: float = Field(0.5, ge=0, le=10.0, description="Compute slot of the tilted proposer.")
    drag_m: float = Field(0.08, gt=0, le=0.3, description="How far a drag slides a part off its wall.")
    push_m: float = Field(0.08, gt=0, le=0.3, description="How far a disturbing push moves the fingers.")
    push_guard_n: float | None = Field(
        50.0,
        gt=0,
        le=200,
        description="A drag or push stops where the external force the arm estimates passes this on any axis: half "
        "the reflex's 100 N contact threshold, so the push stops before the reflex does (as the descent's guard "
        "stops at half of 20 N). null: only the joints' lag stops it (before issue 45: pushes met the reflex at "
        "200-500 N).",
    )
    max_passes: int = Field(
        8, ge=1, le=20, description="Ladder passes in a row without a delivered pick before the cell is stuck."
    )
    moved_m: float = Field(
        0.005, gt=0, le=0.05, description="Height change of a 3 mm cell that counts as movement (at most 5 cm)."
    )
    moved_area_m2: float = Field(
        4e-4,
        gt=0,
        le=0.05,
        description="Area that must change height for a push to count as having moved the pile (at most 0.05 m^2, "
        "a quarter of the tote's floor).",
    )

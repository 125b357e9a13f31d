"""Re-perception during the approach: extra looks from the wrist camera that refine the chosen grasp.

The move to the pre-grasp passes through a look pose above the target and captures there on the move
(capture "move") or at rest (capture "stop"); the approach is re-timed from the current state toward the
grasp refined from that closer view.
"""

from __future__ import annotations

import time

import numpy as np

from binpick.cell import rim
from binpick.cell.legs import descent_legs, timed
from binpick.observe.events import Looked
from binpick.perception.refine import change, match, reapproach, still_there, surface_offset
from binpick.planning.motion import Limits, Segment, brake, plan

REPLAN_GRASPS = 3  # new-view grasps tried by IK when the target is gone: few, as the arm is moving meanwhile


class Looks:
    def __init__(self, ports, rp, descent_speed_mps: float, refine_budget_s: float,
                 contact_speed_mps: float | None = None, pass_near: bool = False):  # fmt: skip
        """`rp`: the perception.reperceive section; the descent's speed through the pre-grasp (motion) and the
        refinement's compute slot (compute); `contact_speed_mps`: the TCP's speed on the stop-and-go descent's
        last leg, from the plan's q_near (motion.gentle_contact), None for the slow limits all the way;
        `pass_near`: pass q_near at that speed rather than stop there (motion.contact_from "surface")."""
        self.p, self.rp = ports, rp
        self.descent_speed_mps, self.refine_budget_s = descent_speed_mps, refine_budget_s
        self.contact_speed_mps, self.pass_near = contact_speed_mps, pass_near

    def approach(self, chosen, looks: list[dict], look: bool = True):
        """Pre-grasp, then descend; with re-perception (and `look`, and where the grasp's checks call for it:
        only_where), through the look poses. Returns (arrived, plan)."""
        p = self.p
        ex, clock, dt, fast = p.executor, p.clock, p.clock.dt, p.moves.fast
        robot = p.wc.robot
        heights = self.rp.heights() if look and self.rp.looks_at(chosen.grasp.info.get("check")) else []
        if heights:  # the look poses lie above the target
            seg = plan(robot.q(), chosen.q_pre, fast, dq0=robot.dq())
        else:
            with clock.phase("motion"):
                seg = rim.to_pregrasp(p, chosen, fast)
        k = 0
        for height in heights:
            waypoint = self.waypoint(chosen, height)
            if waypoint is None:
                looks.append({"height_m": height, "status": "skipped", "detail": "look pose out of reach"})
                continue
            q_look, dq_look = waypoint
            q, dq, ddq = seg.at(k * dt)
            with clock.phase("motion"):
                ex.follow(plan(q, q_look, fast, dq0=dq, ddq0=ddq, dq1=dq_look))
            onward = plan(q_look, chosen.q_pre, fast, dq0=dq_look)
            chosen, seg, k = self._look(chosen, onward, 0, fast, height, looks)
        with clock.phase("motion"):
            if chosen.blends:
                ok = self._descend(chosen, seg.at(k * dt))
            else:
                ok = ex.execute(seg, k)
                p.reflex_phase("contact")
                p.reflex.stage = "descent"
                if chosen.descent:
                    ok &= ex.track(chosen.descent, p.moves.slow)
                elif self.contact_speed_mps is not None and chosen.q_near is not None:
                    ok &= self._gentle(chosen)
                else:
                    ok &= ex.descend(chosen.q_grasp, p.moves.slow, chosen.rotation[:, 2])
        return ok, chosen

    def _gentle(self, chosen) -> bool:
        """From the pre-grasp down the gentle descent's moves (gentle_moves), each guarded."""
        ex, approach = self.p.executor, chosen.rotation[:, 2]
        return all(ex.arrive(legs, approach) for legs in self.gentle_moves(chosen))

    def gentle_moves(self, chosen) -> list[list[tuple]]:
        """The gentle descent from the pre-grasp as moves of (position, velocity, limits) legs, at rest between
        moves: to q_near at the slow limits and on at the contact speed to the grasp, passing q_near at that
        speed (pass_near: one move) or stopping there (two)."""
        slow, speed = self.p.moves.slow, self.contact_speed_mps
        gentle = timed(slow, chosen.q_near, chosen.q_grasp, chosen.near_m / speed)
        rest = np.zeros(len(chosen.q_grasp))
        if not self.pass_near:
            return [[(chosen.q_near, rest, slow)], [(chosen.q_grasp, rest, gentle)]]
        dq_near = self.p.planner.joint_velocity(chosen.q_near, chosen.rotation[:, 2] * speed, slow.velocity)
        return [[(chosen.q_near, dq_near, slow), (chosen.q_grasp, rest, gentle)]]

    def _descend(self, chosen, state) -> bool:
        """Through the pre-grasp at speed, fast down to contact_m above the grasp and to rest there (the reflex's
        contact threshold is set only at rest), slowly the rest: that last leg guarded, so that a press stops
        the arm before its collision reflex would."""
        p = self.p
        ex = p.executor
        down, last = self.descent_legs(chosen)
        ex.through(down, start=state)
        ex.settle(chosen.q_near)
        p.reflex_phase("contact")
        p.reflex.stage = "descent"
        return ex.arrive([last], chosen.rotation[:, 2])

    def descent_legs(self, chosen):
        """The descent's legs through the pre-grasp (legs.py), at this cell's descent speed."""
        return descent_legs(self.p.moves, self.p.planner, self.descent_speed_mps, chosen, self.contact_speed_mps)

    def waypoint(self, chosen, height: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Joint position and velocity that put the camera `height` above the target, looking straight
        down as in the first look, and moving straight down at the look speed (zero for capture "stop")."""
        wc = self.p.wc
        cam_in_tcp = wc.camera_in_tcp()
        T_cam = np.eye(4)
        T_cam[:3, :3] = chosen.rotation @ cam_in_tcp[:3, :3]
        T_cam[:3, 3] = chosen.grasp.position + [0.0, 0.0, height]
        q = wc.ik(T_cam @ np.linalg.inv(cam_in_tcp), chosen.q_pre)
        if q is None:
            return None
        if self.rp.capture == "stop":
            return q, np.zeros_like(q)
        # No rotation, so the camera moves as the TCP does.
        return q, self.p.planner.joint_velocity(q, [0.0, 0.0, -self.rp.look_speed_mps], self.p.moves.fast.velocity)

    def _look(self, chosen, seg: Segment, k: int, limits: Limits, height: float, looks: list[dict]):
        """One extra look: capture, propose, match the target, re-plan; returns the plan and the motion to
        follow from here, and the step to follow it from."""
        p, sense = self.p, self.p.sense
        ex, clock, dt, robot = p.executor, p.clock, p.clock.dt, p.wc.robot
        axis = p.wc.camera_pose()[:3, 2]
        look = {
            "height_m": round(height, 3),
            "camera_speed_mps": round(robot.camera_speed(), 3),
            "camera_tilt_deg": round(float(np.degrees(np.arccos(np.clip(-axis[2], -1.0, 1.0)))), 1),
        }
        with clock.phase("perception"):  # braking for the look is part of its cost
            if self.rp.capture == "stop":
                seg = brake(*seg.at(k * dt), limits)
                k, _ = ex.follow(seg)
                ex.settle(seg.at(seg.duration_s)[0])
                frame = ex.capture()
                proposal = sense.perceive(frame)
            else:
                frame, k = ex.capture_moving(seg, k)
                proposal, measured = sense.propose(frame)
                k = ex.charge_moving(seg, k, measured, sense.budget_s)
            t0 = time.perf_counter()
            refined, status, target = self._refine(chosen, proposal.grasps, frame)
            k = ex.charge_moving(seg, k, time.perf_counter() - t0, self.refine_budget_s)
        before = chosen.grasp
        if refined is not None:
            chosen = refined
            ex.preopen(chosen.grasp.width_m + p.hand.open_margin_m)
            q, dq, ddq = seg.at(k * dt)
            seg, k = plan(q, chosen.q_pre, limits, dq0=dq, ddq0=ddq), 0
        moved_mm, moved_deg = change(before, chosen.grasp)
        look.update(
            target=target,
            detections=len(proposal.grasps),
            status=status,
            moved_mm=round(moved_mm, 1),
            moved_deg=round(moved_deg, 1),
            before=before.to_dict(),
            after=chosen.grasp.to_dict(),
        )
        looks.append(look)
        p.observers.notify(Looked(clock.now_s, frame, proposal.grasps, before, chosen.grasp, proposal.maps))
        return chosen, seg, k

    def _refine(self, chosen, grasps, frame):
        """The target seen again and re-planned ("refined"). If the new view does not propose it but its
        depth shows it where it was, or it is out of view, None: the approach goes on as planned ("kept"),
        since a missed detection is not evidence against a grasp the first look found. If it moved or is
        covered, or its refined grasp is out of reach, the best grasp of the new view ("replanned").
        Returns (plan or None, status, what the depth shows at the target)."""
        planner = self.p.planner
        approach = chosen.grasp.rotation[:, 2]
        seed = chosen.q_pre
        offset = surface_offset(chosen.grasp, frame)
        there = still_there(offset)
        target = "out of view" if offset is None else "in place" if there else "moved or covered"
        seen = match(chosen.grasp, grasps, self.rp.match_radius_m, self.rp.max_turn_deg)
        if seen is not None:
            seen = reapproach(seen, approach)
            refined = planner.plan(planner.candidates([seen], False), reference=chosen.rotation, seed=seed)
            if refined is not None:
                return refined, "refined", target
        elif there:
            return None, "kept", target
        tries = [(reapproach(g, approach), t) for g, t in planner.candidates(grasps)[:REPLAN_GRASPS]]
        refined = planner.plan(tries, reference=chosen.rotation, seed=seed)
        return (refined, "replanned", target) if refined is not None else (None, "kept", target)

"""The pick cycle: observe -> propose -> plan -> execute -> judge. The one module that joins sim,
perception and planning.

Each attempt: capture at the observation pose above the source tote; the proposer ranks grasps; IK
drops unreachable ones; ruckig times every motion, which the arm tracks under motor control:
pre-grasp, descend, close, lift, transfer, release over the destination tote, return. The attempt
succeeds only when the object comes to rest inside the destination tote. With re-perception, the move to
the pre-grasp passes through a look pose, captures there on the move, and is re-timed toward the grasp
refined from that closer view.

Stop rules: the episode ends when the source tote holds no object that may still be attempted (each
object gets at most `max_attempts_per_object`), after `max_consecutive_failures` failures in a row, or
when the cell clock passes `time_budget_s`. Every spawned object ends in the source tote, in the
destination tote, or dropped outside both.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass

import numpy as np

from binpick.config import Config, perception_budget_s
from binpick.errors import BinpickError
from binpick.geometry import pose_matrix
from binpick.metrics import EpisodeMetrics, PickEvent
from binpick.perception import Grasp, PerceptionRequest
from binpick.perception.grasp import rank, top_down_rotation
from binpick.perception.refine import change, match, reapproach, still_there, surface_offset
from binpick.planning.kinematics import Chain, solve_ik
from binpick.planning.motion import Limits, Segment, brake, plan
from binpick.recording import NullRecorder
from binpick.sim import camera
from binpick.sim.robot import Panda
from binpick.sim.scene import SceneObject, build_pile
from binpick.sim.world import World

LOG_EVERY_S = 0.1
HELD_MIN_WIDTH_M = 0.002
REPLAN_GRASPS = 3  # new-view grasps tried by IK when the target is gone: few, as the arm is moving meanwhile
PILE_ABOVE_RIM_M = 0.10  # a delivered object may rest on the destination pile above the rim


@dataclass
class Plan:
    grasp: Grasp
    q_pre: np.ndarray
    q_grasp: np.ndarray
    q_lift: np.ndarray
    q_release: np.ndarray
    target: SceneObject | None
    rotation: np.ndarray  # the TCP rotation IK solved for: the grasp's, or turned by half a turn


class Cell:
    def __init__(self, cfg: Config, proposer, recorder=None, gui: bool = False):
        self.cfg = cfg
        self.proposer = proposer
        self.rec = recorder or NullRecorder()
        # Separate streams, so that a change in planning does not change the pile.
        scene_rng, self.rng, self.camera_rng = (np.random.default_rng([cfg.seed, k]) for k in range(3))
        self.world = World(cfg.physics, gui=gui)
        self.source = self.world.add_tote(cfg.source, rgba=(0.2, 0.35, 0.6, 1))
        self.destination = self.world.add_tote(cfg.destination, rgba=(0.25, 0.55, 0.3, 1))
        self.robot = Panda(self.world, cfg.robot)
        self.chain = Chain.from_urdf(cfg.robot.urdf_path, cfg.robot.tcp_link, cfg.robot.arm_joints)
        self.base_from_world = np.linalg.inv(pose_matrix(*self.robot.base_pose()))
        r = cfg.robot
        self.limits = Limits(np.array(r.max_velocity), np.array(r.max_acceleration), np.array(r.max_jerk))
        self.fast = self.limits.scaled(cfg.motion.speed_frac)
        self.slow = self.limits.scaled(cfg.motion.speed_frac * cfg.motion.approach_speed_frac)
        self.q_target = np.asarray(r.home_q, dtype=float)
        self.event: PickEvent | None = None
        self.unstepped_s = 0.0
        self._phase = "wait"
        self._next_log = 0.0
        observe = self.observe_pose()
        self.observe_rotation = observe[:3, :3]
        self.q_observe = self._ik_or_fail(
            observe, "the observation pose above the source tote", "lower motion.observe_height_m or move the tote"
        )
        self.check_layout()
        self.objects = build_pile(self.world, self.source, cfg.scene, scene_rng)
        self.attempts_on: Counter = Counter()
        self.failed: list[tuple[int, np.ndarray, np.ndarray]] = []  # (body, grasp point, body position then)
        self.rec.setup(self)
        self.metrics = EpisodeMetrics(objects=len(self.objects))

    # ---- poses -------------------------------------------------------------------------------
    def observe_pose(self) -> np.ndarray:
        """TCP pose that puts the wrist camera above the source tote's centre, looking down."""
        cam_offset = self._camera_in_tcp()
        T_cam = np.eye(4)
        T_cam[:3, :3] = np.diag([1.0, -1.0, -1.0])
        T_cam[:3, 3] = self.source.center + [0, 0, self.cfg.motion.observe_height_m]
        return T_cam @ np.linalg.inv(cam_offset)

    def _camera_in_tcp(self) -> np.ndarray:
        tcp = pose_matrix(*self.robot.tcp_pose())
        cam = pose_matrix(*self.robot.camera_pose())
        return np.linalg.inv(tcp) @ cam

    def _ik(self, T_world: np.ndarray, seed: np.ndarray) -> np.ndarray | None:
        m = self.cfg.motion
        return solve_ik(
            self.chain,
            self.base_from_world @ T_world,
            seed,
            self.rng,
            rest_q=np.asarray(self.cfg.robot.home_q),
            pos_tol=m.ik_position_tol_m,
            rot_tol=m.ik_orientation_tol_rad,
        )

    def _ik_or_fail(self, T_world, what: str, fix: str = "move the totes closer to the robot base") -> np.ndarray:
        q = self._ik(T_world, self.q_target)
        if q is None:
            raise BinpickError(f"the robot cannot reach {what}; {fix}")
        return q

    def check_layout(self) -> None:
        """Refuse layouts whose tote corners the arm cannot reach top-down."""
        for name, tote, z in (("source", self.source, 0.03), ("destination", self.destination, None)):
            h = self.cfg.motion.release_height_m if z is None else z
            for sx in (-1, 1):
                for sy in (-1, 1):
                    corner = tote.center + np.array([sx, sy, 0]) * np.append(tote.half_inner * 0.85, 0)
                    T = np.eye(4)
                    T[:3, :3] = top_down_rotation((1.0, 0.0))
                    T[:3, 3] = corner + [0, 0, h]
                    if self._ik(T, self.q_observe) is None:
                        raise BinpickError(
                            f"the robot cannot reach the {name} tote's corner at {np.round(corner, 3).tolist()}; "
                            "move the tote closer to the robot base"
                        )

    # ---- clock ---------------------------------------------------------------------------------
    def _step(self, n: int = 1) -> None:
        for _ in range(n):
            self.world.step()
            if self.event is not None:
                ph = self.event.phases_s
                ph[self._phase] = ph.get(self._phase, 0.0) + self.world.dt
            if self.world.sim_time_s >= self._next_log:
                self._next_log = self.world.sim_time_s + LOG_EVERY_S
                self.rec.log_state(self)

    def _hold(self, seconds: float, phase: str) -> None:
        self._phase = phase
        self.robot.command(self.q_target, np.zeros(self.robot.n))
        self._step(int(round(seconds / self.world.dt)))

    @property
    def clock_s(self) -> float:
        """Cell time: simulated physics time plus compute time charged without stepping physics."""
        return self.world.sim_time_s + self.unstepped_s

    def _charge(self, measured_s: float, budget_s: float, phase: str) -> None:
        """Charge compute to the clock. With clock=budget, physics steps through the budgeted slot, so
        neither the picks nor the cell time depend on how fast this machine is; with clock=measured, the
        measured compute is clock time during which the arm holds still at the same pose.
        """
        stepped = budget_s if self.cfg.compute.clock == "budget" else 0.0
        self._hold(stepped, phase)
        self._charge_unstepped(measured_s - stepped, phase)

    def _charge_unstepped(self, extra_s: float, phase: str) -> None:
        """Compute beyond what physics stepped through. With clock=measured: clock time with the world
        frozen. With clock=budget: an overrun, recorded but not charged, since the same seed must give the
        same cell time on every machine; the report gives MPPH with the overruns charged beside it."""
        if extra_s <= 0:
            return
        if self.cfg.compute.clock == "budget":
            self.event.overrun_s += extra_s
            return
        self.unstepped_s += extra_s
        self.event.phases_s[phase] = self.event.phases_s.get(phase, 0.0) + extra_s

    def _follow(self, seg: Segment, k: int = 0, until=None, steps: int | None = None) -> tuple[int, bool]:
        """Track seg's reference under motor control from step k (past its end: hold its final point).

        Runs for `steps` steps, or else to the end of seg; stops early at the first step after which
        until() holds. Returns the step reached and whether until fired.
        """
        dt = self.world.dt
        end = seg.steps(dt)
        for _ in range(end - k if steps is None else steps):
            k += 1
            q, dq, _ = seg.at(k * dt)
            self.robot.command(q, dq)
            self._step()
            if self.event is not None:
                err = float(np.max(np.abs(self.robot.q() - q)))
                self.event.tracking_error_rad = max(self.event.tracking_error_rad, err)
            if until is not None and until():
                return k, True
        return k, False

    def _settle(self, q_goal: np.ndarray) -> bool:
        """Hold the goal until the arm is within tolerance (at most 0.3 s); True when it got there."""
        self.q_target = np.asarray(q_goal)
        for _ in range(int(0.3 / self.world.dt)):
            if np.max(np.abs(self.robot.q() - self.q_target)) < self.cfg.robot.settle_tolerance_rad:
                return True
            self.robot.command(self.q_target, np.zeros(self.robot.n))
            self._step()
        return False

    def _execute(self, seg: Segment, phase: str = "motion") -> bool:
        """Track a trajectory under motor control; True when the arm arrived within tolerance."""
        self._phase = phase
        self._follow(seg)
        return self._settle(seg.at(seg.duration_s)[0])

    def _move(self, q_goal, limits: Limits) -> bool:
        return self._execute(plan(self.robot.q(), q_goal, limits, dq0=self.robot.dq()))

    def _actuate_gripper(self, width_m: float, release_from_m: float | None = None, timeout_s: float = 1.5) -> None:
        """Drive the fingers until they reach the width or stall on an object, then dwell.

        With `release_from_m`, return as soon as the fingers have opened 2 cm past that width: the hand
        keeps opening while the arm moves on, as a real cell overlaps them.
        """
        self._phase = "gripper"
        self.robot.grip(width_m)
        self.robot.command(self.q_target, np.zeros(self.robot.n))
        window = 6
        history = [self.robot.gripper_width()]
        for _ in range(int(timeout_s / self.world.dt)):
            self._step()
            w = self.robot.gripper_width()
            history.append(w)
            if release_from_m is not None and w > release_from_m + 0.02:
                return
            if abs(w - width_m) < 0.001 or (len(history) > window and abs(history[-window] - w) < 2e-4):
                break
        self._hold(self.cfg.robot.gripper.settle_s, "gripper")

    # ---- perception and planning ----------------------------------------------------------------
    def capture(self):
        self._hold(self.cfg.camera.frame_latency_s, "perception")
        T_cam = pose_matrix(*self.robot.camera_pose())
        return camera.render(self.world.client, self.cfg.camera, T_cam, self.camera_rng, self.clock_s)

    def _request(self, frame, max_grasps: int) -> PerceptionRequest:
        """What the proposer may know: the image, the tote's interior box and the gripper's stroke."""
        lo = self.source.center - np.append(self.source.half_inner, 0)
        hi = self.source.center + np.append(self.source.half_inner, self.cfg.source.inner_size_m[2])
        return PerceptionRequest(frame, lo, hi, self.cfg.robot.gripper.max_width_m, max_grasps)

    def _propose(self, frame) -> tuple[list[Grasp], float]:
        """Run the proposer on a frame; returns the grasps and the measured compute, also added to the event."""
        req = self._request(frame, self.cfg.perception.max_grasps)
        t0 = time.perf_counter()
        grasps = rank(self.proposer(req))
        measured = time.perf_counter() - t0
        self.event.perception_measured_s += measured
        return grasps, measured

    def perceive(self, frame) -> list[Grasp]:
        """Propose with the arm at rest, charging the compute to the clock."""
        grasps, measured = self._propose(frame)
        self._charge(measured, perception_budget_s(self.cfg), "perception")
        return grasps

    def _near_failure(self, point) -> bool:
        """A grasp close to one that failed on an object that has not moved since would fail again."""
        r = self.cfg.episode.avoid_radius_m
        for body, where, pose in self.failed:
            if np.linalg.norm(where - point) < r and np.linalg.norm(self.world.body_position(body) - pose) < 0.01:
                return True
        return False

    def _object_at(self, point) -> SceneObject | None:
        """The object whose surface is nearest a grasp point, within 3 cm: bookkeeping, not perception."""
        best, best_d = None, 0.03
        for o in self.objects:
            d = self.world.distance_to(o.body, point, best_d)
            if d < best_d:
                best, best_d = o, d
        return best

    def _candidates(self, grasps: list[Grasp]) -> list[tuple[Grasp, SceneObject | None]]:
        """Grasps worth planning: not where a grasp failed, not on an object out of attempts."""
        cap = self.cfg.episode.max_attempts_per_object
        tries = []
        for g in grasps:
            if self._near_failure(g.position):
                continue
            target = self._object_at(g.position)
            if target is None or self.attempts_on[target.body] < cap:
                tries.append((g, target))
        return tries

    def plan_pick(self, grasps: list[Grasp]) -> tuple[Plan | None, str]:
        t0 = time.perf_counter()
        tries = self._candidates(grasps)
        reason = "no_grasp" if not tries else "unreachable"
        result = self._plan_grasps(tries[: self.cfg.motion.max_plan_grasps])
        measured = time.perf_counter() - t0
        self.event.planning_measured_s += measured
        self._charge(measured, self.cfg.compute.planning_budget_s, "planning")
        return result, reason

    def _plan_grasps(self, tries, reference: np.ndarray | None = None, seed: np.ndarray | None = None) -> Plan | None:
        """IK for pre-grasp, grasp, lift and release; the first grasp (either yaw) that all four reach.

        The yaw nearer `reference` (the observation pose's unless given) is tried first; IK starts from `seed`.
        """
        m = self.cfg.motion
        reference = self.observe_rotation if reference is None else reference
        seed = self.q_observe if seed is None else seed
        result = None
        for g, target in tries:
            flips = (False, True) if g.rotation[:, 0] @ reference[:, 0] >= 0 else (True, False)
            for flip in flips:
                R = g.rotation @ np.diag([-1.0, -1.0, 1.0]) if flip else g.rotation
                T = np.eye(4)
                T[:3, :3], T[:3, 3] = R, g.position
                T_pre = T.copy()
                T_pre[:3, 3] -= R[:, 2] * m.pregrasp_m
                q_pre = self._ik(T_pre, seed)
                if q_pre is None:
                    continue
                q_grasp = self._ik(T, q_pre)
                T_lift = T.copy()
                T_lift[2, 3] += m.lift_m
                q_lift = None if q_grasp is None else self._ik(T_lift, q_grasp)
                if q_lift is None:
                    continue
                T_rel = T_lift.copy()
                T_rel[:3, 3] = self.destination.center + [0, 0, m.release_height_m]
                q_rel = self._ik(T_rel, q_lift)
                if q_rel is not None:
                    result = Plan(g, q_pre, q_grasp, q_lift, q_rel, target, R)
                    break
            if result is not None:
                break
        return result

    # ---- re-perception on the way down --------------------------------------------------------------
    def _approach(self, chosen: Plan) -> tuple[bool, Plan]:
        """Pre-grasp, then descend. With re-perception, pass through a look pose on the way to the
        pre-grasp, capture there without stopping, and go on toward the refined grasp on a motion re-timed
        from the current state (capture "stop" halts at the look pose instead)."""
        rp, dt = self.cfg.perception.reperceive, self.world.dt
        seg, k = plan(self.robot.q(), chosen.q_pre, self.fast, dq0=self.robot.dq()), 0
        for height in rp.heights() if rp.enabled else []:
            waypoint = self._look_waypoint(chosen, height)
            if waypoint is None:
                self.event.looks.append({"height_m": height, "status": "skipped", "detail": "look pose out of reach"})
                continue
            q_look, dq_look = waypoint
            q, dq, ddq = seg.at(k * dt)
            self._phase = "motion"
            self._follow(plan(q, q_look, self.fast, dq0=dq, ddq0=ddq, dq1=dq_look))
            onward = plan(q_look, chosen.q_pre, self.fast, dq0=dq_look)
            chosen, seg, k = self._look(chosen, onward, 0, self.fast, height)
        self._phase = "motion"
        self._follow(seg, k)
        ok = self._settle(seg.at(seg.duration_s)[0])
        ok &= self._move(chosen.q_grasp, self.slow)
        return ok, chosen

    def _look_waypoint(self, chosen: Plan, height: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Joint position and velocity that put the camera `height` above the target, looking straight
        down as in the first look, and moving straight down at the look speed (zero for capture "stop")."""
        rp = self.cfg.perception.reperceive
        cam_in_tcp = self._camera_in_tcp()
        T_cam = np.eye(4)
        T_cam[:3, :3] = chosen.rotation @ cam_in_tcp[:3, :3]
        T_cam[:3, 3] = chosen.grasp.position + [0.0, 0.0, height]
        q = self._ik(T_cam @ np.linalg.inv(cam_in_tcp), chosen.q_pre)
        if q is None:
            return None
        if rp.capture == "stop":
            return q, np.zeros_like(q)
        _, J = self.chain.jacobian(q)
        twist = np.zeros(6)
        twist[:3] = self.base_from_world[:3, :3] @ [0.0, 0.0, -rp.look_speed_mps]
        dq = np.linalg.pinv(J) @ twist  # no rotation, so the camera moves as the TCP does
        dq *= min(1.0, float(np.min(0.5 * self.fast.velocity / np.maximum(np.abs(dq), 1e-9))))
        return q, dq

    def _look(self, chosen: Plan, seg: Segment, k: int, limits: Limits, height: float):
        """One extra look: capture, propose, match the target, re-plan; returns the plan and the motion to
        follow from here, and the step to follow it from."""
        rp, dt = self.cfg.perception.reperceive, self.world.dt
        axis = pose_matrix(*self.robot.camera_pose())[:3, 2]
        look = {
            "height_m": round(height, 3),
            "camera_speed_mps": round(self.robot.camera_speed(), 3),
            "camera_tilt_deg": round(float(np.degrees(np.arccos(np.clip(-axis[2], -1.0, 1.0)))), 1),
        }
        if rp.capture == "stop":
            self._phase = "perception"  # braking for the look is part of its cost
            seg = brake(*seg.at(k * dt), limits)
            k, _ = self._follow(seg)
            self._settle(seg.at(seg.duration_s)[0])
            frame = self.capture()
            grasps = self.perceive(frame)
        else:
            frame, k = self._capture_moving(seg, k)
            grasps, measured = self._propose(frame)
            k = self._charge_moving(seg, k, measured, perception_budget_s(self.cfg))
        t0 = time.perf_counter()
        refined, status = self._refine(chosen, grasps, frame, look)
        k = self._charge_moving(seg, k, time.perf_counter() - t0, self.cfg.compute.refine_budget_s)
        before = chosen.grasp
        if refined is not None:
            chosen = refined
            self._open_for(chosen.grasp)
            q, dq, ddq = seg.at(k * dt)
            seg, k = plan(q, chosen.q_pre, limits, dq0=dq, ddq0=ddq), 0
        moved_mm, moved_deg = change(before, chosen.grasp)
        look.update(
            detections=len(grasps),
            status=status,
            moved_mm=round(moved_mm, 1),
            moved_deg=round(moved_deg, 1),
            before=before.to_dict(),
            after=chosen.grasp.to_dict(),
        )
        self.event.looks.append(look)
        self.rec.log_look(self, frame, grasps, before, chosen.grasp)
        return chosen, seg, k

    def _capture_moving(self, seg: Segment, k: int):
        """Expose while the arm keeps tracking seg, then wait out the rest of the frame latency, still moving."""
        self._phase = "perception"
        cam = self.cfg.camera
        n = max(1, int(round(cam.exposure_s / self.world.dt)))
        renders = []
        for i in range(n + 1):
            T_cam = pose_matrix(*self.robot.camera_pose())
            renders.append(camera.render(self.world.client, cam, T_cam, None, self.clock_s))
            if i < n:
                k, _ = self._follow(seg, k, steps=1)
        frame = camera.add_noise(camera.expose(renders), cam, self.camera_rng)
        rest = int(round(max(0.0, cam.frame_latency_s - n * self.world.dt) / self.world.dt))
        k, _ = self._follow(seg, k, steps=rest)
        return frame, k

    def _charge_moving(self, seg: Segment, k: int, measured_s: float, budget_s: float) -> int:
        """Compute on the move: the arm keeps tracking seg through the slot (the measured time with
        clock=measured); what overruns the budget is charged as in `_charge`."""
        self._phase = "perception"
        stepped = budget_s if self.cfg.compute.clock == "budget" else measured_s
        k, _ = self._follow(seg, k, steps=int(round(stepped / self.world.dt)))
        self._charge_unstepped(measured_s - stepped, "perception")
        return k

    def _refine(self, chosen: Plan, grasps: list[Grasp], frame, look: dict) -> tuple[Plan | None, str]:
        """The target seen again and re-planned ("refined"). If the new view does not propose it but its
        depth shows it where it was, or it is out of view, None: the approach goes on as planned ("kept"),
        since a missed detection is not evidence against a grasp the first look found. If it moved or is
        covered, or its refined grasp is out of reach, the best grasp of the new view ("replanned")."""
        rp = self.cfg.perception.reperceive
        approach = chosen.grasp.rotation[:, 2]
        seed = chosen.q_pre
        offset = surface_offset(chosen.grasp, frame)
        there = still_there(offset)
        look["target"] = "out of view" if offset is None else "in place" if there else "moved or covered"
        seen = match(chosen.grasp, grasps, rp.match_radius_m)
        if seen is not None:
            seen = reapproach(seen, approach)
            refined = self._plan_grasps([(seen, chosen.target)], reference=chosen.rotation, seed=seed)
            if refined is not None:
                return refined, "refined"
        elif there:
            return None, "kept"
        tries = [(reapproach(g, approach), t) for g, t in self._candidates(grasps)[:REPLAN_GRASPS]]
        refined = self._plan_grasps(tries, reference=chosen.rotation, seed=seed)
        return (refined, "replanned") if refined is not None else (None, "kept")

    # ---- the cycle ---------------------------------------------------------------------------------
    def _held_object(self) -> SceneObject | None:
        if self.robot.gripper_width() < HELD_MIN_WIDTH_M:
            return None
        for o in self.objects:
            if self.robot.fingers_touching(o.body):
                return o
        return None

    def _wait_at_rest(self, body: int) -> None:
        self._phase = "wait"
        for _ in range(int(self.cfg.episode.rest_timeout_s / self.world.dt / 10)):
            if self.world.body_speed(body) < 0.01:
                return
            self._step(10)

    def attempt(self) -> PickEvent:
        t0 = self.clock_s
        self.event = ev = PickEvent(self.metrics.attempts, "failure", "no_grasp", t0, t0)
        ev.pile = len(self.in_source())
        frame = self.capture()
        grasps = self.perceive(frame)
        ev.candidates = len(grasps)
        chosen, reason = self.plan_pick(grasps)
        self.rec.log_perception(self, frame, grasps, chosen.grasp if chosen else None)
        if chosen is None:
            ev.reason = reason
            return self._finish(ev)
        ev.grasp = chosen.grasp.to_dict()
        ev.object = chosen.target.name if chosen.target else None
        self._open_for(chosen.grasp)
        first = chosen.grasp
        ok, chosen = self._approach(chosen)
        if ev.looks:
            ev.refined = any(look["status"] in ("refined", "replanned") for look in ev.looks)
            mm, deg = change(first, chosen.grasp)
            ev.moved_mm, ev.moved_deg = round(mm, 1), round(deg, 1)
            ev.grasp = chosen.grasp.to_dict()
        ev.collision = not ok or self._arm_hits_tote()
        self._actuate_gripper(0.0)
        ev.closed_width_m = round(self.robot.gripper_width(), 4)
        held = self._held_object()
        touched = held or chosen.target
        if touched is not None:
            self.attempts_on[touched.body] += 1
            ev.object = touched.name
        self._move(chosen.q_lift, self.slow)
        if held is None or self._held_object() is None:
            ev.reason = "collision" if ev.collision and held is None else ("slipped" if held else "empty_grasp")
            ev.detail = {
                "collision": "approach blocked, nothing between the fingers",
                "slipped": "lost during lift",
                "empty_grasp": "nothing between the fingers after closing",
            }[ev.reason]
            self._actuate_gripper(self.cfg.robot.gripper.max_width_m)
            self._move(self.q_observe, self.fast)
            return self._finish(ev, touched)
        self._move(chosen.q_release, self.fast)
        still_held = self._held_object() is held
        self._actuate_gripper(self.cfg.robot.gripper.max_width_m, release_from_m=self.robot.gripper_width())
        self._move(self.q_observe, self.fast)
        self._wait_at_rest(held.body)
        if self.destination.contains(self.world.body_position(held.body), above_rim_m=PILE_ABOVE_RIM_M):
            ev.outcome, ev.reason = "success", None
        else:
            ev.reason = "missed_destination" if still_held else "slipped"
            ev.detail = "came to rest outside the destination" if still_held else "lost during transfer"
        return self._finish(ev)

    def _open_for(self, grasp: Grasp) -> None:
        """Open the fingers 1 cm wider than the grasp's opening while the arm approaches."""
        self.robot.grip(min(grasp.width_m + 0.01, self.cfg.robot.gripper.max_width_m))

    def _arm_hits_tote(self) -> bool:
        return self.robot.touching(self.source.body) or self.robot.touching(self.destination.body)

    def _finish(self, ev: PickEvent, target: SceneObject | None = None) -> PickEvent:
        ev.end_s = self.clock_s
        if ev.outcome == "failure" and target is not None and ev.grasp is not None:
            pos = np.asarray(ev.grasp["position_m"])
            self.failed.append((target.body, pos, self.world.body_position(target.body)))
        self.event = None
        self.metrics.add(ev)
        self.rec.log_pick(self, ev)
        return ev

    def ideal_cycle_s(self) -> float:
        """The fastest perfect pick this layout allows: over grasps spread across the source tote, the
        quickest cycle with every phase at its nominal cost and nothing failing. 3600 / this is the
        ideal-cycle MPPH."""
        hx, hy = self.source.half_inner * 0.5
        best = float("nan")
        for dx, dy in ((0, 0), (-hx, -hy), (-hx, hy), (hx, -hy), (hx, hy)):
            for yaw in ((1.0, 0.0), (0.0, 1.0)):
                grasp = Grasp(self.source.center + [dx, dy, 0.06], top_down_rotation(yaw), 0.05, 1.0)
                chosen = self._plan_grasps([(grasp, None)])
                if chosen is not None:
                    best = np.nanmin([best, self._nominal_cycle_s(chosen)])
        return float(best)

    def _nominal_cycle_s(self, chosen: Plan) -> float:
        g = self.cfg.robot.gripper
        legs = [
            (self.q_observe, chosen.q_pre, self.fast),
            (chosen.q_pre, chosen.q_grasp, self.slow),
            (chosen.q_grasp, chosen.q_lift, self.slow),
            (chosen.q_lift, chosen.q_release, self.fast),
            (chosen.q_release, self.q_observe, self.fast),
        ]
        motion = sum(plan(a, b, lim).duration_s for a, b, lim in legs)
        stroke = 0.02  # close the last 2 cm onto the object, open 2 cm to let go
        gripper = 2 * (stroke / g.speed_mps) + g.settle_s
        compute = self.cfg.camera.frame_latency_s + perception_budget_s(self.cfg)
        compute += self.cfg.compute.planning_budget_s
        return motion + gripper + compute

    # ---- the episode -----------------------------------------------------------------------------
    def in_source(self) -> list[SceneObject]:
        """Objects still in the source tote (3 cm of slack for one resting on the wall)."""
        return [o for o in self.objects if self.source.contains(self.world.body_position(o.body), margin_m=0.03)]

    def pickable(self) -> list[SceneObject]:
        cap = self.cfg.episode.max_attempts_per_object
        return [o for o in self.in_source() if self.attempts_on[o.body] < cap]

    def _warm_up(self) -> None:
        """One untimed proposal before the clock starts, as a real cell loads its model before the shift:
        first calls pay for lazy initialisation that no later pick pays."""
        frame = camera.render(self.world.client, self.cfg.camera, pose_matrix(*self.robot.camera_pose()))
        self.proposer(self._request(frame, 1))

    def run(self, on_pick=None, should_stop=None) -> str:
        """Loop attempts until a stop rule fires; returns the rule that ended the episode."""
        ep = self.cfg.episode
        self._phase = "motion"
        self._move(self.q_observe, self.fast)
        self._warm_up()
        streak = 0
        while True:
            if not self.pickable():
                return "source_empty"
            if streak >= ep.max_consecutive_failures:
                return "consecutive_failures"
            if self.metrics.cell_time_s >= ep.time_budget_s:
                return "time_budget"
            if should_stop is not None and should_stop():
                return "interrupted"
            ev = self.attempt()
            streak = 0 if ev.outcome == "success" else streak + 1
            if on_pick is not None:
                on_pick(self, ev)
            if ev.reason in ("no_grasp", "unreachable"):
                # Nothing moved since the capture, so looking again would see the same scene.
                return ev.reason

    def accounting(self) -> dict[str, int]:
        """Where every spawned object is: source tote, destination tote, or dropped outside both."""
        counts = Counter()
        for o in self.objects:
            pos = self.world.body_position(o.body)
            if self.destination.contains(pos, margin_m=0.03, above_rim_m=PILE_ABOVE_RIM_M):
                counts["destination"] += 1
            elif self.source.contains(pos, margin_m=0.03):
                counts["source"] += 1
            else:
                counts["dropped"] += 1
        return {k: counts.get(k, 0) for k in ("source", "destination", "dropped")}

    def close(self) -> None:
        self.world.close()

"""Motion under motor control, the gripper, holding still, and the camera: everything that steps physics.

The executor commands the arm along ruckig trajectories and the fingers to a width; the clock bills the
steps to whichever phase the caller opened.
"""

from __future__ import annotations

import numpy as np

from binpick.core.geometry import snap
from binpick.planning.motion import Limits, Segment, plan, plan_legs
from binpick.sim import camera
from binpick.sim.depth_sensor import sense

SETTLE_MAX_S = 0.3
STOPPED_RAD_S = 0.02  # a guarded move has stopped once no joint moves faster than this (the reflex's "at rest")
GUARD_HOLD_S = 0.004  # a guarded move stops on a press that lasts this long: one step, ahead of the reflex
GRIP_STALL_WINDOW = 6  # steps over which a finger width that no longer changes has stalled on an object
RELEASE_PAST_M = 0.02  # on release, go on once the fingers have opened this far past the held width
# A pressing stroke's vertical admittance: stable on a stiff contact while k dt / b < 1 (the pads' 6.5e5 N/m at
# 240 Hz: b > 2.7e3), and 20 N of error moves the reference 4 mm/s. It gives or takes at most PRESS_TRAVEL_M.
PRESS_ADMITTANCE_NS_M = 5.0e3
PRESS_TRAVEL_M = 0.02


class Executor:
    def __init__(self, workcell, clock):
        self.wc = workcell
        self.robot = workcell.robot
        self.clock = clock
        self.cfg = workcell.cfg
        self.q_target = np.asarray(self.cfg.robot.home_q, dtype=float)

    def hold(self, seconds: float) -> None:
        self.robot.command(self.q_target, np.zeros(self.robot.n))
        self.clock.step(self.clock.steps(seconds))

    def come_to_rest(self, still_rad_s: float, max_s: float) -> bool:
        """Hold the current target until no joint moves faster than still_rad_s (at most max_s); True at rest."""
        self.robot.command(self.q_target, np.zeros(self.robot.n))
        for _ in range(self.clock.steps(max_s)):
            if float(np.max(np.abs(self.robot.dq()))) <= still_rad_s:
                return True
            self.clock.step()
        return float(np.max(np.abs(self.robot.dq()))) <= still_rad_s

    def stop(self) -> bool:
        """A guarded move's stop: hold where the arm is now at zero velocity until it is still (at most SETTLE_MAX_S),
        as a motion generator that sensed contact brakes; True at rest. settle() at the arm's own position would
        find it there at once and leave the last command's velocity on: the arm ran on into what it met, and the
        next move set off with that velocity (a drag's stroke met the part at 150-450 N)."""
        self.q_target = self.robot.q()
        return self.come_to_rest(STOPPED_RAD_S, SETTLE_MAX_S)

    def follow(self, seg: Segment, k: int = 0, until=None, steps: int | None = None) -> tuple[int, bool]:
        """Track seg's reference under motor control from step k (past its end: hold its final point).

        Runs for `steps` steps, or else to the end of seg; stops early at the first step after which
        until() holds. Returns the step reached and whether until fired.
        """
        dt = self.clock.dt
        end = seg.steps(dt)
        for _ in range(end - k if steps is None else steps):
            k += 1
            q, dq, _ = seg.at(k * dt)
            self._reference = q
            self.robot.command(q, dq)
            self.clock.step()
            ledger = self.clock.ledger
            if ledger is not None:
                err = float(np.max(np.abs(self.robot.q() - q)))
                ledger.tracking_error_rad = max(ledger.tracking_error_rad, err)
            if until is not None and until():
                return k, True
        return k, False

    def settle(self, q_goal: np.ndarray, until=None) -> bool:
        """Hold the goal until the arm is within tolerance (at most 0.3 s, or until until() holds); True when it
        got there."""
        self.q_target = np.asarray(q_goal)
        for _ in range(int(SETTLE_MAX_S / self.clock.dt)):
            if np.max(np.abs(self.robot.q() - self.q_target)) < self.cfg.robot.settle_tolerance_rad:
                return True
            self.robot.command(self.q_target, np.zeros(self.robot.n))
            self.clock.step()
            if until is not None and until():
                return False
        return False

    def execute(self, seg: Segment, k: int = 0) -> bool:
        """Track a trajectory to its end; True when the arm arrived within tolerance."""
        self.follow(seg, k)
        return self.settle(seg.at(seg.duration_s)[0])

    def track(self, waypoints, limits: Limits) -> bool:
        """Through joint waypoints (position, velocity) in turn, from the arm's state; True when it arrived."""
        self.through([(q, dq, limits) for q, dq in waypoints])
        return self.settle(waypoints[-1][0])

    def through(
        self, legs, start=None, until=None, guard_all: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Through (position, velocity, limits) targets in turn without stopping at any (`plan_legs`), from
        `start` or the arm's state. Returns the state reached; the caller settles where the last is at rest.
        `until` guards the last leg (every leg with `guard_all`): where it fires the arm stops and holds, and the
        state is None."""
        q, dq, ddq = start if start is not None else (self.robot.q(), self.robot.dq(), None)
        segments, state = plan_legs(q, legs, dq, ddq)
        for i, seg in enumerate(segments):
            _, stopped = self.follow(seg, until=until if guard_all or i == len(segments) - 1 else None)
            if stopped:
                self.q_target = self.robot.q()
                self.robot.command(self.q_target, np.zeros(self.robot.n))
                return None
        return state

    def open_moving(self, seg: Segment, k: int, width_m: float, held_m: float) -> bool:
        """Start opening the fingers while the arm tracks the rest of seg; True once they opened 2 cm past
        the held width before its end (then the arm may go on from where it is)."""
        self.robot.grip(width_m)
        _, opened = self.follow(seg, k, until=lambda: self.robot.gripper_width() > held_m + RELEASE_PAST_M)
        self.q_target = seg.at(seg.duration_s)[0]
        return opened

    def guarded(self, q_goal, limits: Limits, guard_rad: float, force_n: float | None = None) -> bool:
        """Move toward q_goal, stopping where the arm falls `guard_rad` behind its reference (it met
        something: a guarded move, sensed from the joint positions) or, with `force_n`, where the external force
        on the hand passes it on any axis for GUARD_HOLD_S (as the reflex reads it, so the move stops first);
        True when it stopped early."""
        seg = plan(self.robot.q(), q_goal, limits, dq0=self.robot.dq())
        pressed = self.force_guard(force_n) if force_n is not None else (lambda: False)
        _, blocked = self.follow(seg, until=lambda: self._behind() > guard_rad or pressed())
        if blocked:
            self.stop()
        else:
            self.settle(q_goal)
        return blocked

    def pressing(self, q_goal, limits: Limits, press_n: float, guard_rad: float, guard_n: float) -> bool:
        """Move toward q_goal while pressing down on what the hand touches with about press_n, as a force-controlled
        stroke does (libfranka's force_control example regulates the sensed external force): each step the
        reference rises or sinks along the world's vertical by (F_z - press_n) dt / PRESS_ADMITTANCE_NS_M. A
        position-controlled press into a rigid part is all or nothing: 0.1 mm of a pad's travel is 65 N.
        Stops where the arm falls guard_rad behind or the horizontal force passes guard_n for GUARD_HOLD_S; True
        when it stopped early. Ends at rest, still pressing."""
        seg = plan(self.robot.q(), q_goal, limits, dq0=self.robot.dq())
        dt, chain = self.clock.dt, self.wc.chain
        up = self.wc.base_from_world[:3, :3] @ np.array([0.0, 0.0, 1.0])
        resisted = self._held_above(lambda: float(np.linalg.norm(self.robot.external_force()[:2])), guard_n)
        rise, blocked = 0.0, False
        for k in range(1, seg.steps(dt) + 1):
            q, dq, _ = seg.at(k * dt)
            force_z = float(self.robot.external_force()[2])
            rise += (force_z - press_n) * dt / PRESS_ADMITTANCE_NS_M
            rise = float(np.clip(rise, -PRESS_TRAVEL_M, PRESS_TRAVEL_M))
            offset = np.linalg.pinv(chain.jacobian(q)[1]) @ np.concatenate([up * rise, np.zeros(3)])
            self._reference = snap(q + offset)  # the same reference on every CPU
            self.robot.command(self._reference, dq)
            self.clock.step()
            if self._behind() > guard_rad or resisted():
                blocked = True
                break
        if blocked:
            self.stop()
        else:
            self.settle(self._reference)
        return blocked

    def _behind(self) -> float:
        return float(np.max(np.abs(self.robot.q() - self._reference)))

    def move(self, q_goal, limits: Limits) -> bool:
        return self.execute(plan(self.robot.q(), q_goal, limits, dq0=self.robot.dq()))

    def force_guard(self, force_n: float):
        """A check to call after each step that fires once the external force has passed force_n on any axis for
        GUARD_HOLD_S."""
        return self._held_above(lambda: float(np.max(np.abs(self.robot.external_force()))), force_n)

    def _held_above(self, reading, limit_n: float):
        """A check to call after each step that fires once reading() has stayed above limit_n for GUARD_HOLD_S."""
        need = max(1, round(GUARD_HOLD_S / self.clock.dt))
        above = 0

        def pressing() -> bool:
            nonlocal above
            above = above + 1 if reading() > limit_n else 0
            return above >= need

        return pressing

    def press_guard(self, approach: np.ndarray):
        """A check to call after each step that fires once the hand has pressed along `approach` harder than
        motion.guard_force_n for GUARD_HOLD_S; None without a guard."""
        guard_n = self.cfg.motion.guard_force_n
        if guard_n is None:
            return None
        return self._held_above(lambda: -self.robot.external_force() @ approach, guard_n)

    def descend(self, q_goal, limits: Limits, approach: np.ndarray) -> bool:
        """A guarded move down to the grasp (`arrive` with one leg). True when it arrived."""
        return self.arrive([(q_goal, np.zeros(self.robot.n), limits)], approach)

    def arrive(self, legs, approach: np.ndarray, start=None) -> bool:
        """Through (position, velocity, limits) legs without a stop, to rest at the last, every leg and the settle
        guarded: where the hand presses along its approach harder than motion.guard_force_n for GUARD_HOLD_S on
        end (the external force the Panda estimates, as its reflex reads it; a rigid contact's one-step spike as a
        finger brushes a part is not a press) the arm stops and holds where it is, so the close that follows
        does not push on. True when it arrived."""
        pressing = self.press_guard(approach)
        if pressing is None:
            self.through(legs, start=start)
            return self.settle(legs[-1][0])
        reached = self.through(legs, start=start, until=pressing, guard_all=True)
        if reached is not None and self.settle(legs[-1][0], until=pressing):
            return True
        self.q_target = self.robot.q()
        self.robot.command(self.q_target, np.zeros(self.robot.n))
        return False

    def grip(self, width_m: float, release_from_m: float | None = None, timeout_s: float = 1.5) -> None:
        """Drive the fingers until they reach the width or stall on an object, then dwell.

        With `release_from_m`, return as soon as the fingers have opened 2 cm past that width: the hand
        keeps opening while the arm moves on, as a real cell overlaps them.
        """
        self.robot.grip(width_m)
        self.robot.command(self.q_target, np.zeros(self.robot.n))
        history = [self.robot.gripper_width()]
        for _ in range(int(timeout_s / self.clock.dt)):
            self.clock.step()
            w = self.robot.gripper_width()
            history.append(w)
            if release_from_m is not None and w > release_from_m + RELEASE_PAST_M:
                return
            stalled = len(history) > GRIP_STALL_WINDOW and abs(history[-GRIP_STALL_WINDOW] - w) < 2e-4
            if abs(w - width_m) < 0.001 or stalled:
                break
        if width_m == 0.0 and self.cfg.robot.gripper.grasp == "force":
            self.robot.squeeze()
        self.hold(self.cfg.robot.gripper.settle_s)

    def preopen(self, width_m: float) -> None:
        """Set the fingers moving toward a width while the arm goes on."""
        self.robot.grip(min(width_m, self.cfg.robot.gripper.max_width_m))

    def charge(self, measured_s: float, budget_s: float, overrun: bool = False) -> None:
        """Compute with the arm at rest: hold through the slot physics steps, charge the rest (with
        `overrun`, also what ran past the slot in clock=budget mode)."""
        stepped, extra = self.clock.split(measured_s, budget_s)
        self.hold(stepped)
        self.clock.charge_unstepped(extra, always=overrun)
        if extra < 0:  # the arm waited the whole slot though this machine finished early: for the report only
            self.clock.unused_s -= extra

    def charge_moving(self, seg: Segment, k: int, measured_s: float, budget_s: float) -> int:
        """Compute on the move: the arm keeps tracking seg through the slot."""
        stepped, extra = self.clock.split_moving(measured_s, budget_s)
        k, _ = self.follow(seg, k, steps=self.clock.steps(stepped))
        self.clock.charge_unstepped(extra)
        return k

    def capture(self):
        """A frame at rest: the arm holds through the frame latency, then the image is what it saw."""
        self.hold(self.cfg.camera.frame_latency_s)
        return self.wc.render(rng=self.wc.camera_rng, time_s=self.clock.now_s)

    def capture_moving(self, seg: Segment, k: int):
        """Expose while the arm keeps tracking seg, then wait out the rest of the frame latency, still moving."""
        cam, dt = self.cfg.camera, self.clock.dt
        n = max(1, int(round(cam.exposure_s / dt)))
        renders = []
        for i in range(n + 1):
            renders.append(self.wc.render(time_s=self.clock.now_s))
            if i < n:
                k, _ = self.follow(seg, k, steps=1)
        frame = sense(camera.expose(renders), cam, self.wc.camera_rng)
        rest = int(round(max(0.0, cam.frame_latency_s - n * dt) / dt))
        k, _ = self.follow(seg, k, steps=rest)
        return frame, k

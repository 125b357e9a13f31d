"""The Panda arm and Franka Hand in pybullet, driven by joint motors. No kinematics solving lives here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p

from binpick.core.errors import BinpickError
from binpick.core.geometry import snap
from binpick.core.quiet import quiet_stdout
from binpick.description.hardware import RobotConfig
from binpick.description.materials import material
from binpick.sim.fingers import PAD_SUFFIX, robot_urdf
from binpick.sim.world import World

# Motor gains of pybullet's velocity-constraint position controller: stiff enough to track a
# jerk-limited trajectory to within a few milliradians without chattering at 240 Hz.
POSITION_GAIN = 0.6
VELOCITY_GAIN = 1.0
# Torsional friction of the rubber pads. Bullet multiplies it with the object's coefficient (0.1), giving
# 0.005 m: about (2/3) * mu * r for a contact patch of radius ~1 cm at mu = 0.8. Without it a pinched
# object pivots freely about the line between the two contacts.
PAD_SPINNING_FRICTION = 0.05
# The fingers' coupling (one motor through a gear, as on the Franka Hand) carries whatever the motor gives: where
# one finger meets a pinned part, the hand stalls and that finger presses with the motor's whole force, both
# fingers' share, into the part and back into the arm (twice the grasp force). 300 N covers the hand's 140 N peak
# twice over; the 50 N it had before let the free finger run on past a stalled one.
GEAR_MAX_N = 300.0
# The estimate's pose-dependent bias (franka_ros #404: 1-2 N that moves with the configuration, from the
# dynamic model's errors): per axis robot.force_bias_n times the sine of the shoulder, elbow and wrist angles.
BIAS_PHASES = np.array([0.3, 1.1, -0.4])


class Panda:
    def __init__(self, world: World, cfg: RobotConfig):
        self.world = world
        self.cfg = cfg
        c = world.client
        self.urdf = urdf = robot_urdf(cfg)
        if not Path(urdf).is_file():
            raise BinpickError(f"robot description {urdf} not found (robot.urdf)")
        try:
            with quiet_stdout():  # pybullet prints its XML errors from C
                self.body = c.loadURDF(str(urdf), cfg.base_m, useFixedBase=True)
        except p.error:
            raise BinpickError(f"cannot load robot description {urdf}") from None
        names = {}
        links = {c.getBodyInfo(self.body)[0].decode(): -1}
        for j in range(c.getNumJoints(self.body)):
            info = c.getJointInfo(self.body, j)
            names[info[1].decode()] = j
            links[info[12].decode()] = j
        try:
            self.arm = [names[n] for n in cfg.arm_joints]
            self.fingers = [names[n] for n in cfg.finger_joints]
            self.tcp_link = links[cfg.tcp_link]
            self.camera_link = links[cfg.camera_link]
        except KeyError as exc:
            raise BinpickError(f"robot description {urdf} has no joint or link {exc}") from None
        self.links = links
        self._movable = [
            j for j in range(c.getNumJoints(self.body)) if c.getJointInfo(self.body, j)[2] != p.JOINT_FIXED
        ]
        self._arm_dof = [self._movable.index(j) for j in self.arm]
        self._forces = list(cfg.max_effort_nm)
        self._position_gains = [POSITION_GAIN] * len(self.arm)
        self._velocity_gains = [VELOCITY_GAIN] * len(self.arm)
        for j in range(c.getNumJoints(self.body)):
            c.changeDynamics(self.body, j, linearDamping=0, angularDamping=0)
        finger_names = [c.getJointInfo(self.body, f)[12].decode() for f in self.fingers]
        # A description without pads of their own: the finger link is its pad.
        self.pads = [links.get(name + PAD_SUFFIX, f) for name, f in zip(finger_names, self.fingers)]
        pad, finger = material(cfg.gripper.pad_material), material(cfg.gripper.finger_material)
        for f, pad_link in zip(self.fingers, self.pads):
            c.changeDynamics(self.body, f, lateralFriction=finger.friction, restitution=finger.restitution)
            c.changeDynamics(self.body, pad_link, lateralFriction=pad.friction, spinningFriction=PAD_SPINNING_FRICTION,
                             restitution=pad.restitution)  # fmt: skip
            if cfg.gripper.pad_stiffness_n_m is not None and pad_link != f:  # the rubber's give, on the pads alone
                c.changeDynamics(self.body, pad_link, contactStiffness=cfg.gripper.pad_stiffness_n_m,
                                 contactDamping=cfg.gripper.pad_damping_n_s_m)  # fmt: skip
        # Gear coupling keeps the two fingers symmetric, like the hand's rack and pinion.
        gear = c.createConstraint(
            self.body, self.fingers[0], self.body, self.fingers[1], p.JOINT_GEAR, [1, 0, 0], [0, 0, 0], [0, 0, 0]
        )
        c.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=GEAR_MAX_N)
        self.pressing = False
        self._force_at, self._force = -2, np.zeros(3)
        self._dq_at, self._dq_prev = -2, np.zeros(len(self._movable))
        self._squeeze = [-cfg.gripper.force_n] * len(self.fingers)
        world.before_step.append(self._press)
        world.before_step.append(self._note_velocity)
        self.reset_state(cfg.home_q, cfg.gripper.max_width_m)

    def reset_state(self, q, width_m: float) -> None:
        """Place the arm at its start configuration before the episode begins (the only reset)."""
        c = self.world.client
        for j, qj in zip(self.arm, q):
            c.resetJointState(self.body, j, qj)
        for f in self.fingers:
            c.resetJointState(self.body, f, width_m / 2)
        self.command(np.asarray(q), np.zeros(len(q)))
        self.grip(width_m)

    @property
    def n(self) -> int:
        return len(self.arm)

    def q(self) -> np.ndarray:
        return np.array([s[0] for s in self.world.client.getJointStates(self.body, self.arm)])

    def dq(self) -> np.ndarray:
        return np.array([s[1] for s in self.world.client.getJointStates(self.body, self.arm)])

    def command(self, q, dq) -> None:
        """Joint position + velocity targets for the motors; torques bounded by the Panda's ratings."""
        self.world.client.setJointMotorControlArray(
            self.body,
            self.arm,
            p.POSITION_CONTROL,
            targetPositions=list(q),
            targetVelocities=list(dq),
            forces=self._forces,
            positionGains=self._position_gains,
            velocityGains=self._velocity_gains,
        )

    def grip(self, width_m: float) -> None:
        """Drive the fingers towards an opening width at the hand's speed and force (position control)."""
        g = self.cfg.gripper
        self.pressing = False
        target = float(np.clip(width_m, 0.0, g.max_width_m)) / 2
        for f in self.fingers:
            self.world.client.setJointMotorControl2(
                self.body, f, p.POSITION_CONTROL, targetPosition=target, force=g.force_n, maxVelocity=g.speed_mps / 2
            )

    def squeeze(self) -> None:
        """Hold the fingers closed with the grasp force itself, as the Franka Hand's force-controlled grasp does
        once its fingers meet the part: the position motors give way (a velocity-constraint motor at 50 solver
        iterations delivers about half its rated force on a pile), the commanded force goes on every step."""
        c = self.world.client
        c.setJointMotorControlArray(
            self.body, self.fingers, p.VELOCITY_CONTROL, targetVelocities=[0.0] * len(self.fingers),
            forces=[0.0] * len(self.fingers),
        )  # fmt: skip
        self.pressing = True

    def _note_velocity(self) -> None:
        # The joints' velocities before every step, for the force estimate's acceleration: the estimate is read
        # only during attempts, and its first step after a pause (or a reset, in the grasp trials) read the arm's
        # own acceleration as a push: 75 N in one step, which stopped guarded descents at once.
        states = self.world.client.getJointStates(self.body, self._movable)
        self._dq_at, self._dq_prev = self.world.steps, np.array([s[1] for s in states])

    def _press(self) -> None:
        # Bullet clears joint forces after every step: the squeeze is applied anew before each one.
        if self.pressing:
            self.world.client.setJointMotorControlArray(self.body, self.fingers, p.TORQUE_CONTROL, forces=self._squeeze)

    def gripper_width(self) -> float:
        return float(sum(s[0] for s in self.world.client.getJointStates(self.body, self.fingers)))

    def link_pose(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        """World position and xyzw quaternion of a link frame."""
        if link == -1:
            # pybullet reports the base's inertial frame; undo the URDF's inertial offset.
            c = self.world.client
            com_pos, com_orn = c.getBasePositionAndOrientation(self.body)
            local_pos, local_orn = c.getDynamicsInfo(self.body, -1)[3:5]
            inv_pos, inv_orn = c.invertTransform(local_pos, local_orn)
            pos, orn = c.multiplyTransforms(com_pos, com_orn, inv_pos, inv_orn)
        else:
            st = self.world.client.getLinkState(self.body, link, computeForwardKinematics=True)
            pos, orn = st[4], st[5]
        return np.asarray(pos), np.asarray(orn)

    def tcp_pose(self):
        return self.link_pose(self.tcp_link)

    def camera_pose(self):
        return self.link_pose(self.camera_link)

    def camera_speed(self) -> float:
        """Linear speed of the camera's optical centre, m/s."""
        st = self.world.client.getLinkState(
            self.body, self.camera_link, computeLinkVelocity=True, computeForwardKinematics=True
        )
        return float(np.linalg.norm(st[6]))

    def base_pose(self):
        return self.link_pose(-1)

    def fingers_touching(self, body: int) -> bool:
        """Both fingers are in contact with the body."""
        return all(self.finger_contacts(i, body) for i in range(len(self.fingers)))

    def finger_contacts(self, side: int, body: int | None = None) -> list:
        """Contact points of one finger (its link and its pad's), with `body` or with anything."""
        c, out = self.world.client, []
        for link in dict.fromkeys((self.fingers[side], self.pads[side])):
            if body is None:
                out += c.getContactPoints(bodyA=self.body, linkIndexA=link)
            else:
                out += c.getContactPoints(self.body, body, linkIndexA=link)
        return out

    def external_force(self) -> np.ndarray:
        """The external force on the hand at the TCP (N, world frame) as the Panda estimates it from its joint
        torque sensors: the torque the motors apply less the model's (inverse dynamics at the sensed state and
        the acceleration over the last step), through the TCP's Jacobian (force and moment, least squares). It
        reads under 1 N in free motion and about 2 N as the fingers close on a part (a squeeze is internal to
        the hand); the sum of contact normals read 30 N on a held part whose pad contacts tilt. The real estimate
        carries a pose-dependent bias of 1-2 N (robot.force_bias_n), added here. Once per step."""
        steps = self.world.steps
        if self._force_at == steps:
            return self._force
        c = self.world.client
        states = c.getJointStates(self.body, self._movable)
        q, dq = [s[0] for s in states], np.array([s[1] for s in states])
        fresh = self._dq_at == steps - 1  # the velocities before this step (none before the first)
        ddq = (dq - self._dq_prev) / self.world.dt if fresh else np.zeros_like(dq)
        model = np.array(c.calculateInverseDynamics(self.body, q, dq.tolist(), ddq.tolist()))
        applied = np.array([s[3] for s in states])
        lin, ang = c.calculateJacobian(self.body, self.tcp_link, [0.0, 0.0, 0.0], q, dq.tolist(), [0.0] * len(q))
        J = np.vstack([np.asarray(lin), np.asarray(ang)])[:, self._arm_dof]
        wrench = np.linalg.lstsq(J.T, (model - applied)[self._arm_dof], rcond=None)[0]
        bias = self.cfg.force_bias_n * np.sin(np.asarray(q)[self._arm_dof][[1, 3, 5]] + BIAS_PHASES)
        self._force = snap(wrench[:3] + bias)  # a kernel's last bit must not decide when the arm stops
        self._force_at = steps
        return self._force

    def touching(self, body: int) -> bool:
        return len(self.world.client.getContactPoints(self.body, body)) > 0

"""The work cell as built: world, totes, arm, its kinematic chain and the pile, and what the cell may sense
of it (the wrist camera, the arm's joints, the gripper width) and solve on it (IK). What is really where is
the referee's to say (cell/referee/).

Three random streams, so that a change in planning does not change the pile: the pile's, planning's (IK
restarts) and the camera's (depth noise).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from binpick.core.errors import BinpickError
from binpick.core.geometry import Frame, pose_matrix, top_down_camera
from binpick.planning.kinematics import Chain, solve_ik
from binpick.sim import camera
from binpick.sim.depth_sensor import calibration_error
from binpick.sim.robot import Panda
from binpick.sim.scene import SceneObject, build_pile
from binpick.sim.world import World

PILE_ABOVE_RIM_M = 0.10  # a delivered object may rest on the destination pile above the rim
HELD_MIN_WIDTH_M = 0.002
WALL_NEAR_M = 0.03  # a part whose bounding box comes this close to a wall lies at the wall
FLAT_M = 0.01
FLAT_REASON = (
    "flat: under 1 cm tall, lying flat; a top-down parallel gripper pinches it only where its fingertips reach "
    "the floor on both sides of it"
)
LAYOUT_CORNER_FRAC = 0.85  # tote corners the arm must reach top-down, as a share of the half sizes
LAYOUT_SOURCE_HEIGHT_M = 0.03
TOTE_RGBA = {"source": (0.2, 0.35, 0.6, 1.0), "destination": (0.25, 0.55, 0.3, 1.0)}


@dataclass
class Pose:
    position: np.ndarray
    quaternion: np.ndarray  # xyzw


@dataclass
class ObjectInfo:
    body: int
    name: str
    extents_m: np.ndarray
    mesh: object | None
    rgba: tuple[float, float, float, float]


@dataclass
class SceneInfo:
    """What an observer needs to draw the cell: tote boxes, the robot's description and the objects."""

    totes: dict[str, tuple]  # name: (floor centre, ToteShape, rgba)
    urdf_path: object
    links: dict[str, int]  # robot link name: pybullet link index
    objects: list[ObjectInfo]
    hand: object = None  # the hand's geometry (binpick.description.hand.HandGeometry), for drawing grasps


def top_down_tcp(position, opening_xy=(1.0, 0.0)) -> np.ndarray:
    """A TCP pose approaching straight down, fingers opening along a horizontal direction."""
    y = np.array([opening_xy[0], opening_xy[1], 0.0])
    y /= np.linalg.norm(y)
    z = np.array([0.0, 0.0, -1.0])
    T = np.eye(4)
    T[:3, :3] = np.stack([np.cross(y, z), y, z], axis=1)
    T[:3, 3] = position
    return T


class Workcell:
    def __init__(self, cfg, gui: bool = False, commission: bool = False):
        self.cfg = cfg
        scene_rng, self.rng, self.camera_rng, calibration_rng = (np.random.default_rng([cfg.seed, k]) for k in range(4))
        self.camera_error = calibration_error(cfg.camera.sensor, calibration_rng)
        self.world = World(cfg.physics, gui=gui)
        self.render_wall_s = 0.0  # wall time spent rendering, for the report's timing
        self.source = self.world.add_tote(cfg.source, rgba=TOTE_RGBA["source"])
        self.destination = self.world.add_tote(cfg.destination, rgba=TOTE_RGBA["destination"])
        self.robot = Panda(self.world, cfg.robot)
        self.chain = Chain.from_urdf(self.robot.urdf, cfg.robot.tcp_link, cfg.robot.arm_joints)
        self.base_from_world = np.linalg.inv(pose_matrix(*self.robot.base_pose()))
        self.home_q = np.asarray(cfg.robot.home_q, dtype=float)
        self.cam_in_tcp = self.camera_in_tcp()
        observe = self.observe_pose()
        self.observe_rotation = observe[:3, :3]
        self.q_observe = self.ik(observe, self.home_q)
        if self.q_observe is None:
            raise BinpickError(
                "the robot cannot reach the observation pose above the source tote; "
                "lower motion.observe_height_m or move the tote"
            )
        self.check_layout()
        self.empty_frames = self.commission() if commission else []  # only a cell that tells empty by them
        self.objects: list[SceneObject] = build_pile(self.world, self.source, cfg.scene, scene_rng)
        # The pile forms at the fine count, as every scene did before issue 34 (the datasets' and trials' too);
        # from here on, the count follows the arm's contacts.
        self.world.refine_while_touching(self.robot.body)

    # ---- poses ---------------------------------------------------------------------------------
    def camera_in_tcp(self) -> np.ndarray:
        """The wrist camera's optical frame in the TCP frame (fixed by the URDF)."""
        tcp = pose_matrix(*self.robot.tcp_pose())
        cam = pose_matrix(*self.robot.camera_pose())
        return np.linalg.inv(tcp) @ cam

    def camera_height_above_tcp(self) -> float:
        """How far behind the TCP, along the approach, the camera sits: a look above this plus the
        pre-grasp stand-off would come after the pre-grasp."""
        return float(-self.cam_in_tcp[2, 3])

    def observe_pose(self) -> np.ndarray:
        """TCP pose that puts the wrist camera above the source tote's centre, looking down."""
        T_cam = top_down_camera(self.source.center, self.cfg.motion.observe_height_m)
        return T_cam @ np.linalg.inv(self.cam_in_tcp)

    def tcp_for_camera(self, T_cam: np.ndarray) -> np.ndarray:
        return T_cam @ np.linalg.inv(self.cam_in_tcp)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """The TCP pose (world) at joint positions q: ik's inverse."""
        return np.linalg.inv(self.base_from_world) @ self.chain.fk(q)

    def ik(self, T_world: np.ndarray, seed: np.ndarray) -> np.ndarray | None:
        m = self.cfg.motion
        return solve_ik(
            self.chain,
            self.base_from_world @ T_world,
            seed,
            self.rng,
            rest_q=self.home_q,
            pos_tol=m.ik_position_tol_m,
            rot_tol=m.ik_orientation_tol_rad,
        )

    def check_layout(self) -> None:
        """Refuse layouts whose tote corners the arm cannot reach top-down."""
        totes = (
            ("source", self.source, LAYOUT_SOURCE_HEIGHT_M),
            ("destination", self.destination, self.cfg.motion.release_height_m),
        )
        for name, tote, h in totes:
            for sx in (-1, 1):
                for sy in (-1, 1):
                    corner = tote.center + np.array([sx, sy, 0]) * np.append(tote.half_inner * LAYOUT_CORNER_FRAC, 0)
                    if self.ik(top_down_tcp(corner + [0, 0, h]), self.q_observe) is None:
                        raise BinpickError(
                            f"the robot cannot reach the {name} tote's corner at {np.round(corner, 3).tolist()}; "
                            "move the tote closer to the robot base"
                        )

    def commission(self, frames: int = 3) -> list:
        """Frames of the empty source tote from the observation pose, taken before the pile is tipped in, as a
        cell is commissioned: what empty looks like through the cell's own camera, calibration error and all.
        Its own noise stream: the episode's camera noise is drawn as before."""
        rng = np.random.default_rng([self.cfg.seed, 4])
        self.reset_arm(self.q_observe)
        try:
            return [self.render(rng=rng, time_s=-k * self.cfg.camera.frame_latency_s) for k in range(frames, 0, -1)]
        finally:
            self.reset_arm(self.home_q)

    def roi(self) -> tuple[np.ndarray, np.ndarray]:
        """The source tote's interior box, world frame."""
        lo = self.source.center - np.append(self.source.half_inner, 0)
        hi = self.source.center + np.append(self.source.half_inner, self.cfg.source.inner_size_m[2])
        return lo, hi

    # ---- sensing -------------------------------------------------------------------------------
    def camera_pose(self) -> np.ndarray:
        return pose_matrix(*self.robot.camera_pose())

    def render(self, T_cam=None, rng=None, time_s: float = 0.0, light: dict | None = None) -> Frame:
        """One frame from T_cam (default: where the wrist camera is), noise drawn from rng if given."""
        t0 = time.perf_counter()
        # The cell's own camera sits where its hand-eye calibration says, give or take the calibration's error;
        # a pose given (datasets, benchmarks) is exact.
        error = self.camera_error if T_cam is None else None
        T_cam = self.camera_pose() if T_cam is None else T_cam
        frame = camera.render(self.world.client, self.cfg.camera, T_cam, rng, time_s, light=light, error=error)
        self.render_wall_s += time.perf_counter() - t0
        return frame

    def recolour(self, rng: np.random.Generator) -> None:
        """New colours for the objects and totes: dataset generation only."""
        c = self.world.client
        for o in self.objects:
            c.changeVisualShape(o.body, -1, rgbaColor=[*rng.uniform(0.1, 0.95, 3), 1.0])
        for tote in (self.source, self.destination):
            rgba = [*rng.uniform(0.1, 0.8, 3), 1.0]
            for body in tote.bodies:
                self.world.colour(body, rgba)

    def reset_arm(self, q, width_m: float | None = None) -> None:
        """Put the arm at q with no motion: dataset generation and benchmarks only, never in a run."""
        self.robot.reset_state(q, self.cfg.robot.gripper.max_width_m if width_m is None else width_m)

    def close(self) -> None:
        self.world.close()

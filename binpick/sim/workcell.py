"""The work cell as built: world, totes, arm, its kinematic chain and the pile, with the questions the
pick cycle, the dataset generator and the benchmarks ask of it. Nothing outside `sim/` calls pybullet.

Three random streams, so that a change in planning does not change the pile: the pile's, planning's (IK
restarts) and the camera's (depth noise).
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass

import numpy as np

from binpick.config import Config
from binpick.core.errors import BinpickError
from binpick.core.geometry import Frame, pose_matrix, top_down_camera
from binpick.planning.kinematics import Chain, solve_ik
from binpick.sim import camera
from binpick.sim.robot import Panda
from binpick.sim.scene import SceneObject, build_pile
from binpick.sim.world import SOURCE_SLACK_M, World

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
    hand: object = None  # the hand's geometry (binpick.spec.hand.HandGeometry), for drawing grasps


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
    def __init__(self, cfg: Config, gui: bool = False):
        self.cfg = cfg
        scene_rng, self.rng, self.camera_rng = (np.random.default_rng([cfg.seed, k]) for k in range(3))
        self.world = World(cfg.physics, gui=gui)
        self.render_wall_s = 0.0  # wall time spent rendering, for the report's timing
        self.source = self.world.add_tote(cfg.source, rgba=TOTE_RGBA["source"])
        self.destination = self.world.add_tote(cfg.destination, rgba=TOTE_RGBA["destination"])
        self.robot = Panda(self.world, cfg.robot)
        self.chain = Chain.from_urdf(cfg.robot.urdf_path, cfg.robot.tcp_link, cfg.robot.arm_joints)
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
        self.objects: list[SceneObject] = build_pile(
            self.world, self.source, cfg.scene, scene_rng, clear_of=(self.robot.body,)
        )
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
        T_cam = self.camera_pose() if T_cam is None else T_cam
        frame = camera.render(self.world.client, self.cfg.camera, T_cam, rng, time_s, light=light)
        self.render_wall_s += time.perf_counter() - t0
        return frame

    def recolour(self, rng: np.random.Generator) -> None:
        """New colours for the objects and totes: dataset generation only."""
        c = self.world.client
        for o in self.objects:
            c.changeVisualShape(o.body, -1, rgbaColor=[*rng.uniform(0.1, 0.95, 3), 1.0])
        for tote in (self.source, self.destination):
            self.world.colour(tote.body, [*rng.uniform(0.1, 0.8, 3), 1.0])

    def reset_arm(self, q, width_m: float | None = None) -> None:
        """Put the arm at q with no motion: dataset generation and benchmarks only, never in a run."""
        self.robot.reset_state(q, self.cfg.robot.gripper.max_width_m if width_m is None else width_m)

    # ---- judging (ground truth: for outcomes and bookkeeping, never for the cell's decisions) ----------
    def in_source(self) -> list[SceneObject]:
        return [o for o in self.objects if self.source.contains(self.world.body_position(o.body), SOURCE_SLACK_M)]

    def delivered(self, body: int) -> bool:
        return self.destination.contains(self.world.body_position(body), above_rim_m=PILE_ABOVE_RIM_M)

    def where_left(self) -> list[dict]:
        """Each object still in the source: where it lies, how close it comes to the walls (its bounding
        box's gap to the foot of the nearest wall along x and along y) and to a corner insert, and whether it
        lies flat, for the review of why it was left."""
        shape = self.source.shape
        floor = np.asarray(shape.floor)
        out = []
        for o in sorted(self.in_source(), key=lambda o: o.name):
            lo, hi = self._bounds(o)
            rel_lo, rel_hi = lo - self.source.center, hi - self.source.center
            gaps = np.minimum(floor - rel_hi[:2], rel_lo[:2] + floor)
            near = int(np.count_nonzero(gaps < WALL_NEAR_M))
            if shape.corner_m > 0 and float(np.sum(gaps)) < shape.corner_m + WALL_NEAR_M:
                near = 2  # against a corner insert
            entry = {
                "name": o.name,
                "position_m": [round(float(x), 3) for x in self.world.body_position(o.body) - self.source.center],
                "wall_gaps_m": [round(float(max(g, 0.0)), 3) for g in gaps],
                "top_m": round(float(rel_hi[2]), 3),
                "place": ("open", "wall", "corner")[near],
            }
            if rel_hi[2] < FLAT_M:
                entry["reach"] = FLAT_REASON
            out.append(entry)
        return out

    def _bounds(self, o: SceneObject) -> tuple[np.ndarray, np.ndarray]:
        """The world box around an object's mesh where it lies now. Bullet's own box for a body of several
        convex parts can stand 4 cm proud of the part."""
        if o.mesh is None:
            lo, hi = self.world.client.getAABB(o.body)
            return np.asarray(lo), np.asarray(hi)
        pos, orn = self.world.client.getBasePositionAndOrientation(o.body)
        R = np.reshape(self.world.client.getMatrixFromQuaternion(orn), (3, 3))
        v = np.asarray(o.mesh.vertices) @ R.T + pos
        return v.min(axis=0), v.max(axis=0)

    def where(self, body: int) -> str:
        """Where an object lies: in the source tote, in the destination tote, or dropped outside both."""
        pos = self.world.body_position(body)
        if self.destination.contains(pos, margin_m=SOURCE_SLACK_M, above_rim_m=PILE_ABOVE_RIM_M):
            return "destination"
        if self.source.contains(pos, margin_m=SOURCE_SLACK_M):
            return "source"
        return "dropped"

    def accounting(self) -> dict[str, int]:
        """Where every spawned object is: source tote, destination tote, or dropped outside both."""
        counts = Counter(self.where(o.body) for o in self.objects)
        return {k: counts.get(k, 0) for k in ("source", "destination", "dropped")}

    def object_at(self, point) -> SceneObject | None:
        """The object whose surface is nearest a point, within 3 cm."""
        best, best_d = None, 0.03
        for o in self.objects:
            d = self.world.distance_to(o.body, point, best_d)
            if d < best_d:
                best, best_d = o, d
        return best

    def held_object(self) -> SceneObject | None:
        if self.robot.gripper_width() < HELD_MIN_WIDTH_M:
            return None
        for o in self.objects:
            if self.robot.fingers_touching(o.body):
                return o
        return None

    def arm_hits_tote(self) -> bool:
        return self.robot.touching(self.source.body) or self.robot.touching(self.destination.body)

    def body_position(self, body: int) -> np.ndarray:
        return self.world.body_position(body)

    # ---- for observers ---------------------------------------------------------------------------
    def describe(self) -> SceneInfo:
        c = self.world.client
        objects = [
            ObjectInfo(o.body, o.name, o.extents_m, o.mesh, tuple(c.getVisualShapeData(o.body)[0][7]))
            for o in self.objects
        ]
        totes = {"source": self.source, "destination": self.destination}
        totes = {name: (t.center, t.shape, TOTE_RGBA[name]) for name, t in totes.items()}
        from binpick.spec.hand import HandGeometry

        hand = HandGeometry.of(self.cfg.robot.gripper)
        return SceneInfo(totes, self.cfg.robot.urdf_path, dict(self.robot.links), objects, hand)

    def poses(self, links: list[int]) -> tuple[dict[int, Pose], dict[int, Pose]]:
        """World poses of the given robot links and of every object."""
        link_poses = {i: Pose(*self.robot.link_pose(i)) for i in links}
        object_poses = {o.body: Pose(*self.world.body_pose(o.body)) for o in self.objects}
        return link_poses, object_poses

    def close(self) -> None:
        self.world.close()

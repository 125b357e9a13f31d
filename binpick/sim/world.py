"""The pybullet world: client, physics settings, ground and totes. Knows nothing of learning or planning."""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pybullet as p
from pybullet_utils.bullet_client import BulletClient

from binpick.core.quiet import quiet_stdout
from binpick.description.hardware import PhysicsConfig, ToteConfig
from binpick.description.materials import material
from binpick.description.tote import ToteShape

REST_SPEED_MPS = 0.005
REST_SPIN_RADPS = 0.05
SHAPES_PER_ARRAY = 16
NEAR_TOTE_M = 0.03  # the forensics: a part this close outside a tote's walls lies against or on them


@dataclass
class Tote:
    body: int
    cfg: ToteConfig
    more: tuple[int, ...] = ()  # physics.rigid_totes: the static bodies that hold its boxes past the first 16

    @property
    def bodies(self) -> tuple[int, ...]:
        return (self.body, *self.more)

    @property
    def center(self) -> np.ndarray:
        return np.asarray(self.cfg.center_m, dtype=float)

    @property
    def shape(self) -> ToteShape:
        return ToteShape.of(self.cfg)

    @property
    def half_inner(self) -> np.ndarray:
        """Half the opening at the rim."""
        return np.asarray(self.cfg.inner_size_m[:2], dtype=float) / 2

    @cached_property
    def _walls(self) -> tuple[float, float, float, float, float, float, float]:
        (cx, cy, cz), h = self.cfg.center_m, self.cfg.inner_size_m[2]
        shape = self.shape
        return cx, cy, cz, shape.floor[0], shape.floor[1], shape.lean, h

    def contains(self, position, above_rim_m: float = 0.0, margin_m: float = 0.0) -> bool:
        """True when a point lies inside the tote: between its walls at the point's height (the walls lean out
        from the floor), above the floor and at most `above_rim_m` over the rim (e.g. a part resting on a pile
        that tops it). `margin_m` widens the walls, for the forensics' "near a tote" only: what counts as in a
        tote has no margin."""
        # Plain floats: the judges ask this of every part many times a second, and numpy's call overhead on
        # three numbers was 2 % of an episode. The same IEEE operations, so the same answers.
        cx, cy, cz, fx, fy, lean, h = self._walls
        x, y, z = (float(v) for v in position)
        up = min(max(z - cz, 0.0), h) * lean + margin_m
        inside_xy = abs(x - cx) <= fx + up and abs(y - cy) <= fy + up
        return inside_xy and -0.02 <= z - cz <= h + above_rim_m


class _Client(BulletClient):
    """BulletClient builds a new partial on every attribute lookup; a cell makes hundreds of thousands of
    calls, so keep each one after the first."""

    # A SIGTERM during the connect leaves the object without these, and BulletClient.__del__ reads them.
    _client = -1
    _pid = None

    def __getattr__(self, name):
        attribute = super().__getattr__(name)
        if name != "disconnect":
            self.__dict__[name] = attribute
        return attribute


class World:
    """One pybullet client. Several can live side by side in one process."""

    def __init__(self, physics: PhysicsConfig, gui: bool = False):
        self.physics = physics
        with quiet_stdout():
            self.client = _Client(connection_mode=p.GUI if gui else p.DIRECT)
        c = self.client
        c.setGravity(0, 0, physics.gravity_mps2)
        c.setPhysicsEngineParameter(
            fixedTimeStep=physics.timestep_s,
            numSolverIterations=physics.solver_iterations,
            deterministicOverlappingPairs=1,
        )
        if gui:
            c.configureDebugVisualizer(p.COV_ENABLE_GUI, 0)
        self.steps = 0
        self.physics_wall_s = 0.0  # wall time inside stepSimulation, for the report's timing
        self.before_step: list = []  # called before every physics step (forces Bullet clears after each)
        self._probe = None
        self._rest: dict[int, int] = {}
        self._rest_every = max(1, round(physics.rest_check_s / physics.timestep_s))  # 24 at 0.1 s and 240 Hz
        self._toucher: int | None = None  # the body whose contacts decide the solver iterations
        self._touching = True  # the fine count until refine_while_touching's rule first runs
        self._fixed: dict[int, bool] = {}  # body: whether it has no mass (a tote, the floor)
        ground = c.createCollisionShape(p.GEOM_PLANE)
        ground_visual = c.createVisualShape(p.GEOM_BOX, halfExtents=[3, 3, 0.001], rgbaColor=[0.55, 0.55, 0.52, 1])
        # The floor sits below the totes' bases so the two never z-fight in renders.
        self.ground = c.createMultiBody(0, ground, ground_visual, basePosition=[0, 0, -0.03])
        floor = material("concrete")
        c.changeDynamics(self.ground, -1, lateralFriction=floor.friction, restitution=floor.restitution)
        self._sleep_fixed(self.ground)

    @property
    def dt(self) -> float:
        return self.physics.timestep_s

    @property
    def sim_time_s(self) -> float:
        return self.steps * self.physics.timestep_s

    def step(self, n: int = 1) -> None:
        step, clock = self.client.stepSimulation, time.perf_counter
        for _ in range(n):
            for hook in self.before_step:
                hook()
            if self._toucher is not None:
                self._refine_on_touch()
            t0 = clock()
            step()
            self.physics_wall_s += clock() - t0
            self.steps += 1
            if self._rest and self.steps % self._rest_every == 0:
                self._sleep_resting()

    def _iterations(self, touching: bool) -> int:
        free, press = self.physics.free_solver_iterations, self.physics.press_solver_iterations
        fine = self.physics.solver_iterations if press is None else press
        return fine if touching or free is None else free

    def refine_while_touching(self, body: int) -> None:
        """Solve with physics.solver_iterations while this body (the arm) presses on something, and with
        physics.free_solver_iterations otherwise. It presses where it touches a fixed body (a tote, the floor) or
        a part that touches anything besides the arm: a part squeezed against the floor at 50 iterations sank into
        it. A part held clear in the fingers, a pile at rest or settling with nothing pressing on it, and the arm
        in free space do not need the fine count, and the solver's cost grows with it."""
        self._toucher = body
        if self.physics.solver_residual is not None:
            self.client.setPhysicsEngineParameter(solverResidualThreshold=self.physics.solver_residual)

    def _refine_on_touch(self) -> None:
        # The contacts of the last step decide this one: a first press is solved coarsely for one step.
        touched = {cp[2] for cp in self.client.getContactPoints(bodyA=self._toucher)}
        pressing = any(self._pressed(body) for body in sorted(touched))
        if pressing != self._touching:
            self._touching = pressing
            self.client.setPhysicsEngineParameter(numSolverIterations=self._iterations(pressing))

    def _pressed(self, body: int) -> bool:
        """The arm touching this body presses on something: it is fixed, or it touches more than the arm."""
        if body not in self._fixed:
            self._fixed[body] = self.client.getDynamicsInfo(body, -1)[0] == 0.0
        return self._fixed[body] or any(cp[2] != self._toucher for cp in self.client.getContactPoints(bodyA=body))

    def _sleep_fixed(self, body: int) -> None:
        """physics.fixed_sleep: a fixed body sleeps, as Bullet's static rigid bodies always do. pybullet leaves a
        fixed multibody awake, and Bullet skips a pair's contacts only where both bodies sleep, so every part
        asleep on a tote's floor had its contacts with the tote computed again at every step (on seed 300's
        settled pile, everything at rest: 120 compound pairs a step, 0.35 ms a step against 0.11 ms with the totes
        asleep). A part that moves is awake, and its contacts with the tote are computed as before."""
        if not self.physics.fixed_sleep:
            return
        for link in range(-1, self.client.getNumJoints(body)):
            self.client.changeDynamics(body, link, activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING)
            self.client.changeDynamics(body, link, activationState=p.ACTIVATION_STATE_SLEEP)

    def track_rest(self, body: int) -> None:
        """Put this body to sleep whenever it has rested for two checks in a row (see _sleep_resting)."""
        if self.physics.sleeping:
            self._rest[body] = 0

    def _sleep_resting(self) -> None:
        """Bullet puts a body to sleep after 2 s below its speed thresholds. A cell spends most of its time
        beside piles at rest, so binpick applies the same test after 0.1-0.2 s. Bullet wakes a whole island
        while any of its bodies moves, and any body the moment something touches it, so nothing that moves
        moves differently; resting piles just stop costing contact and solver time."""
        velocity = self.client.getBaseVelocity
        held = self._held()
        for body, checks in self._rest.items():
            if body in held:
                self._rest[body] = 0
                continue
            (vx, vy, vz), (wx, wy, wz) = velocity(body)
            # Plain float arithmetic: the same on every CPU, where a BLAS dot may round by its SIMD kernel.
            if vx * vx + vy * vy + vz * vz > REST_SPEED_MPS**2 or wx * wx + wy * wy + wz * wz > REST_SPIN_RADPS**2:
                self._rest[body] = 0
                continue
            self._rest[body] = checks + 1
            if checks + 1 >= 2:
                self.client.changeDynamics(body, -1, activationState=p.ACTIVATION_STATE_SLEEP)

    def _held(self) -> set[int]:
        """The tracked bodies the arm touches, and those touching them in turn: Bullet keeps an island awake while
        any body in it moves, and the arm is always driven, so none of these is still in Bullet's sense however
        slowly it moves. Put to sleep one by one, a part squeezed in the close or held in the lift stopped being
        simulated while the fingers worked on it (seed 400: 52 times in one episode, issue 49)."""
        if self._toucher is None:
            return set()
        contacts, held = self.client.getContactPoints, set()
        todo = [self._toucher]
        while todo:
            for cp in contacts(bodyA=todo.pop()):
                if cp[2] in self._rest and cp[2] not in held:
                    held.add(cp[2])
                    todo.append(cp[2])
        return held

    def add_tote(self, cfg: ToteConfig, rgba=(0.2, 0.35, 0.6, 1.0)) -> Tote:
        """A tote built from boxes (description/tote.py): exact, convex, and cheap to collide with. A shape array
        holds at most 16 boxes (pybullet drops the rest, and overruns past 16 colours), so a tote of more is a
        base and fixed links of up to 16 each."""
        c = self.client
        pieces = ToteShape.of(cfg).pieces()
        groups = [pieces[k : k + SHAPES_PER_ARRAY] for k in range(0, len(pieces), SHAPES_PER_ARRAY)]
        cols, viss = [], []
        for group in groups:
            n = len(group)
            cols.append(c.createCollisionShapeArray(
                [p.GEOM_BOX] * n,
                halfExtents=[list(b.half_extents) for b in group],
                collisionFramePositions=[list(b.centre) for b in group],
                collisionFrameOrientations=[list(b.quaternion) for b in group],
            ))  # fmt: skip
            viss.append(c.createVisualShapeArray(
                [p.GEOM_BOX] * n,
                halfExtents=[list(b.looks[0] if b.looks else b.half_extents) for b in group],
                visualFramePositions=[list(b.looks[1] if b.looks else b.centre) for b in group],
                visualFrameOrientations=[list(b.quaternion) for b in group],
            ))  # fmt: skip
        if self.physics.rigid_totes:
            return self._rigid_tote(cfg, cols, viss, rgba)
        k = len(groups) - 1
        links = {}
        if k:
            links = dict(
                linkMasses=[0.0] * k, linkCollisionShapeIndices=cols[1:], linkVisualShapeIndices=viss[1:],
                linkPositions=[[0.0, 0.0, 0.0]] * k, linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * k,
                linkInertialFramePositions=[[0.0, 0.0, 0.0]] * k,
                linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * k,
                linkParentIndices=[0] * k, linkJointTypes=[p.JOINT_FIXED] * k, linkJointAxis=[[0.0, 0.0, 1.0]] * k,
            )  # fmt: skip
        body = c.createMultiBody(0, cols[0], viss[0], basePosition=cfg.center_m, **links)
        self.colour(body, rgba)
        pp = material("polypropylene")  # a moulded tote
        for link in range(-1, k):
            c.changeDynamics(body, link, lateralFriction=pp.friction, restitution=pp.restitution)
        self._sleep_fixed(body)
        return Tote(body, cfg)

    def _rigid_tote(self, cfg: ToteConfig, cols: list[int], viss: list[int], rgba) -> Tote:
        """The same boxes as static rigid bodies, one per shape array: Bullet solves a part's contact with a
        static rigid body as a plain row, not through a fixed multibody's links."""
        c, pp = self.client, material("polypropylene")
        bodies = []
        for col, vis in zip(cols, viss):
            body = c.createMultiBody(0, col, vis, basePosition=cfg.center_m, useMaximalCoordinates=True)
            c.changeDynamics(body, -1, lateralFriction=pp.friction, restitution=pp.restitution)
            self.colour(body, rgba)
            self._sleep_fixed(body)
            bodies.append(body)
        return Tote(bodies[0], cfg, tuple(bodies[1:]))

    def colour(self, body: int, rgba) -> None:
        """One colour on a body's base and every link (a tote of more than 16 boxes has links)."""
        for link in range(-1, self.client.getNumJoints(body)):
            self.client.changeVisualShape(body, link, rgbaColor=list(rgba))

    def body_position(self, body: int) -> np.ndarray:
        return np.asarray(self.client.getBasePositionAndOrientation(body)[0])

    def body_pose(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        pos, orn = self.client.getBasePositionAndOrientation(body)
        return np.asarray(pos), np.asarray(orn)

    def body_speed(self, body: int) -> float:
        lin, ang = self.client.getBaseVelocity(body)
        return float(np.linalg.norm(lin) + 0.05 * np.linalg.norm(ang))

    def distance_to(self, body: int, point, within_m: float) -> float:
        """Distance from a point to a body's surface, or inf when farther than `within_m`."""
        if self._probe is None:
            self._probe = self.client.createCollisionShape(p.GEOM_SPHERE, radius=0.001)
        hits = self.client.getClosestPoints(
            bodyA=body, bodyB=-1, distance=within_m, collisionShapeB=self._probe, collisionShapePositionB=list(point)
        )
        return min((h[8] for h in hits), default=float("inf"))

    def remove(self, body: int) -> None:
        self._rest.pop(body, None)
        self.client.removeBody(body)

    def close(self) -> None:
        try:
            self.client.disconnect()
        except p.error:
            pass

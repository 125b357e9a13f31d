"""`binpick/BinPick-v0`: the cell as a Gymnasium environment, one physically executed pick per step.

    env = gymnasium.make("binpick/BinPick-v0", objects=10)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(action)

Observation (the wrist camera at the observation pose, and what a cell knows by design):
  rgb (H, W, 3) uint8; depth (H, W) float32 metres along the optical axis; intrinsics [fx, fy, cx, cy];
  cam_to_world (4, 4), optical frame x right, y down, z forward; tote_min, tote_max: the source tote's interior
  box, world frame.
Action (a grasp, world frame, as binpick.Grasp): [x, y, z, rx, ry, rz, width]: the TCP position where the
  fingers close, the hand's rotation as a rotation vector (its matrix's columns: across the fingers, opening
  direction, approach direction), and the opening width in metres. `BinPickEnv.action(grasp)` converts a Grasp.
Reward: 1 for an object delivered to the destination tote, else 0. `info`: outcome, reason, detail, cycle_s
  (this pick's cell time), mpph, successes, attempts and clearance so far. The agent's own compute is not on
  the cell clock; a policy that should be charged for it runs through `binpick run --proposer`.
Terminated when the source tote is empty; truncated after `max_steps` picks or at the cell's time budget.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from scipy.spatial.transform import Rotation

from binpick.cell import Cell
from binpick.config import load_config
from binpick.observe.metrics import PickEvent
from binpick.perception import Grasp

REACH_MARGIN_M = 0.05  # actions may aim this far outside the tote's interior box
WORLD_M = 10.0  # bounds on poses in the observation: the cell is a few metres across


def _no_proposer(request):  # the agent proposes; the cell only executes
    return []


class BinPickEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(
        self,
        objects: int = 10,
        config: str | None = None,
        overrides: list[str] | tuple[str, ...] = (),
        max_steps: int | None = None,
        render_mode: str | None = None,
    ):
        # No recovery ladder: what to do when nothing looks graspable is the agent's decision.
        fields = {"scene.objects": objects, "recovery.enabled": False}
        self.base = load_config(config, list(overrides), fields)
        self.max_steps = max_steps if max_steps is not None else 3 * objects + 10
        self.render_mode = render_mode
        cam, src = self.base.camera, self.base.source
        h, w = cam.height_px, cam.width_px
        lo = np.array(src.center_m) - [src.inner_size_m[0] / 2, src.inner_size_m[1] / 2, 0.0]
        hi = np.array(src.center_m) + [src.inner_size_m[0] / 2, src.inner_size_m[1] / 2, src.inner_size_m[2]]
        self._tote = (lo.astype(np.float32), hi.astype(np.float32))
        self.observation_space = spaces.Dict(
            {
                "rgb": spaces.Box(0, 255, (h, w, 3), np.uint8),
                "depth": spaces.Box(0.0, cam.far_m, (h, w), np.float32),
                "intrinsics": spaces.Box(0.0, 10.0 * max(h, w), (4,), np.float32),
                "cam_to_world": spaces.Box(-WORLD_M, WORLD_M, (4, 4), np.float32),
                "tote_min": spaces.Box(-WORLD_M, WORLD_M, (3,), np.float32),
                "tote_max": spaces.Box(-WORLD_M, WORLD_M, (3,), np.float32),
            }
        )
        pi = np.float32(np.pi)
        width = self.base.robot.gripper.max_width_m
        self.action_space = spaces.Box(
            low=np.array([*(lo - REACH_MARGIN_M), -pi, -pi, -pi, 0.0], dtype=np.float32),
            high=np.array([*(hi + REACH_MARGIN_M), pi, pi, pi, width], dtype=np.float32),
            dtype=np.float32,
        )
        self.cell: Cell | None = None
        self._frame = None
        self._steps = 0

    @staticmethod
    def action(grasp: Grasp) -> np.ndarray:
        """A binpick.Grasp as this environment's action."""
        rotvec = Rotation.from_matrix(grasp.rotation).as_rotvec()
        return np.array([*grasp.position, *rotvec, grasp.width_m], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._close_cell()
        scene_seed = int(self.np_random.integers(0, 2**31 - 1))
        cfg = self.base.model_copy(update={"seed": scene_seed})
        self.cell = Cell(cfg, _no_proposer)
        self._frame = self.cell.look()
        self._steps = 0
        return self._observation(), self._info(None)

    def step(self, action):
        if self.cell is None:
            raise RuntimeError("call reset() before step()")
        a = self._checked(action)
        rotation = Rotation.from_rotvec(a[3:6]).as_matrix()
        grasp = Grasp(a[:3].copy(), rotation, float(np.clip(a[6], 0.0, self.base.robot.gripper.max_width_m)), 1.0)
        ev = self.cell.execute(grasp)
        self._frame = self.cell.look()
        self._steps += 1
        progress = self.cell.progress()
        terminated = not progress.remaining
        truncated = not terminated and (
            self._steps >= self.max_steps or progress.cell_time_s >= self.base.episode.time_budget_s
        )
        reward = 1.0 if ev.outcome == "success" else 0.0
        return self._observation(), reward, terminated, truncated, self._info(ev, progress)

    def _checked(self, action) -> np.ndarray:
        """The action as 7 finite numbers inside the action space; anything else raises, as Gymnasium's own
        environments do, rather than becoming a silent zero reward."""
        try:
            a = np.asarray(action, dtype=float).reshape(7)
        except (TypeError, ValueError):
            raise ValueError(f"the action must be 7 numbers (position, rotation vector, width): {action!r}") from None
        if not np.isfinite(a).all():
            raise ValueError(f"the action holds a value that is not finite: {a.tolist()}")
        space = self.action_space
        outside = np.flatnonzero((a < space.low) | (a > space.high))
        if outside.size:
            k = int(outside[0])
            raise ValueError(
                f"action[{k}] = {a[k]:g} is outside the action space [{space.low[k]:g}, {space.high[k]:g}]"
            )
        return a

    def render(self):
        if self.render_mode == "rgb_array" and self._frame is not None:
            return self._frame.rgb.copy()
        return None

    def close(self):
        self._close_cell()

    def _close_cell(self):
        if self.cell is not None:
            self.cell.close()
            self.cell = None

    def _observation(self) -> dict:
        f = self._frame
        i = f.intrinsics
        return {
            "rgb": np.ascontiguousarray(f.rgb, dtype=np.uint8),
            "depth": np.ascontiguousarray(f.depth_m, dtype=np.float32),
            "intrinsics": np.array([i.fx, i.fy, i.cx, i.cy], dtype=np.float32),
            "cam_to_world": np.asarray(f.cam_to_world, dtype=np.float32),
            "tote_min": self._tote[0].copy(),
            "tote_max": self._tote[1].copy(),
        }

    def _info(self, ev: PickEvent | None, progress=None) -> dict:
        p = progress or self.cell.progress()
        info = {
            "steps": p.picks,
            "successes": p.successes,
            "mpph": round(p.mpph, 2),
            "clearance": round(p.clearance, 4),
            "remaining": p.remaining,
        }
        if ev is not None:
            info.update(
                outcome=ev.outcome,
                reason=ev.reason,
                detail=ev.detail,
                cycle_s=round(ev.end_s - ev.start_s, 4),
            )
        return info

"""The wrist camera in pybullet: render RGB and metric depth from a pose."""

from __future__ import annotations

import numpy as np
import pybullet as p

from binpick.core.geometry import Frame, Intrinsics, snap
from binpick.description.hardware import CameraConfig
from binpick.sim.depth_sensor import sense


def intrinsics(cfg: CameraConfig) -> Intrinsics:
    return Intrinsics.symmetric(cfg.width_px, cfg.height_px, cfg.fx_px)


def _gl_matrices(intr: Intrinsics, cam_to_world: np.ndarray, near: float, far: float):
    # OpenGL looks down -z with y up: flip the optical frame's y and z axes.
    gl_to_world = cam_to_world @ np.diag([1.0, -1.0, -1.0, 1.0])
    view = snap(np.linalg.inv(gl_to_world))
    w, h = intr.width, intr.height
    proj = np.array(
        [
            [2 * intr.fx / w, 0, 1 - 2 * (intr.cx + 0.5) / w, 0],
            [0, 2 * intr.fy / h, 2 * (intr.cy + 0.5) / h - 1, 0],
            [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)],
            [0, 0, -1, 0],
        ]
    )
    proj = snap(proj)
    # pybullet takes column-major flat lists.
    return view.T.reshape(-1).tolist(), proj.T.reshape(-1).tolist()


def render(
    client,
    cfg: CameraConfig,
    cam_to_world: np.ndarray,
    rng: np.random.Generator | None = None,
    time_s=0.0,
    light=None,
    error: np.ndarray | None = None,
):
    """Render RGB and metric depth from a camera pose with pybullet's software renderer, as the depth sensor
    delivers them when an rng draws its noise.

    `error`: the camera's true pose in `cam_to_world` (a calibration error); the frame says `cam_to_world`,
    which is where the cell believes the camera was. `light` passes lighting keywords (lightDirection,
    lightColor, lightAmbientCoeff, ...) to the renderer.
    """
    intr = intrinsics(cfg)
    cam_to_world = snap(cam_to_world)  # what the images and the proposers see
    true_pose = cam_to_world if error is None else snap(cam_to_world @ error)
    view, proj = _gl_matrices(intr, true_pose, cfg.near_m, cfg.far_m)
    _, _, rgba, zbuf, _ = client.getCameraImage(
        intr.width,
        intr.height,
        viewMatrix=view,
        projectionMatrix=proj,
        renderer=p.ER_TINY_RENDERER,
        flags=p.ER_NO_SEGMENTATION_MASK,
        **(light or {}),
    )
    rgb = np.reshape(np.asarray(rgba, dtype=np.uint8), (intr.height, intr.width, 4))[..., :3].copy()
    zbuf = np.reshape(np.asarray(zbuf, dtype=np.float64), (intr.height, intr.width))
    n, f = cfg.near_m, cfg.far_m
    depth = (f * n / (f - (f - n) * zbuf)).astype(np.float32)
    return sense(Frame(rgb, depth, intr, cam_to_world.copy(), time_s), cfg, rng)


def body_mask(client, cfg: CameraConfig, cam_to_world: np.ndarray) -> np.ndarray:
    """(H, W) int16: the body each pixel sees (-1 for none). Ground truth, for judging and labels only."""
    intr = intrinsics(cfg)
    view, proj = _gl_matrices(intr, snap(cam_to_world), cfg.near_m, cfg.far_m)
    seg = client.getCameraImage(intr.width, intr.height, viewMatrix=view, projectionMatrix=proj,
                                renderer=p.ER_TINY_RENDERER)[4]  # fmt: skip
    seg = np.reshape(np.asarray(seg, dtype=np.int64), (intr.height, intr.width))
    return np.where(seg >= 0, seg & ((1 << 24) - 1), -1).astype(np.int16)


def expose(frames: list[Frame]) -> Frame:
    """One frame integrated over the shutter from renders taken during it: a moving camera blurs.

    RGB and depth are both averaged (a stereo depth camera matches the blurred images); the pose and
    time are those at mid-exposure, which is what the arm's encoders report for the frame's timestamp.
    """
    mid = frames[len(frames) // 2]
    rgb = np.mean([f.rgb.astype(np.float32) for f in frames], axis=0)
    depth = np.mean([f.depth_m for f in frames], axis=0).astype(np.float32)
    return Frame(np.round(rgb).astype(np.uint8), depth, mid.intrinsics, mid.cam_to_world, mid.time_s)

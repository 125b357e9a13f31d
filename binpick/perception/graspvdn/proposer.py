"""GraspVDN as a grasp proposer: image -> maps -> peaks -> 6-DOF grasps (Eq. 11-16).

The vertical grasping strategy: each peak m' is deprojected with the depth image (Eq. 11-13), the
opening direction u' is deprojected at the same depth, and the approach completes the frame (Eq. 15).
The approach is the camera's optical axis by default: the labels were kept within 0.15 rad of it
(Eq. 1), and a tote's walls leave little room for the tilted rays to the image corners. `approach: ray`
gives Eq. 15 exactly, with the approach along the ray from the camera to m.

Width: with `width: paper` the half opening w is half the maximum opening (as in the paper), so the
fingers open fully and the grasp sits a fixed depth below the surface. With `width: depth` the depth
image along the opening line gives the object's extent at the grasp height, the narrowest opening whose
fingers land in free space, and a grasp depth that the surroundings allow.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from binpick.errors import BinpickError
from binpick.geometry import deproject, snap, transform
from binpick.perception.grasp import Grasp, PerceptionRequest, register
from binpick.perception.graspvdn import checkpoint, decode
from binpick.perception.graspvdn.inputs import normalise, warp
from binpick.perception.graspvdn.labels import compose, input_to_map, resize_matrix
from binpick.perception.graspvdn.model import GraspVDN, ModelConfig

WEIGHTS = Path(__file__).parent / "weights"
GRASP_DEPTH_M = 0.015  # paper mode: TCP below the surface seen at m'
GRASP_DEPTHS_M = (0.02, 0.012)  # depth mode: tried deep first, as the ground-truth labels were made
MIN_GRASP_DEPTH_M = 0.006
FINGER_BELOW_TCP_M = 0.009
FINGER_THICK_M = 0.012
FINGER_WIDTH_M = 0.022
PALM_ABOVE_TCP_M = 0.039
PALM_M = (0.065, 0.205)  # across, along the opening direction
STEP_M = 0.002
# Measured in 30-object runs: objects held wider than 5 cm slipped in 11 of 29 lifts, narrower ones in 2 of 131.
MAX_HELD_WIDTH_M = 0.05
MIN_PEAKS = 3
WEAK_PEAK_FRAC = 0.3
OPEN_MARGINS_M = (0.016, 0.03, 0.045)
NMS_PX = 6.0


def shipped_checkpoint(modality: str) -> Path:
    return WEIGHTS / f"graspvdn_{modality}.pt"


def load_model(path: Path, modality: str | None = None) -> GraspVDN:
    """A model from a checkpoint, with errors that say what is wrong with the file."""
    path = Path(path)
    ck = checkpoint.read(path)
    try:
        cfg = ModelConfig(**ck["model_config"])
    except Exception as exc:
        raise BinpickError(f"checkpoint {path} has an invalid model config: {exc}") from None
    if modality is not None and cfg.modality != modality:
        raise BinpickError(
            f"checkpoint {path} takes {cfg.modality} input, not {modality}; pass --modality {cfg.modality}"
        )
    model = GraspVDN(cfg)
    try:
        model.load_state_dict({k: v.float() for k, v in ck["state_dict"].items()})
    except RuntimeError as exc:
        first = str(exc).splitlines()[0]
        raise BinpickError(f"checkpoint {path} does not fit its model config: {first}") from None
    model.meta = {k: ck[k] for k in ("peak_threshold", "train_config", "epoch") if k in ck}
    return model.eval()


class GraspVDNProposer:
    def __init__(
        self,
        checkpoint=None,
        modality: str = "rgbd",
        width: str = "depth",
        approach: str = "axis",
        threshold: float = decode.PEAK_THRESHOLD,
        threads: int = 0,
    ):
        if width not in ("paper", "depth") or approach not in ("axis", "ray"):
            raise BinpickError("graspvdn width must be paper or depth, and approach axis or ray")
        path = Path(checkpoint) if checkpoint else shipped_checkpoint(modality)
        if not checkpoint and not path.is_file():
            raise BinpickError(f"no shipped GraspVDN checkpoint for {modality} input; pass --checkpoint PATH")
        self.model = load_model(path, modality if not checkpoint else None).double()
        self.cfg = self.model.cfg
        self.width_mode, self.approach = width, approach
        # The peak threshold calibrated on the validation split when the checkpoint was exported.
        self.threshold = threshold or self.model.meta.get("peak_threshold", decode.PEAK_THRESHOLD)
        if threads:
            torch.set_num_threads(threads)
        self.last_maps: tuple[np.ndarray, np.ndarray] | None = None
        self.last_seconds = 0.0

    def maps(self, rgb, depth_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """H, S and the image -> map affine for one image.

        In float64, and snapped: float32 convolutions differ between oneDNN's AVX2 and AVX-512 kernels by
        about 2e-8, close enough to any grid to move a peak; float64 differs by about 2e-17 (measured).
        """
        m = self.cfg
        to_input = resize_matrix(depth_m.shape, m.input_hw)
        x = snap(warp(normalise(rgb, depth_m, m.modality).astype(np.float64), to_input, m.input_hw))
        with torch.no_grad():
            heat, scalar = self.model(torch.from_numpy(x)[None])
        return snap(heat[0, 0].numpy()), snap(scalar[0].numpy()), compose(input_to_map(m.shrink), to_input)

    def __call__(self, req: PerceptionRequest) -> list[Grasp]:
        t0 = time.perf_counter()
        f = req.frame
        heat, scalar, image_to_map = self.maps(f.rgb, f.depth_m)
        self.last_maps = (heat, scalar)
        found = decode.peaks(heat, scalar, self.threshold * WEAK_PEAK_FRAC, limit=4 * req.max_grasps)
        strong = [pk for pk in found if pk.value >= self.threshold]
        # Too few confident peaks: keep the weaker ones too, ranked by their value, rather than give up.
        found = strong if len(strong) >= MIN_PEAKS else found
        centres, dirs = decode.to_image(found, image_to_map)
        grasps = []
        for peak, m_px, u_px in zip(found, centres, dirs):
            g = self._grasp(req, m_px, u_px, peak.value)
            if g is not None and all(np.hypot(*(np.subtract(g.pixel, o.pixel))) > NMS_PX for o in grasps):
                grasps.append(g)
            if len(grasps) >= req.max_grasps:
                break
        grasps.sort(key=lambda g: -g.score)
        self.last_seconds = time.perf_counter() - t0
        return grasps

    def _surface_depth(self, depth: np.ndarray, u: float, v: float, r: int = 2) -> float:
        h, w = depth.shape
        i, j = int(round(v)), int(round(u))
        patch = depth[max(i - r, 0) : i + r + 1, max(j - r, 0) : j + r + 1]
        patch = patch[np.isfinite(patch)]
        return float(np.median(patch)) if patch.size else float("nan")

    def _grasp(self, req: PerceptionRequest, m_px, u_px, score: float) -> Grasp | None:
        f = req.frame
        intr = f.intrinsics
        z_s = self._surface_depth(f.depth_m, *m_px)
        if not np.isfinite(z_s) or not (0 <= m_px[0] < intr.width and 0 <= m_px[1] < intr.height):
            return None
        width, depth = req.max_width_m, GRASP_DEPTH_M
        if self.width_mode == "depth":
            refined = self._profile(f.depth_m, m_px, u_px, z_s, intr.fx, req.max_width_m)
            if refined is None or not refined[2]:
                return None  # the depth image shows no opening the fingers can reach here
            width, depth, _, shift_m = refined
            m_px = m_px + shift_m * intr.fx / z_s * u_px  # centre the hand on the object's extent
        z = z_s + depth
        m = deproject(m_px[0], m_px[1], z, intr)  # Eq. 11-13
        p = deproject(m_px[0] + 10 * u_px[0], m_px[1] + 10 * u_px[1], z, intr)
        approach = m / np.linalg.norm(m) if self.approach == "ray" else np.array([0.0, 0.0, 1.0])
        y = p - m
        y -= approach * (y @ approach)
        y /= np.linalg.norm(y)
        R_cam = np.stack([np.cross(y, approach), y, approach], axis=1)  # Eq. 15, columns in our grasp order
        position = transform(f.cam_to_world, m)
        if np.any(position[:2] < req.roi_min[:2]) or np.any(position[:2] > req.roi_max[:2]):
            return None
        position[2] = max(position[2], req.roi_min[2] + FINGER_BELOW_TCP_M + 0.003)  # fingertips above the floor
        R = f.cam_to_world[:3, :3] @ R_cam
        return Grasp(position, R, float(width), float(score), (float(m_px[0]), float(m_px[1])))

    def _profile(self, depth, m_px, u_px, z_s: float, fx: float, max_w: float):
        """From the depth image around a peak: the grasp depth the palm allows, the object's extent along
        the opening line at that depth, and the narrowest opening whose fingers land in free space.
        Returns (opening, grasp depth, fingers free, shift of the centre along u) or None."""
        px_per_m = fx / z_s
        perp = np.array([-u_px[1], u_px[0]])

        def sample(t, s):
            pts = m_px + t[..., None] * px_per_m * u_px + s[..., None] * px_per_m * perp
            uu = np.clip(np.round(pts[..., 0]).astype(int), 0, depth.shape[1] - 1)
            vv = np.clip(np.round(pts[..., 1]).astype(int), 0, depth.shape[0] - 1)
            return depth[vv, uu]

        t = np.arange(-max_w / 2 - FINGER_THICK_M - 0.005, max_w / 2 + FINGER_THICK_M + 0.005 + 1e-9, STEP_M)
        line = sample(t, np.zeros_like(t))
        mid = len(t) // 2
        pt, ps = np.meshgrid(
            np.linspace(-PALM_M[1] / 2, PALM_M[1] / 2, 21), np.linspace(-PALM_M[0] / 2, PALM_M[0] / 2, 3)
        )
        palm_top = float(np.min(sample(pt, ps)))  # nearest surface under the palm
        fs = np.linspace(-FINGER_WIDTH_M / 2, FINGER_WIDTH_M / 2, 3)
        for want in GRASP_DEPTHS_M:
            z_grasp = min(z_s + want, palm_top + PALM_ABOVE_TCP_M - 0.002)  # as deep as the palm allows
            if z_grasp - z_s < MIN_GRASP_DEPTH_M:
                return None
            solid = line < z_grasp
            if not solid[mid]:
                return None  # the peak is not on material at the grasp height
            right = np.argmax(~solid[mid:]) if (~solid[mid:]).any() else len(t) - mid
            left = np.argmax(~solid[mid::-1]) if (~solid[mid::-1]).any() else mid + 1
            width = (right + left - 1) * STEP_M
            if width + OPEN_MARGINS_M[0] > max_w or width > MAX_HELD_WIDTH_M:
                return None
            shift = (right - left) * STEP_M / 2
            tip = z_grasp + FINGER_BELOW_TCP_M
            for margin in OPEN_MARGINS_M:
                o = min(width + margin, max_w) / 2
                ft = np.linspace(o, o + FINGER_THICK_M, 4)
                zt, zs = np.meshgrid(np.concatenate([shift + ft, shift - ft]), fs)
                if np.min(sample(zt, zs)) > tip:  # free space below the fingertips on both sides
                    return min(width + margin, max_w), z_grasp - z_s, True, shift
        return max_w, z_grasp - z_s, False, shift


@register("graspvdn")
def make_graspvdn(checkpoint=None, modality="rgbd", width="depth", approach="axis", **_):
    return GraspVDNProposer(checkpoint, modality, width, approach)

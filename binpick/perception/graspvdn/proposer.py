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

from pathlib import Path

import numpy as np
import torch

from binpick.core.errors import BinpickError
from binpick.core.geometry import snap
from binpick.perception.grasp import PerceptionRequest, Proposal
from binpick.perception.graspvdn import checkpoint, decode
from binpick.perception.graspvdn.grasps import vertical_grasp
from binpick.perception.graspvdn.inputs import normalise, warp
from binpick.perception.graspvdn.labels import compose, input_to_map, resize_matrix
from binpick.perception.graspvdn.model import GraspVDN, ModelConfig

WEIGHTS = Path(__file__).parent / "weights"
MIN_PEAKS = 3
WEAK_PEAK_FRAC = 0.3
NMS_PX = 6.0
CROSS_SCORE = 0.3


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
        cross: bool = False,
    ):
        if width not in ("paper", "depth") or approach not in ("axis", "ray"):
            raise BinpickError("graspvdn width must be paper or depth, and approach axis or ray")
        path = Path(checkpoint) if checkpoint else shipped_checkpoint(modality)
        if not checkpoint and not path.is_file():
            raise BinpickError(f"no shipped GraspVDN checkpoint for {modality} input; pass --checkpoint PATH")
        self.model = load_model(path, modality).double()
        self.cfg = self.model.cfg
        self.width_mode, self.approach = width, approach
        # Not the checkpoint's exported threshold: that one maximises A, which counts every extra peak against
        # the model; the cell wants every part it can find, and its checks and ranking sort the candidates.
        self.threshold = threshold
        self.cross = cross
        if threads:
            torch.set_num_threads(threads)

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

    def __call__(self, req: PerceptionRequest) -> Proposal:
        f = req.frame
        heat, scalar, image_to_map = self.maps(f.rgb, f.depth_m)
        found = decode.peaks(heat, scalar, self.threshold * WEAK_PEAK_FRAC, limit=4 * req.max_grasps)
        strong = [pk for pk in found if pk.value >= self.threshold]
        # Too few confident peaks: keep the weaker ones too, ranked by their value, rather than give up.
        found = strong if len(strong) >= MIN_PEAKS else found
        centres, dirs = decode.to_image(found, image_to_map)
        grasps = self.grasps_at(req, found, centres, dirs, req.max_grasps)
        if self.cross:
            grasps += self.grasps_at(req, found, centres, dirs, req.max_grasps - len(grasps), turned=True)
        grasps.sort(key=lambda g: -g.score)
        return Proposal(grasps, {"heatmap": heat, "scalarmap": scalar})

    def grasps_at(self, req, found, centres, dirs, room: int, turned: bool = False) -> list:
        """Up to `room` grasps, one per peak in order, none within NMS_PX of another. `turned`: each peak's
        grasp a quarter turn round, scored at CROSS_SCORE of the peak so it is tried after the peaks' own
        (beside a wall the scalarmap's direction can put the palm against it; the part between the pads is
        the same)."""
        out = []
        for peak, m_px, u_px in zip(found, centres, dirs):
            if len(out) >= room:
                break
            u = np.array([-u_px[1], u_px[0]]) if turned else u_px
            score = peak.value * CROSS_SCORE if turned else peak.value
            g = vertical_grasp(req, m_px, u, score, self.width_mode, self.approach)
            if g is not None and all(np.hypot(*(np.subtract(g.pixel, o.pixel))) > NMS_PX for o in out):
                out.append(g)
        return out


def make_graspvdn(
    checkpoint=None,
    modality="rgbd",
    width="depth",
    approach="axis",
    peak_threshold=decode.PEAK_THRESHOLD,
    cross=False,
    **_,
):
    return GraspVDNProposer(checkpoint, modality, width, approach, peak_threshold, cross=cross)

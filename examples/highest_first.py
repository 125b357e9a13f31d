"""A custom grasp policy for binpick, using numpy alone: grasp the highest parts of the pile first,
top-down, closing across each part's narrow side as the depth image shows it.

    binpick run --proposer highest_first:make --objects 10        # from this directory
    binpick run --proposer highest_first:make --set perception.options.depth_m=0.02
"""

import numpy as np


def make(depth_m: float = 0.015, spacing_m: float = 0.03):
    def propose(request):
        f = request.frame
        i = f.intrinsics
        v, u = np.indices(f.depth_m.shape)
        z = f.depth_m
        cam = np.stack([(u - i.cx) / i.fx * z, (v - i.cy) / i.fy * z, z], axis=-1).reshape(-1, 3)
        world = cam @ f.cam_to_world[:3, :3].T + f.cam_to_world[:3, 3]
        lo, hi = request.roi_min, request.roi_max
        inside = np.all((world[:, :2] > lo[:2] + 0.02) & (world[:, :2] < hi[:2] - 0.02), axis=1)
        pts = world[inside & (world[:, 2] > lo[2] + 0.01)]
        grasps = []
        for k in np.argsort(-pts[:, 2]):
            top = pts[k]
            if any(np.linalg.norm(top[:2] - g["position"][:2]) < spacing_m for g in grasps):
                continue
            near = pts[(np.linalg.norm(pts[:, :2] - top[:2], axis=1) < 0.04) & (pts[:, 2] > top[2] - 0.02)]
            xy = near[:, :2] - near[:, :2].mean(axis=0)
            _, vecs = np.linalg.eigh(xy.T @ xy)
            narrow = vecs[:, 0]  # close across the part's narrow side
            extent = np.ptp(xy @ narrow)
            if extent + 0.02 > request.max_width_m:
                continue
            opening = np.array([narrow[0], narrow[1], 0.0])
            approach = np.array([0.0, 0.0, -1.0])
            rotation = np.stack([np.cross(opening, approach), opening, approach], axis=1)
            centre = np.array([*near[:, :2].mean(axis=0), top[2] - depth_m])
            grasps.append(dict(position=centre, rotation=rotation, width_m=extent + 0.02, score=float(top[2])))
            if len(grasps) >= request.max_grasps:
                break
        return grasps

    return propose

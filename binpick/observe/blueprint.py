"""The recording's default layout in the rerun viewer.

The 3D view frames both totes and the arm from the front, without the depth point cloud or the 2D
grasp strokes (they would cover the pile); the camera views show only what was logged (the second look
with re-perception, the maps for a proposer that has them); MPPH and success rate have their own axes.
"""

from __future__ import annotations

import numpy as np

MPPH_RGB = (235, 130, 30)
SUCCESS_RGB = (40, 170, 230)
EYE_DIRECTION = np.array([0.75, -0.55, 0.45])  # from the look target: in front of the arm, to its right, above
EYE_DISTANCE_M = 2.0
HIDDEN_IN_3D = ("depth", "grasps")  # image-space entities under each camera's pinhole


def eye(points: list) -> tuple[list[float], list[float]]:
    """An eye position and look target that frame these points (tote centres and the robot base)."""
    target = np.mean(np.asarray(points, dtype=float), axis=0) + [0.0, 0.0, 0.15]
    d = EYE_DIRECTION / np.linalg.norm(EYE_DIRECTION)
    return (target + EYE_DISTANCE_M * d).tolist(), target.tolist()


def views(points: list, looks: bool = False, maps: bool = False):
    import rerun.blueprint as rrb

    position, target = eye(points)
    hidden = [f"- world/{cam}/image/{what}" for cam in ("camera", "look") for what in HIDDEN_IN_3D]
    cameras = [rrb.Spatial2DView(origin="world/camera/image", name="Wrist camera")]
    if looks:
        cameras.append(rrb.Spatial2DView(origin="world/look/image", name="Second look"))
    if maps:
        cameras.append(rrb.Spatial2DView(origin="perception/heatmap", name="Heatmap"))
        cameras.append(rrb.Spatial2DView(origin="perception/scalarmap", name="Scalarmap"))
    return rrb.Horizontal(
        rrb.Spatial3DView(
            origin="world",
            name="Cell",
            contents=["+ world/**", *hidden],
            eye_controls=rrb.EyeControls3D(position=position, look_target=target, eye_up=[0.0, 0.0, 1.0]),
        ),
        rrb.Vertical(
            rrb.Horizontal(*cameras),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="metrics/mpph", name="MPPH", plot_legend=rrb.PlotLegend(visible=False)),
                rrb.TimeSeriesView(
                    origin="metrics/success_rate",
                    name="Success rate, %",
                    axis_y=rrb.ScalarAxis(range=(0.0, 105.0), zoom_lock=True),
                    plot_legend=rrb.PlotLegend(visible=False),
                ),
            ),
            rrb.TextLogView(origin="picks", name="Picks"),
            row_shares=[2, 2, 1],
        ),
        column_shares=[3, 2],
    )


def blueprint(points: list, looks: bool = False, maps: bool = False):
    import rerun.blueprint as rrb

    # Opened from a file, the viewer shows the whole episode, the plots complete; play replays it.
    time = rrb.TimePanel(timeline="sim_time", play_state="following", state="collapsed")
    return rrb.Blueprint(views(points, looks, maps), time, collapse_panels=True)

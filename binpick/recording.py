"""Observers of the cell. The cell works the same with the NullRecorder; rerun is imported lazily.

Recording layout (timeline `sim_time`, the cell clock):
  world/totes/*, world/robot/<link>, world/objects/<name>   geometry; transforms at 10 Hz
  world/camera (+ /image, /depth, /grasps)                 each capture, with a Pinhole
  world/look (+ /image, /depth, /grasps)                   each extra look on the way down
  world/grasp, world/grasp_before                          the chosen grasp in 3D; before a look refined it
  picks                                                    one TextLog per attempt
  metrics/mpph, metrics/success_rate                       series after each attempt
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np


class NullRecorder:
    """Records nothing."""

    path = None

    def setup(self, cell) -> None:
        pass

    def log_state(self, cell) -> None:
        pass

    def log_perception(self, cell, frame, grasps, chosen) -> None:
        pass

    def log_look(self, cell, frame, grasps, before, after) -> None:
        pass

    def log_pick(self, cell, event) -> None:
        pass

    def close(self) -> None:
        return None

    def discard(self) -> None:
        pass


def _visuals(urdf: Path) -> dict[str, list[tuple[Path, list[float], list[float]]]]:
    """Visual meshes per link: (file, xyz, rpy)."""
    out: dict[str, list] = {}
    for link in ET.parse(urdf).getroot().iter("link"):
        for vis in link.iter("visual"):
            mesh = vis.find("geometry/mesh")
            if mesh is None:
                continue
            origin = vis.find("origin")
            xyz = [float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()]
            rpy = [float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()]
            path = urdf.parent / mesh.get("filename").replace("package://", "")
            out.setdefault(link.get("name"), []).append((path, xyz, rpy))
    return out


def _gripper_lines(grasp) -> list[np.ndarray]:
    """A parallel-jaw gripper drawn as three strokes, in the world frame."""
    R, p, w = grasp.rotation, grasp.position, grasp.width_m / 2
    y, z = R[:, 1], R[:, 2]
    base = p - z * 0.045
    left, right = base + y * w, base - y * w
    return [
        np.array([left + z * 0.045, left, right, right + z * 0.045]),
        np.array([base, base - z * 0.06]),
    ]


def _false_colour(heat: np.ndarray) -> np.ndarray:
    import cv2

    img = cv2.applyColorMap(np.clip(heat * 255, 0, 255).astype(np.uint8), cv2.COLORMAP_JET)
    return img[..., ::-1].copy()


def _vector_colour(scalar: np.ndarray) -> np.ndarray:
    """The two scalarmap channels as red and green, zero (no vector) as mid grey."""
    rg = np.clip((scalar + 1) * 127.5, 0, 255).astype(np.uint8)
    return np.stack([rg[0], rg[1], np.full_like(rg[0], 128)], axis=-1)


def blueprint_views():
    """The default layout: the cell in 3D; the camera views, the series and the pick log beside it."""
    import rerun.blueprint as rrb

    return rrb.Horizontal(
        rrb.Spatial3DView(origin="world", name="Cell"),
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial2DView(origin="world/camera/image", name="Wrist camera"),
                rrb.Spatial2DView(origin="world/look/image", name="Second look"),
                rrb.Spatial2DView(origin="perception/heatmap", name="GraspVDN heatmap"),
                rrb.Spatial2DView(origin="perception/scalarmap", name="GraspVDN scalarmap"),
            ),
            rrb.TimeSeriesView(origin="metrics", name="MPPH and success rate"),
            rrb.TextLogView(origin="picks", name="Picks"),
        ),
        column_shares=[3, 2],
    )


FLUSH_TIMEOUT_S = 5.0
ABANDONED: list = []  # recordings whose writer is stuck (a full disk): rerun's exit flush would hang


def _unless_failed(method):
    """Once the file could not be written, logging stops: rerun's stuck writer must not stall the cell."""

    def wrapped(self, *args, **kwargs):
        if self.problem is None:
            return method(self, *args, **kwargs)

    return wrapped


class RerunRecorder:
    """Writes one .rrd file per episode, with a default blueprint."""

    def __init__(self, path: str | Path):
        # rerun's own log lines (a full disk, say) would break the one-line errors; close() reports instead.
        os.environ.setdefault("RUST_LOG", "off")
        import rerun as rr

        self.rr = rr
        self.path = Path(path)
        self.rec = rr.RecordingStream("binpick", recording_id=f"binpick-{self.path.parent.name}")
        self.rec.save(str(self.path))
        self.rec.send_blueprint(self._blueprint())
        self.links: dict[str, int] = {}
        self.problem: str | None = None  # set when the file could not be written; the episode goes on

    def _blueprint(self):
        import rerun.blueprint as rrb

        return rrb.Blueprint(blueprint_views(), collapse_panels=True)

    def _time(self, cell) -> None:
        self.rec.set_time("sim_time", duration=cell.clock_s)

    def setup(self, cell) -> None:
        rr, rec = self.rr, self.rec
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for name, tote in (("source", cell.source), ("destination", cell.destination)):
            lx, ly, h = tote.cfg.inner_size_m
            rec.log(
                f"world/totes/{name}",
                rr.Boxes3D(centers=[tote.center + [0, 0, h / 2]], half_sizes=[[lx / 2, ly / 2, h / 2]], labels=[name]),
                static=True,
            )
        from scipy.spatial.transform import Rotation

        c = cell.world.client
        names = {c.getJointInfo(cell.robot.body, j)[12].decode(): j for j in range(c.getNumJoints(cell.robot.body))}
        for link, visuals in _visuals(cell.cfg.robot.urdf_path).items():
            self.links[link] = names.get(link, -1)
            for k, (path, xyz, rpy) in enumerate(visuals):
                entity = f"world/robot/{link}/visual{k}"
                q = Rotation.from_euler("xyz", rpy).as_quat()
                rec.log(entity, rr.Transform3D(translation=xyz, quaternion=q), static=True)
                if path.is_file():
                    rec.log(entity, rr.Asset3D(path=str(path)), static=True)
        for o in cell.objects:
            entity = f"world/objects/{o.body}"
            if o.mesh is not None:
                rgba = c.getVisualShapeData(o.body)[0][7]
                rec.log(
                    entity,
                    rr.Mesh3D(
                        vertex_positions=o.mesh.vertices,
                        triangle_indices=o.mesh.faces,
                        albedo_factor=[int(255 * v) for v in rgba],
                    ),
                    static=True,
                )
            else:
                rec.log(entity, rr.Boxes3D(half_sizes=[o.extents_m / 2]), static=True)
        self.log_state(cell)
        # Encode and write the static geometry now, so that work does not compete with the first timed
        # perception call for the CPU.
        self._flush()

    @_unless_failed
    def log_state(self, cell) -> None:
        rr, rec = self.rr, self.rec
        self._time(cell)
        for link, index in self.links.items():
            pos, orn = cell.robot.link_pose(index)
            rec.log(f"world/robot/{link}", rr.Transform3D(translation=pos, quaternion=orn))
        for o in cell.objects:
            pos, orn = cell.world.body_pose(o.body)
            rec.log(f"world/objects/{o.body}", rr.Transform3D(translation=pos, quaternion=orn))

    @_unless_failed
    def log_perception(self, cell, frame, grasps, chosen) -> None:
        self._time(cell)
        self._log_view("world/camera", frame, grasps, chosen)
        self._log_maps(cell)
        self._log_grasp("world/grasp", chosen, [255, 220, 0])
        self._log_grasp("world/grasp_before", None, None)

    @_unless_failed
    def log_look(self, cell, frame, grasps, before, after) -> None:
        """An extra look on the way down: its image and detections, and the grasp before and after it."""
        self._time(cell)
        matched = next((g for g in grasps if np.allclose(g.position, after.position)), None)
        self._log_view("world/look", frame, grasps, matched)
        self._log_maps(cell)
        self._log_grasp("world/grasp_before", before, [150, 150, 150])
        self._log_grasp("world/grasp", after, [255, 220, 0])

    def _log_grasp(self, entity: str, grasp, colour) -> None:
        rr = self.rr
        if grasp is None:
            self.rec.log(entity, rr.Clear(recursive=False))
        else:
            self.rec.log(entity, rr.LineStrips3D(_gripper_lines(grasp), colors=[colour], radii=0.003))

    def _log_view(self, entity: str, frame, grasps, chosen) -> None:
        rr, rec = self.rr, self.rec
        T = frame.cam_to_world
        from scipy.spatial.transform import Rotation

        rec.log(entity, rr.Transform3D(translation=T[:3, 3], quaternion=Rotation.from_matrix(T[:3, :3]).as_quat()))
        intr = frame.intrinsics
        rec.log(
            f"{entity}/image",
            rr.Pinhole(
                image_from_camera=intr.K, resolution=[intr.width, intr.height], camera_xyz=rr.ViewCoordinates.RDF
            ),
        )
        rec.log(f"{entity}/image/rgb", rr.Image(frame.rgb).compress(jpeg_quality=90))
        rec.log(f"{entity}/image/depth", rr.DepthImage(frame.depth_m, meter=1.0))
        strips, colors = [], []
        for i, g in enumerate(grasps):
            u, v = g.pixel
            d = g.rotation[:, 1]
            pc = np.linalg.inv(T)[:3, :3] @ d  # opening direction in the optical frame
            half = (
                g.width_m
                / 2
                * intr.fx
                / max(frame.depth_m[int(np.clip(v, 0, intr.height - 1)), int(np.clip(u, 0, intr.width - 1))], 0.05)
            )
            strips.append([[u - pc[0] * half, v - pc[1] * half], [u + pc[0] * half, v + pc[1] * half]])
            colors.append([255, 220, 0] if chosen is g else [255, 60, 60] if i < 5 else [160, 160, 160])
        rec.log(
            f"{entity}/image/grasps",
            rr.LineStrips2D(strips, colors=colors) if strips else rr.Clear(recursive=False),
        )

    def _log_maps(self, cell) -> None:
        rr, rec = self.rr, self.rec
        maps = getattr(cell.proposer, "last_maps", None)
        if maps is not None:
            heat, scalar = maps
            rec.log("perception/heatmap", rr.Image(_false_colour(heat)))
            rec.log("perception/scalarmap", rr.Image(_vector_colour(scalar)))

    @_unless_failed
    def log_pick(self, cell, event) -> None:
        rr, rec = self.rr, self.rec
        self._time(cell)
        what = "success" if event.outcome == "success" else event.reason
        text = f"pick {event.index}: {what}"
        if event.detail:
            text += f" ({event.detail})"
        if event.object:
            text += f", object {event.object}"
        text += f", cycle {event.cycle_s:.2f} s, started at {event.start_s:.2f} s"
        level = rr.TextLogLevel.INFO if event.outcome == "success" else rr.TextLogLevel.WARN
        rec.log("picks", rr.TextLog(text, level=level))
        m = cell.metrics
        rec.log("metrics/mpph", rr.Scalars(m.mpph))
        rec.log("metrics/success_rate", rr.Scalars(m.success_rate * 100))

    def _flush(self) -> bool:
        """A bounded flush: on a full disk rerun's own would wait forever. On failure the file is given up,
        the episode goes on, and close() says what happened."""
        if self.problem is not None:
            return False
        try:
            self.rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
            return True
        except Exception as exc:  # noqa: BLE001  (rerun raises its own types)
            why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            self.problem = f"could not write the recording {self.path} (disk full? {why})"
            self._abandon()
            return False

    def close(self) -> str | None:
        """Finish the file, footer included; None, or what went wrong."""
        if self._flush():
            self.rec.disconnect()
            if not self.path.is_file() or self.path.stat().st_size == 0:
                self.problem = f"could not write the recording {self.path}"
        return self.problem

    def discard(self) -> None:
        """For a run that never started: close without a trace."""
        if self._flush():
            self.rec.disconnect()
        self.path.unlink(missing_ok=True)

    def _abandon(self) -> None:
        # Nothing more is sent to rerun: its file writer is stuck, and every call that touches the sink
        # (set_sinks, disconnect) would wait on it. ABANDONED tells the CLI to exit without rerun's shutdown.
        ABANDONED.append(self.rec)  # kept alive: its destructor flushes, and would wait too

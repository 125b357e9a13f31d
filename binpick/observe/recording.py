"""Observers of the cell. The cell works the same with the NullRecorder; rerun is imported lazily.

Recording layout (timeline `sim_time`, the cell clock):
  world/totes/*, world/robot/<link>, world/objects/<name>   geometry; transforms at 10 Hz
  world/camera (+ /image, /depth, /grasps)                 each capture, with a Pinhole
  world/look (+ /image, /depth, /grasps)                   each extra look on the way down
  world/grasp, world/grasp_before                          the chosen grasp in 3D; before a look refined it
  picks                                                    one TextLog per attempt, per look that found
                                                           nothing, and per recovery action
  metrics/mpph, metrics/success_rate                       series after each attempt
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from binpick.description.hand import FRANKA_HAND, HandGeometry
from binpick.observe import blueprint
from binpick.observe.blueprint import MPPH_RGB, SUCCESS_RGB
from binpick.observe.events import EpisodeStarted, Looked, Perceived, PickDone, RecoveryDone, StateTick
from binpick.observe.metrics import EpisodeMetrics
from binpick.planning.kinematics import urdf_origin


class NullRecorder:
    """Records nothing."""

    path = None
    wants_ticks = False

    def notify(self, event) -> None:
        pass

    def close(self) -> None:
        return None

    def discard(self) -> None:
        pass


def _visuals(urdf: Path) -> dict[str, list[tuple[Path | list[float], list[float], list[float]]]]:
    """Visuals per link: (mesh file, or a box's full size, xyz, rpy)."""
    out: dict[str, list] = {}
    for link in ET.parse(urdf).getroot().iter("link"):
        for vis in link.iter("visual"):
            mesh, box = vis.find("geometry/mesh"), vis.find("geometry/box")
            if mesh is None and box is None:
                continue
            xyz, rpy = urdf_origin(vis.find("origin"))
            if mesh is not None:
                shape = urdf.parent / mesh.get("filename").replace("package://", "")
            else:
                shape = [float(v) for v in box.get("size").split()]
            out.setdefault(link.get("name"), []).append((shape, xyz, rpy))
    return out


def _gripper_lines(grasp, hand: HandGeometry = FRANKA_HAND) -> list[np.ndarray]:
    """A parallel-jaw gripper drawn as three strokes, in the world frame: the fingers to their tips, the
    palm across them and a stem along the approach."""
    R, p, w = grasp.rotation, grasp.position, grasp.width_m / 2
    y, z = R[:, 1], R[:, 2]
    finger = hand.finger_length_m
    base = p + z * hand.finger_below_tcp_m - z * finger
    left, right = base + y * w, base - y * w
    return [
        np.array([left + z * finger, left, right, right + z * finger]),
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


FLUSH_TIMEOUT_S = 5.0
BATCH_TICKS = 300  # 30 s of cell time per batch of poses: rerun's cost is mostly per call
ABANDONED: list = []  # recordings whose writer is stuck (a full disk): rerun's exit flush would hang


class RerunRecorder:
    """Writes one .rrd file per episode, with a default blueprint."""

    def __init__(self, path: str | Path):
        # rerun's own log lines (a full disk, say) would break the one-line errors; close() reports instead.
        os.environ.setdefault("RUST_LOG", "off")
        import rerun as rr

        self.rr = rr
        self.path = Path(path)
        # Written under another name and moved into place when complete: a run that fails or is stopped while
        # setting up never truncates a recording an earlier run left at `path`.
        self.partial = self.path.with_name(f"{self.path.stem}.partial{self.path.suffix}")
        self.rec = rr.RecordingStream("binpick", recording_id=f"binpick-{self.path.parent.name}")
        self.rec.save(str(self.partial))
        self._layout = {"points": [[0.0, 0.0, 0.0]], "looks": False, "maps": False}
        self.links: dict[str, int] = {}
        self.hand: HandGeometry = FRANKA_HAND  # the configured hand, once the episode says
        self.metrics = EpisodeMetrics(objects=0)  # this observer's own tally of the picks it was told of
        self._flush_next_tick = False
        self.problem: str | None = None  # set when the file could not be written; the episode goes on
        self._poses: dict[str, tuple[list, list, list]] = {}
        self._ticks = 0

    def _show(self, **what) -> None:
        """Send the layout again when something new is logged, so that no panel stays empty."""
        if any(self._layout[k] != v for k, v in what.items()):
            self._layout.update(what)
            self.rec.send_blueprint(blueprint.blueprint(**self._layout))

    wants_ticks = True

    def notify(self, event) -> None:
        if self.problem is not None:
            return  # once the file could not be written, logging stops: a stuck writer must not stall the cell
        self.rec.set_time("sim_time", duration=event.time_s)
        match event:
            case StateTick():
                self._log_state(event)
            case Perceived():
                self._show(maps=bool(event.maps) or self._layout["maps"])
                self._log_view("world/camera", event.frame, event.grasps, event.chosen)
                self._log_maps(event.maps)
                self._log_grasp("world/grasp", event.chosen, [255, 220, 0])
                self._log_grasp("world/grasp_before", None, None)
            case Looked():
                self._show(looks=True, maps=bool(event.maps) or self._layout["maps"])
                matched = next((g for g in event.grasps if np.allclose(g.position, event.after.position)), None)
                self._log_view("world/look", event.frame, event.grasps, matched)
                self._log_maps(event.maps)
                self._log_grasp("world/grasp_before", event.before, [150, 150, 150])
                self._log_grasp("world/grasp", event.after, [255, 220, 0])
            case PickDone():
                self._log_pick(event.event)
            case RecoveryDone():
                r = event.recovery
                what = "found a grasp" if r.found else "moved the pile" if r.moved else "found nothing"
                text = f"recovery {r.index}: {r.kind} after {r.reason}, {what}, {r.duration_s:.2f} s"
                if r.detail:
                    text += f" ({r.detail})"
                self.rec.log("picks", self.rr.TextLog(text, level="RECOVERY"))
                self.metrics.recoveries.append(r)  # its time is cell time: the series are the report's MPPH
            case EpisodeStarted():
                self._setup(event.scene)

    def _setup(self, scene) -> None:
        rr, rec = self.rr, self.rec
        self.hand = scene.hand or FRANKA_HAND
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for name, (center, shape, rgba) in scene.totes.items():
            pieces = shape.pieces()  # as the world built it: floor, walls, inserts, fillets
            box = rr.Boxes3D(
                centers=[np.asarray(b.looks[1] if b.looks else b.centre) + center for b in pieces],
                half_sizes=[b.looks[0] if b.looks else b.half_extents for b in pieces],
                quaternions=[b.quaternion for b in pieces],
                colors=[[int(255 * v) for v in rgba]] * len(pieces),
                radii=0.002,
            )
            rec.log(f"world/totes/{name}", box, static=True)
            rec.log(f"world/totes/{name}/label", rr.Points3D([center], labels=[name], radii=0.001), static=True)
        rec.log("metrics/mpph", rr.SeriesLines(colors=[MPPH_RGB], names=["MPPH"], widths=2), static=True)
        rec.log("metrics/mpph", rr.SeriesPoints(colors=[MPPH_RGB], marker_sizes=3), static=True)
        ok = rr.SeriesLines(colors=[SUCCESS_RGB], names=["success rate, %"], widths=2)
        rec.log("metrics/success_rate", ok, static=True)
        rec.log("metrics/success_rate", rr.SeriesPoints(colors=[SUCCESS_RGB], marker_sizes=3), static=True)
        points = [[0.0, 0.0, 0.0], *(center for center, _, _ in scene.totes.values())]
        self._layout["points"] = [list(map(float, p)) for p in points]
        rec.send_blueprint(blueprint.blueprint(**self._layout))
        from scipy.spatial.transform import Rotation

        for link, visuals in _visuals(scene.urdf_path).items():
            self.links[link] = scene.links.get(link, -1)
            for k, (path, xyz, rpy) in enumerate(visuals):
                entity = f"world/robot/{link}/visual{k}"
                q = Rotation.from_euler("xyz", rpy).as_quat()
                rec.log(entity, rr.Transform3D(translation=xyz, quaternion=q), static=True)
                if isinstance(path, list):  # a box: the long fingertips' bars
                    rec.log(entity, rr.Boxes3D(half_sizes=[[v / 2 for v in path]], fill_mode="solid"), static=True)
                elif path.is_file():
                    rec.log(entity, rr.Asset3D(path=str(path)), static=True)
        for o in scene.objects:
            entity = f"world/objects/{o.body}"
            if o.mesh is not None:
                rec.log(
                    entity,
                    rr.Mesh3D(
                        vertex_positions=o.mesh.vertices,
                        triangle_indices=o.mesh.faces,
                        albedo_factor=[int(255 * v) for v in o.rgba],
                    ),
                    static=True,
                )
            else:
                rec.log(entity, rr.Boxes3D(half_sizes=[o.extents_m / 2]), static=True)
        self._flush_next_tick = True

    def _log_state(self, tick) -> None:
        # Poses are buffered and sent as columns every BATCH_TICKS ticks: one rerun call per entity per batch
        # instead of one per entity per tick, which cost more than rendering the camera.
        for link, index in self.links.items():
            self._buffer(f"world/robot/{link}", tick.time_s, tick.links[index])
        for body, pose in tick.objects.items():
            self._buffer(f"world/objects/{body}", tick.time_s, pose)
        self._ticks += 1
        if self._ticks >= BATCH_TICKS:
            self._send_poses()
        if self._flush_next_tick:
            # Encode and write the static geometry now, so that work does not compete with the first timed
            # perception call for the CPU.
            self._flush_next_tick = False
            self._flush()

    def _buffer(self, entity: str, time_s: float, pose) -> None:
        times, positions, quaternions = self._poses.setdefault(entity, ([], [], []))
        times.append(time_s)
        positions.append(pose.position)
        quaternions.append(pose.quaternion)

    def _send_poses(self) -> None:
        rr = self.rr
        for entity, (times, positions, quaternions) in self._poses.items():
            if times:
                self.rec.send_columns(
                    entity,
                    indexes=[rr.TimeColumn("sim_time", duration=np.asarray(times))],
                    columns=rr.Transform3D.columns(
                        translation=np.asarray(positions), quaternion=np.asarray(quaternions)
                    ),
                )
        self._poses.clear()
        self._ticks = 0

    def _log_grasp(self, entity: str, grasp, colour) -> None:
        rr = self.rr
        if grasp is None:
            self.rec.log(entity, rr.Clear(recursive=False))
        else:
            lines = _gripper_lines(grasp, self.hand)
            self.rec.log(entity, rr.LineStrips3D(lines, colors=[colour], radii=0.003))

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

    def _log_maps(self, maps: dict) -> None:
        rr, rec = self.rr, self.rec
        if "heatmap" in maps:
            rec.log("perception/heatmap", rr.Image(_false_colour(maps["heatmap"])))
        if "scalarmap" in maps:
            rec.log("perception/scalarmap", rr.Image(_vector_colour(maps["scalarmap"])))

    def _log_pick(self, event) -> None:
        rr, rec = self.rr, self.rec
        self.metrics.add(event)
        if not event.executed:  # a look, not a pick: numbered among the looks
            found = "no grasp" if event.reason == "no_grasp" else "no grasp the arm could reach"
            text = f"look {self.metrics.empty_looks} found nothing to pick ({found}), at {event.start_s:.2f} s"
            rec.log("picks", rr.TextLog(text, level=rr.TextLogLevel.DEBUG))
            rec.log("metrics/mpph", rr.Scalars(self.metrics.mpph))
            return
        what = "success" if event.outcome == "success" else event.reason
        text = f"attempt {self.metrics.attempts}: {what}"
        if event.detail:
            text += f" ({event.detail})"
        if event.cause:
            text += f", cause: {event.cause}"
        if event.regrasp:
            text += f", re-grasped after a slip felt {event.regrasp['felt_above_grasp_mm']:.0f} mm up"
        if event.object:
            text += f", object {event.object}"
        text += f", cycle {event.cycle_s:.2f} s, started at {event.start_s:.2f} s"
        level = rr.TextLogLevel.INFO if event.outcome == "success" else rr.TextLogLevel.WARN
        rec.log("picks", rr.TextLog(text, level=level))
        self._log_pads(event)
        rec.log("metrics/mpph", rr.Scalars(self.metrics.mpph))
        rec.log("metrics/success_rate", rr.Scalars(self.metrics.success_rate * 100))

    def _log_pads(self, event) -> None:
        """The pad contacts at the close and the part's surface normals there (50 mm at 70 N), shown from the
        close to the end of the attempt: why a grasp held or not, as the judge saw it."""
        notes = event.forensics or {}
        points = notes.get("pad_points")
        if not points or notes.get("closed_s") is None:
            return
        rr, rec = self.rr, self.rec
        p = np.asarray(points, dtype=float)
        colour = [80, 220, 80] if event.outcome == "success" else [240, 60, 60]
        rec.set_time("sim_time", duration=notes["closed_s"])
        rec.log("world/pads", rr.Arrows3D(origins=p[:, :3], vectors=p[:, 3:6] * (0.05 * p[:, 6:7] / 70.0 + 0.01),
                                           colors=[colour], radii=0.0012))  # fmt: skip
        rec.set_time("sim_time", duration=event.end_s)
        rec.log("world/pads", rr.Clear(recursive=False))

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
        if self.problem is None:
            self._send_poses()
        if self._flush():
            self.rec.disconnect()
            if not self.partial.is_file() or self.partial.stat().st_size == 0:
                self.problem = f"could not write the recording {self.path}"
        if self.problem is not None:
            # A file without its footer fails `rerun rrd verify`: none is left where a user would open it.
            self.partial.unlink(missing_ok=True)
            self.problem += "; the unreadable part was removed"
            return self.problem
        try:
            self.partial.replace(self.path)
        except OSError as exc:
            self.problem = f"could not move the recording into place at {self.path} ({exc.strerror or exc})"
        return self.problem

    def discard(self) -> None:
        """For a run that never started: close without a trace."""
        if self._flush():
            self.rec.disconnect()
        self.partial.unlink(missing_ok=True)

    def _abandon(self) -> None:
        # Nothing more is sent to rerun: its file writer is stuck, and every call that touches the sink
        # (set_sinks, disconnect) would wait on it. ABANDONED tells the CLI to exit without rerun's shutdown.
        ABANDONED.append(self.rec)  # kept alive: its destructor flushes, and would wait too

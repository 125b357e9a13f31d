"""The D435 depth model (binpick/sim/depth_sensor.py): each effect against its formula."""

import math

import numpy as np
import pytest

from binpick.core.geometry import Frame, Intrinsics
from binpick.description.hardware import CameraConfig, DepthSensorConfig
from binpick.sim import depth_sensor as ds

INTR = Intrinsics.symmetric(200, 150, 300.0)


def frame(depth, grey=128):
    rgb = np.full((*depth.shape, 3), grey, dtype=np.uint8)
    return Frame(rgb, depth.astype(np.float32), INTR, np.eye(4))


def camera(**sensor):
    return CameraConfig(sensor=DepthSensorConfig(**sensor))


def test_axial_noise_grows_with_distance_squared():
    cfg = camera(fill_holes=False, depth_unit_m=0.0)
    s = cfg.sensor
    for z in (0.4, 0.8):
        out = ds.sense(frame(np.full((150, 200), z)), cfg, np.random.default_rng(0)).depth_m
        want = z * z * s.subpixel / (s.focal_px * s.baseline_m)
        assert np.nanstd(out) == pytest.approx(want, rel=0.05)
    assert s.focal_px == pytest.approx(446.8, abs=0.1)  # 848 px over 87 degrees


def test_depth_comes_in_millimetres():
    out = ds.sense(frame(np.full((150, 200), 0.5)), camera(), np.random.default_rng(1)).depth_m.astype(np.float64)
    assert np.allclose(out * 1000, np.round(out * 1000), atol=1e-3)


def test_the_band_beside_a_nearer_edge_is_a_hole_on_its_left():
    z = np.full((150, 200), 0.5)
    z[:, 100:150] = 0.42
    s = DepthSensorConfig()
    hidden = ds.occluded(z, INTR.fx * s.baseline_m)
    band = INTR.fx * s.baseline_m * (1 / 0.42 - 1 / 0.5)  # the disparity's jump, in pixels: 5.7
    cols = np.nonzero(hidden[0])[0]
    assert cols.max() == 99 and len(cols) == 99 - math.floor(100 - band + ds.OCCLUSION_TOLERANCE_PX)
    assert not hidden[:, 100:].any()


def test_grazing_surfaces_and_near_ones_give_no_depth():
    v, u = np.mgrid[0:150, 0:200]
    x = (u - INTR.cx) / INTR.fx
    for tilt, holes in ((60, False), (85, True)):
        # A plane through (0, 0, 0.5) tilted about the image's y axis: z = 0.5 + tan(tilt) * X.
        t = math.tan(math.radians(tilt))
        z = 0.5 / (1 - t * x)
        z = np.where(z > 0, z, np.nan)
        mask = ds.grazing(z, frame(z), math.cos(math.radians(80)))
        centre = mask[60:90, 90:110]
        assert centre.all() if holes else not centre.any()
    near = ds.sense(frame(np.full((150, 200), 0.15)), camera(fill_holes=False), np.random.default_rng(0))
    assert np.isnan(near.depth_m).all()  # inside the 18 cm the disparity search allows


def test_dark_surfaces_give_no_depth():
    out = ds.sense(frame(np.full((150, 200), 0.5), grey=10), camera(fill_holes=False), np.random.default_rng(0))
    assert np.isnan(out.depth_m).all()


def test_holes_take_the_farther_depth_beside_them():
    z = np.array([[0.4, np.nan, np.nan, 0.6, 0.5], [np.nan, 0.3, np.nan, np.nan, np.nan], [np.nan] * 5])
    out = ds.fill_holes(z)
    np.testing.assert_array_equal(out[0], [0.4, 0.6, 0.6, 0.6, 0.5])
    np.testing.assert_array_equal(out[1], [0.3] * 5)  # one side only: that side's
    np.testing.assert_array_equal(out[2], out[1])  # a row with nothing valid: along its columns
    assert ds.fill_holes(np.full((3, 3), np.nan)).size == 9


def test_ideal_sensing_and_renders_inside_an_exposure_are_exact():
    z = np.full((150, 200), 0.5)
    assert np.array_equal(ds.sense(frame(z), camera(model="ideal"), np.random.default_rng(0)).depth_m, z)
    assert np.array_equal(ds.sense(frame(z), camera(), None).depth_m, z)
    assert np.array_equal(ds.calibration_error(DepthSensorConfig(model="ideal"), np.random.default_rng(0)), np.eye(4))


def test_calibration_error_is_drawn_per_seed_and_reported():
    s = DepthSensorConfig()
    a, b = (ds.calibration_error(s, np.random.default_rng([300, 3])) for _ in range(2))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, ds.calibration_error(s, np.random.default_rng([301, 3])))
    shown = ds.describe_error(a)
    assert 0 < max(abs(x) for x in shown["offset_mm"]) < 5 and max(abs(x) for x in shown["tilt_deg"]) < 1


def test_the_same_draws_give_the_same_bits():
    v, u = np.mgrid[0:150, 0:200]
    z = 0.45 + 0.05 * ((u // 20 + v // 20) % 2)
    a, b = (ds.sense(frame(z), camera(), np.random.default_rng(7)).depth_m for _ in range(2))
    assert np.array_equal(a, b, equal_nan=True)

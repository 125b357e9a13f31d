"""GraspVDN's labels, augmentation and decoding (Eq. 4-8, 14, 16-18)."""

import numpy as np
import pytest

from binpick.perception.graspvdn import decode
from binpick.perception.graspvdn.inputs import warp
from binpick.perception.graspvdn.labels import (
    VectorLabel,
    apply_points,
    compose,
    from_doubled,
    random_affine,
    render_maps,
    resize_matrix,
    select,
    targets,
)

MAP = (48, 64)


def _angle_mod_pi(dx, dy):
    return np.arctan2(dy, dx) % np.pi


def _same_line(a, b, tol_rad):
    d = abs(a - b) % np.pi
    return min(d, np.pi - d) < tol_rad


def test_heatmap_peaks_land_on_the_labels():
    centres = np.array([[10.0, 12.0], [40.0, 30.0], [55.0, 8.0]])
    dirs = np.array([[1.0, 0.0], [0.0, 1.0], [np.sqrt(0.5), np.sqrt(0.5)]])
    heat, _ = render_maps(centres, dirs, MAP, sigma=2.0)
    found = decode.peak_local_max(heat)
    assert len(found) == 3
    assert {tuple(rc) for rc in found} == {(12, 10), (30, 40), (8, 55)}
    assert heat.max() == pytest.approx(1.0)
    assert heat.min() >= 0.0


def test_scalarmap_is_unit_inside_disks_zero_elsewhere_and_first_come_first_served():
    sigma = 2.0
    first, second = np.array([20.0, 20.0]), np.array([24.0, 20.0])  # disks of radius 5 overlap
    heat, s = render_maps(np.stack([first, second]), np.array([[1.0, 0.0], [0.0, 1.0]]), MAP, sigma)
    norm = np.hypot(s[0], s[1])
    yy, xx = np.mgrid[0 : MAP[0], 0 : MAP[1]]
    in_any = (np.hypot(xx - first[0], yy - first[1]) <= 2 * sigma + 1) | (
        np.hypot(xx - second[0], yy - second[1]) <= 2 * sigma + 1
    )
    assert np.allclose(norm[in_any], 1.0, atol=1e-6)
    assert np.all(norm[~in_any] == 0)
    # The overlap, and even the second label's own centre, keep the first label's vector (Eq. 8).
    assert tuple(s[:, 20, 22]) == pytest.approx(tuple(s[:, 20, 20]))
    assert tuple(s[:, 20, 24]) == pytest.approx(tuple(s[:, 20, 20]))
    # Beyond the first disk the second label's own direction shows.
    dx, dy = from_doubled(s[0, 20, 28], s[1, 20, 28])
    assert _same_line(_angle_mod_pi(dx, dy), np.pi / 2, 1e-6)


def test_selection_takes_one_label_per_object_best_first():
    labels = [VectorLabel(10, 10, 1, 0, 0.5, 1), VectorLabel(12, 10, 1, 0, 0.9, 1), VectorLabel(50, 50, 0, 1, 0.7, 2)]
    chosen = select(labels)
    assert [(g.body, g.score) for g in chosen] == [(1, 0.9), (2, 0.7)]
    many = [VectorLabel(i, i, 1, 0, 1 - i / 100, i) for i in range(30)]
    assert len(select(many)) == 20


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_augmentation_moves_labels_with_the_image(seed):
    """A marker drawn at the label's centre, along its direction, lands on the warped label."""
    rng = np.random.default_rng(seed)
    image_hw, input_hw = (240, 320), (192, 256)
    u, v, phi = 150.0, 110.0, 0.6
    img = np.zeros((*image_hw, 1), np.float32)
    t = np.linspace(-12, 12, 200)
    img[np.round(v + t * np.sin(phi)).astype(int), np.round(u + t * np.cos(phi)).astype(int), 0] = 1.0
    affine = compose(random_affine(rng, input_hw, np.pi, (0.85, 1.15)), resize_matrix(image_hw, input_hw))
    warped = warp(img, affine, input_hw)[0]
    label = VectorLabel(u, v, np.cos(phi), np.sin(phi), 1.0, 0)
    heat, scalar, centres = targets([label], affine, 0.25, MAP, sigma=2.0)
    # The label's centre, taken up to the input, is where the marker's centre went.
    centre_in = apply_points(affine, [(u, v)])[0]
    ys, xs = np.nonzero(warped > 0.2)
    assert np.hypot(xs.mean() - centre_in[0], ys.mean() - centre_in[1]) < 1.5
    # The marker's direction in the warped image matches the label's warped direction.
    cov = np.cov(np.stack([xs, ys]))
    w, vecs = np.linalg.eigh(cov)
    img_dir = vecs[:, -1]
    r, c = np.unravel_index(np.argmax(heat), heat.shape)
    dx, dy = from_doubled(scalar[0, r, c], scalar[1, r, c])
    assert _same_line(_angle_mod_pi(*img_dir), _angle_mod_pi(dx, dy), np.radians(4))
    assert np.hypot(*(centres[0] - [c, r])) < 1.0


def test_encode_decode_round_trip():
    """Ground-truth labels rendered to maps decode back to the same grasps (Eq. 14, 16)."""
    image_hw, input_hw = (240, 320), (192, 256)
    labels = [
        VectorLabel(60.3, 50.7, 1.0, 0.0, 0.9, 1),
        VectorLabel(200.1, 80.4, np.cos(1.0), np.sin(1.0), 0.8, 2),
        VectorLabel(120.6, 190.2, np.cos(2.5), np.sin(2.5), 0.7, 3),
    ]
    to_input = resize_matrix(image_hw, input_hw)
    heat, scalar, _ = targets(labels, to_input, 0.25, MAP, sigma=2.0)
    from binpick.perception.graspvdn.labels import input_to_map

    found = decode.peaks(heat, scalar)
    m, u = decode.to_image(found, compose(input_to_map(0.25), to_input))
    assert len(found) == 3
    for lab in labels:
        k = int(np.argmin(np.hypot(m[:, 0] - lab.u, m[:, 1] - lab.v)))
        assert np.hypot(m[k, 0] - lab.u, m[k, 1] - lab.v) < 2.5  # a quarter of a map pixel is 1 image pixel
        assert _same_line(_angle_mod_pi(*u[k]), _angle_mod_pi(lab.du, lab.dv), np.radians(1))


def test_total_error_and_accuracy():
    truth = np.array([[10.0, 10.0], [30.0, 20.0]])
    assert decode.total_error(truth, truth.copy(), MAP) == pytest.approx(0.0)
    assert decode.total_error(truth, np.vstack([truth, [[50.0, 40.0]]]), MAP) == pytest.approx(0.1)
    assert decode.total_error(truth, truth[:1], MAP) == pytest.approx(0.0)  # e_m = 0: a miss costs nothing
    assert decode.total_error(truth, np.zeros((0, 2)), MAP) == 1.0
    assert decode.total_error(np.zeros((0, 2)), np.zeros((0, 2)), MAP) == 0.0
    assert decode.accuracy([0.0, 0.05, 0.2, 1.0]) == 0.5


def test_detection_recall_counts_each_labelled_object_once():
    from binpick.learn.graspvdn_train import TrainConfig, detected
    from binpick.perception.graspvdn.labels import input_to_map

    cfg = TrainConfig()
    hw = (480, 640)
    to_map = compose(input_to_map(cfg.model.shrink), resize_matrix(hw, cfg.model.input_hw))
    labels = [
        VectorLabel(100, 100, 1, 0, 0.9, 7),
        VectorLabel(110, 100, 1, 0, 0.8, 7),
        VectorLabel(400, 300, 0, 1, 0.9, 8),
    ]
    near_7 = apply_points(to_map, [(112, 101)])
    assert sorted(detected(labels, near_7, hw, cfg)) == [(0, 1), (1, 1)]
    assert detected(labels, np.zeros((0, 2)), hw, cfg) == [(0, 1), (0, 1)]
    assert detected([], near_7, hw, cfg) == []

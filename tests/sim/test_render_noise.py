"""Sensor noise and faults: sigma grows with z^2 as the model says, edges lose returns on their far
side, range limits hold, a seed fixes everything, and the fault knobs do what they say."""

from __future__ import annotations

import threading
from dataclasses import replace

import numpy as np
import pytest

from sim.camera import (
    KINECT_NOISE,
    NO_NOISE,
    CameraFaults,
    CameraModelError,
    DepthNoise,
    head_camera,
    wrist_camera,
)
from sim.render import render_with_labels
from sim.render_example import example_scene
from sim.render_noise import apply_depth_noise, apply_faults
from sim.render_sensor import CameraSensor, CaptureStatus

PURE_GAUSS = DepthNoise(
    sigma0_m=0.0005,
    k_per_m=0.004,
    edge_dropout_probability=0.0,
    random_dropout_probability=0.0,
    quantum_m=0.0,
)


@pytest.mark.parametrize(
    "noise",
    [
        PURE_GAUSS,
        replace(
            KINECT_NOISE,
            edge_dropout_probability=0.0,
            random_dropout_probability=0.0,
            quantum_m=0.0,
        ),
    ],
)
def test_sigma_grows_with_depth_squared(noise):
    camera = head_camera(noise=noise)
    camera = replace(camera, min_depth_m=0.1, max_depth_m=10.0)
    rng = np.random.default_rng(7)
    zs = np.array([0.5, 1.0, 1.5, 2.0, 3.0])
    sigmas = []
    for z in zs:
        out = apply_depth_noise(np.full((480, 640), z, np.float32), camera, rng)
        residual = out.astype(float) - z
        sigmas.append(residual.std())
        assert abs(residual.mean()) < 5 * residual.std() / np.sqrt(residual.size)  # unbiased
    sigmas = np.array(sigmas)
    # sigma(z) is linear in z^2: a straight-line fit recovers sigma0 and k
    k, sigma0 = np.polyfit(zs**2, sigmas, 1)
    assert k == pytest.approx(noise.k_per_m, rel=0.02)
    assert sigma0 == pytest.approx(noise.sigma0_m, abs=0.0001)
    assert sigmas[-1] / sigmas[1] == pytest.approx(
        (noise.sigma0_m + 9 * noise.k_per_m) / (noise.sigma0_m + noise.k_per_m), rel=0.02
    )


def test_noise_on_a_rendered_frame_matches_the_model_per_depth():
    camera = wrist_camera(noise=PURE_GAUSS)
    _, ideal, _ = render_with_labels(example_scene(), camera)
    noisy = apply_depth_noise(ideal, camera, np.random.default_rng(1))
    valid = (ideal > 0) & (noisy > 0)
    z, r = ideal[valid].astype(float), (noisy - ideal)[valid].astype(float)
    for lo in (0.6, 0.9, 1.2):
        band = (z >= lo) & (z < lo + 0.1)
        if band.sum() > 2000:
            expected = PURE_GAUSS.sigma_m(z[band]).mean()
            assert r[band].std() == pytest.approx(expected, rel=0.05)


def test_out_of_range_and_missing_returns_are_zero():
    camera = wrist_camera(noise=NO_NOISE)  # range 0.2 - 3.0 m
    depth = np.array([[0.0, 0.1, 0.5], [2.9, 3.5, 1.0]], np.float32)
    out = apply_depth_noise(depth, camera, np.random.default_rng(0))
    np.testing.assert_array_equal(out, np.array([[0.0, 0.0, 0.5], [2.9, 0.0, 1.0]], np.float32))


def test_edges_lose_returns_on_their_far_side():
    noise = DepthNoise(
        sigma0_m=0.0,
        k_per_m=0.0,
        edge_width_px=0,
        edge_dropout_probability=1.0,
        random_dropout_probability=0.0,
        quantum_m=0.0,
    )
    camera = wrist_camera(noise=noise)
    depth = np.full((40, 60), 1.0, np.float32)
    depth[:, :30] = 0.5  # a near object on the left
    depth[10:20, 40:45] = 1.005  # a 5 mm step, below the 10 mm jump threshold
    out = apply_depth_noise(depth, camera, np.random.default_rng(0))
    assert np.all(out[:, 30] == 0)  # far side of the silhouette
    assert np.all(out[:, 29] == 0.5)  # near side keeps its return
    assert np.all(out[:, 31:] > 0)
    wide = apply_depth_noise(
        depth,
        wrist_camera(
            noise=DepthNoise(
                sigma0_m=0.0,
                k_per_m=0.0,
                edge_width_px=2,
                edge_dropout_probability=1.0,
                random_dropout_probability=0.0,
                quantum_m=0.0,
            )
        ),
        np.random.default_rng(0),
    )
    assert np.all(wide[:, 28:33] == 0) and np.all(wide[:, 33:] > 0) and np.all(wide[:, :28] > 0)


def test_edge_dropout_probability_and_random_dropouts():
    camera = wrist_camera(
        noise=DepthNoise(
            sigma0_m=0.0,
            k_per_m=0.0,
            edge_width_px=0,
            edge_dropout_probability=0.5,
            random_dropout_probability=0.01,
            quantum_m=0.0,
        )
    )
    depth = np.full((480, 640), 1.0, np.float32)
    depth[:, ::2] = 0.5  # every odd column is the far side of an edge
    out = apply_depth_noise(depth, camera, np.random.default_rng(0))
    far_lost = np.mean(out[:, 1::2] == 0)
    near_lost = np.mean(out[:, ::2] == 0)
    assert far_lost == pytest.approx(0.5 + 0.5 * 0.01, abs=0.01)
    assert near_lost == pytest.approx(0.01, abs=0.002)


def test_depth_is_quantised_to_the_sensor_unit():
    camera = wrist_camera()  # 1 mm unit
    out = apply_depth_noise(np.full((50, 50), 0.8, np.float32), camera, np.random.default_rng(0))
    valid = out[out > 0].astype(float)
    assert np.allclose(valid * 1000, np.rint(valid * 1000), atol=1e-3)


def test_same_seed_same_noise_and_input_untouched():
    camera = wrist_camera()
    _, ideal = render_with_labels(example_scene(), camera)[:2]
    before = ideal.copy()
    a = apply_depth_noise(ideal, camera, np.random.default_rng(5))
    b = apply_depth_noise(ideal, camera, np.random.default_rng(5))
    c = apply_depth_noise(ideal, camera, np.random.default_rng(6))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    np.testing.assert_array_equal(ideal, before)


def test_noise_in_concurrent_threads_equals_serial_noise():
    camera = wrist_camera()
    depth = np.full((480, 640), 1.0, np.float32)
    serial = [apply_depth_noise(depth, camera, np.random.default_rng(s)) for s in range(6)]
    results: dict[int, np.ndarray] = {}

    def work(seeds):
        for s in seeds:
            results[s] = apply_depth_noise(depth, camera, np.random.default_rng(s))

    threads = [threading.Thread(target=work, args=(range(i, 6, 2),)) for i in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for s in range(6):
        np.testing.assert_array_equal(results[s], serial[s])


def test_sensors_with_the_same_seed_produce_the_same_frames():
    scene = example_scene()
    a, b = CameraSensor(wrist_camera()), CameraSensor(wrist_camera())
    other = CameraSensor(wrist_camera(noise=DepthNoise(seed=1)))
    for _ in range(3):
        fa, fb, fo = a.capture(scene), b.capture(scene), other.capture(scene)
        np.testing.assert_array_equal(fa.depth_m, fb.depth_m)
        np.testing.assert_array_equal(fa.color, fb.color)
        assert not np.array_equal(fa.depth_m, fo.depth_m)


def test_occluder_hides_the_cable():
    camera = wrist_camera(noise=NO_NOISE)
    scene = example_scene()
    _, _, label = render_with_labels(scene, camera)
    v, u = np.nonzero((label >= 1) & (label <= 50))  # cable segments
    vc, uc = int(np.median(v)), int(np.median(u))
    box = (uc - 40, vc - 30, uc + 40, vc + 30)
    assert (
        np.sum(
            (label[box[1] : box[3], box[0] : box[2]] >= 1)
            & (label[box[1] : box[3], box[0] : box[2]] <= 50)
        )
        > 50
    )  # cable there before
    sensor = CameraSensor(camera)
    sensor.faults = CameraFaults(occluder_px=box)
    capture = sensor.capture(scene)
    patch_color = capture.color[box[1] : box[3], box[0] : box[2]]
    assert np.all(patch_color == CameraFaults().occluder_color)  # no dark cable pixel
    assert np.all(capture.depth_m[box[1] : box[3], box[0] : box[2]] == 0)
    assert np.any(capture.depth_m[: box[1]] > 0)


def test_dropped_frames_are_reported_and_counted():
    scene = example_scene()
    sensor = CameraSensor(head_camera(faults=CameraFaults(drop_probability=1.0)))
    captures = [sensor.capture(scene) for _ in range(3)]
    assert all(c.status is CaptureStatus.DROPPED and c.depth_m is None for c in captures)
    assert sensor.frames_dropped == 3 and sensor.frames_captured == 3
    sensor.faults = CameraFaults()
    assert sensor.capture(scene).status is CaptureStatus.DELIVERED
    assert sensor.frames_dropped == 3


def test_drop_rate_matches_the_probability():
    rng = np.random.default_rng(0)
    faults = CameraFaults(drop_probability=0.3)
    color, depth = np.zeros((4, 4, 3), np.uint8), np.ones((4, 4), np.float32)
    kept = sum(apply_faults(color, depth, faults, rng) for _ in range(2000))
    assert kept / 2000 == pytest.approx(0.7, abs=0.035)  # > 3 binomial sigmas


def test_extra_noise_adds_in_quadrature_and_latency_is_reported():
    base = PURE_GAUSS
    camera = wrist_camera(noise=base, faults=CameraFaults(extra_noise_m=0.01, latency_s=0.05))
    camera = replace(camera, min_depth_m=0.01, max_depth_m=10.0)
    rng = np.random.default_rng(2)
    z = np.full((480, 640), 1.0, np.float32)
    depth = apply_depth_noise(z, camera, rng)
    assert apply_faults(np.zeros((480, 640, 3), np.uint8), depth, camera.faults, rng)
    expected = np.hypot(base.sigma_m(1.0), 0.01)
    assert (depth - z).std() == pytest.approx(expected, rel=0.02)
    assert camera.faults.latency_ns == 50_000_000


def test_bad_knobs_are_rejected():
    with pytest.raises(CameraModelError, match="drop_probability"):
        CameraFaults(drop_probability=1.5)
    with pytest.raises(CameraModelError, match="occluder_px"):
        CameraFaults(occluder_px=(10, 10, 5, 20))
    with pytest.raises(CameraModelError, match="dropout"):
        DepthNoise(edge_dropout_probability=-0.1)


IDEAL = replace(NO_NOISE)  # no sigma, no dropouts, no rounding: each extra alone


def _plane(z_m: float, shape=(120, 160)) -> np.ndarray:
    return np.full(shape, z_m, dtype=np.float32)


def test_disparity_steps_grow_with_depth_squared():
    q = 0.0016
    cam = replace(wrist_camera(), noise=replace(IDEAL, disparity_step_per_m=q))
    z = np.linspace(0.3, 2.5, 120 * 160, dtype=np.float32).reshape(120, 160)
    out = apply_depth_noise(z, cam, np.random.default_rng(0))
    inv = 1.0 / (out.astype(float) * q)  # whole steps of disparity
    np.testing.assert_allclose(inv, np.rint(inv), atol=2e-3)
    err = np.abs(out - z)
    assert np.all(err <= 0.5 * q * z.astype(float) ** 2 * 1.01 + 1e-6)  # half a step, q z^2
    far, near = z > 2.0, z < 0.6
    assert err[far].max() > 10 * err[near].max()


def test_flying_pixels_lie_between_the_two_surfaces_of_an_edge():
    z = _plane(1.0)
    z[:, :80] = 0.5  # a depth edge at column 80
    cam = replace(wrist_camera(), noise=replace(IDEAL, flying_pixel_probability=0.5))
    out = apply_depth_noise(z, cam, np.random.default_rng(1))
    changed = out != z
    cols = np.flatnonzero(changed.any(axis=0))
    assert set(cols) <= {79, 80}  # only the two columns beside the edge
    assert 0.3 < changed[:, 79:81].mean() < 0.7  # at the set probability
    assert np.all((out[changed] > 0.5) & (out[changed] < 1.0))  # between the surfaces


def test_dark_and_shiny_surfaces_lose_returns_at_their_rates():
    z = _plane(1.0)
    color = np.full(z.shape + (3,), 150, np.uint8)
    color[:40] = 10  # dark
    color[80:] = 252  # a highlight
    noise = replace(IDEAL, dark_dropout_probability=0.3, shiny_dropout_probability=0.8)
    out = apply_depth_noise(
        z, replace(wrist_camera(), noise=noise), np.random.default_rng(2), color
    )
    lost = out == 0
    assert 0.25 < lost[:40].mean() < 0.35
    assert lost[40:80].mean() == 0.0
    assert 0.75 < lost[80:].mean() < 0.85
    # without the colour image (or with the knobs off) nothing is lost
    assert (apply_depth_noise(z, replace(wrist_camera(), noise=noise), np.random.default_rng(2))
            > 0).all()  # fmt: skip


def test_a_colour_image_of_another_size_is_refused():
    noise = replace(IDEAL, dark_dropout_probability=0.3)
    with pytest.raises(ValueError, match="colour image"):
        apply_depth_noise(
            _plane(1.0), replace(wrist_camera(), noise=noise), np.random.default_rng(0),
            np.zeros((10, 10, 3), np.uint8),
        )  # fmt: skip

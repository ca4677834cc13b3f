"""objctrl.geometry: projectors against pinv, rotation helpers against scipy."""

import jax
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from objctrl import geometry

pytestmark = pytest.mark.smoke  # fast: the smoke tier runs it first


def test_nullspace_projector_equals_pinv_form_for_any_mask_and_rank():
    rng = np.random.default_rng(0)
    rows = rng.normal(size=(2000, 3, 3)).astype(np.float32)
    rows[::3, 2] = rows[::3, 0] * -2.0  # linearly dependent rows
    rows[1::5, 1] = 0.0  # zero rows
    valid = rng.uniform(size=(2000, 3)) < 0.7
    projectors = jax.jit(jax.vmap(geometry.nullspace_projector))(rows, valid)
    for n, u, m in zip(projectors, rows.astype(np.float64), valid):
        u = u[m]
        expected = np.eye(3) - np.linalg.pinv(u) @ u if len(u) else np.eye(3)
        np.testing.assert_allclose(n, expected, atol=2e-5)


def test_axis_projector_is_idempotent_and_projects_onto_the_axis():
    u = np.array([0.6, 0.0, 0.8], np.float32)
    p = np.asarray(geometry.axis_projector(u))
    np.testing.assert_allclose(p @ p, p, atol=1e-6)
    np.testing.assert_allclose(p @ np.array([1.0, 2.0, 3.0]), u * (0.6 + 2.4), rtol=1e-6)


def test_rotation_helpers_agree_with_scipy():
    rng = np.random.default_rng(1)
    rotvecs = rng.normal(size=(500, 3)) * rng.uniform(0, 1, (500, 1))
    rotvecs[:5] = 0.0
    rotvecs[5:10] *= 1e-7
    a, b = rotvecs.astype(np.float32), rotvecs[::-1].astype(np.float32)
    np.testing.assert_allclose(jax.vmap(geometry.axis_angle_to_matrix)(a),
                               Rotation.from_rotvec(rotvecs).as_matrix(), atol=1e-6)
    composed = jax.vmap(geometry.compose_axis_angles)(a, b)
    expected = (Rotation.from_rotvec(rotvecs[::-1]) * Rotation.from_rotvec(rotvecs)).as_rotvec()
    np.testing.assert_allclose(composed, expected, atol=2e-6)


def test_rotation_between_turns_a_onto_b_including_antiparallel():
    rng = np.random.default_rng(2)
    a = rng.normal(size=(300, 3))
    b = rng.normal(size=(300, 3))
    b[:10] = -a[:10]  # antiparallel: a half-turn about a perpendicular axis
    a, b = a / np.linalg.norm(a, axis=1, keepdims=True), b / np.linalg.norm(b, axis=1, keepdims=True)
    rotvec = jax.vmap(geometry.rotation_between)(a.astype(np.float32), b.astype(np.float32))
    turned = np.einsum("bij,bj->bi", Rotation.from_rotvec(np.asarray(rotvec, np.float64)).as_matrix(), a)
    np.testing.assert_allclose(turned, b, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(rotvec[:10], axis=1), np.pi, rtol=1e-6)


def test_clip_norm_caps_length_and_keeps_direction():
    v = np.array([[3.0, 4.0, 0.0], [0.3, 0.4, 0.0], [0.0, 0.0, 0.0]], np.float32)
    np.testing.assert_allclose(geometry.clip_norm(v, np.float32(1.0)),
                               [[0.6, 0.8, 0.0], [0.3, 0.4, 0.0], [0.0, 0.0, 0.0]], rtol=1e-6)

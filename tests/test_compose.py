"""objctrl.compose against an independent float64 transcription, and its properties."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from objctrl import geometry
from objctrl.compose import compose, init_integrals
from objctrl.controllers import FORCE, NULL, POSITION, ROTATION
from tests import reference_compose
from experiments.speed.banks import random_batch
from tests.banks import row

pytestmark = pytest.mark.smoke  # fast: the smoke tier runs it first

BATCH, N_CONTROLLERS = 4096, 40
COMPOSE = jax.jit(jax.vmap(compose))  # one compiled program shared by every test here


@pytest.fixture(scope="module")
def generic():
    inputs = random_batch(np.random.default_rng(0), BATCH, N_CONTROLLERS)
    return inputs, jax.device_get(COMPOSE(*inputs))


@pytest.fixture(scope="module")
def degenerate():
    inputs = random_batch(np.random.default_rng(1), BATCH, N_CONTROLLERS, degenerate=True)
    return inputs, jax.device_get(COMPOSE(*inputs))


def _reference(inputs, i):
    bank, order, ee, carry = inputs
    ee_i, carry_i = row(ee, i), row(carry, i)
    return reference_compose.compose(row(bank, i), order[i], ee_i["position"], ee_i["rotation"],
                                     ee_i["force"], carry_i["force_integral"],
                                     carry_i["slot_controller"])


def _assert_close(actual, expected, what, rtol=1e-5):
    scale = max(1.0, float(np.abs(expected).max()))
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale, err_msg=what)


def test_matches_numpy_pinv_transcription(generic):
    inputs, (delta, carry, info) = generic
    for i in range(BATCH):
        ref_delta, ref_terms, ref_integral = _reference(inputs, i)
        _assert_close(delta[i, :3], ref_delta[:3], f"translation of batch row {i}")
        _assert_close(info.translation_terms[i], ref_terms, f"terms of batch row {i}")
        _assert_close(carry.force_integral[i], ref_integral, f"integral of batch row {i}")
        _assert_close(delta[i, 3:], ref_delta[3:], f"rotation of batch row {i}", rtol=2e-5)


def test_translation_matches_reference_on_degenerate_axes(degenerate):
    inputs, (delta, _, info) = degenerate
    for i in range(0, BATCH, 7):
        ref_delta, ref_terms, _ = _reference(inputs, i)
        _assert_close(delta[i, :3], ref_delta[:3], f"translation of batch row {i}")
        _assert_close(info.translation_terms[i], ref_terms, f"terms of batch row {i}")


@pytest.mark.parametrize("which", ["generic", "degenerate"])
def test_lower_priority_never_moves_along_higher_priority_axes(which, request):
    (bank, order, _, _), (_, _, info) = request.getfixturevalue(which)
    kinds = np.take_along_axis(bank.kind, order, 1)
    axes = np.take_along_axis(bank.axis, order[..., None], 1)
    is_translation = (kinds == POSITION) | (kinds == FORCE)
    for high in range(3):
        for low in range(high + 1, 3):
            along = np.einsum("bi,bi->b", info.translation_terms[:, low], axes[:, high])
            along = np.where(is_translation[:, high], along, 0.0)
            assert np.abs(along).max() < 1e-5, (high, low)


def test_higher_priority_rotation_axis_ends_where_it_alone_would(generic):
    (bank, order, ee, carry), (delta, _, _) = generic
    kinds = np.take_along_axis(bank.kind, order, 1)
    first_rotation = np.argmax(kinds == ROTATION, axis=1)
    two_rotations = (kinds == ROTATION).sum(1) >= 2
    alone_order = np.zeros_like(order)  # the first rotation row, then null controllers
    alone_order[:, 0] = order[np.arange(BATCH), first_rotation]
    alone, _, _ = jax.device_get(COMPOSE(bank, alone_order, ee, carry))
    axis0 = np.einsum("bij,bj->bi", ee.rotation,
                      bank.axis[np.arange(BATCH), alone_order[:, 0]])
    rotate = jax.vmap(geometry.axis_angle_to_matrix)
    end_composed = np.einsum("bij,bj->bi", rotate(delta[:, 3:]), axis0)
    end_alone = np.einsum("bij,bj->bi", rotate(alone[:, 3:]), axis0)
    assert two_rotations.sum() > 100
    np.testing.assert_allclose(end_composed[two_rotations], end_alone[two_rotations], atol=2e-5)


@pytest.mark.parametrize("which", ["generic", "degenerate"])
def test_each_contribution_within_its_cap(which, request):
    (bank, order, _, carry), (_, new_carry, info) = request.getfixturevalue(which)
    rows = np.arange(BATCH)[:, None]
    cap, k_i = bank.cap[rows, order], bank.integral_gain[rows, order]
    bound = cap + k_i * np.linalg.norm(new_carry.force_integral, axis=-1)
    assert np.all(np.linalg.norm(info.translation_terms, axis=-1) <= bound * (1 + 1e-5) + 1e-6)
    no_integral = k_i == 0
    assert np.all(np.linalg.norm(info.translation_terms, axis=-1)[no_integral]
                  <= cap[no_integral] * (1 + 1e-5) + 1e-6)
    kinds = bank.kind[rows, order]
    rotation_caps = np.where(kinds == ROTATION, cap, 0.0).max(1)
    assert np.all(np.linalg.norm(info.rotation_terms, axis=-1).max(1) <= rotation_caps + 1e-5)
    assert np.all(np.abs(new_carry.force_integral) <= 1000.0)


@pytest.mark.parametrize("which", ["generic", "degenerate"])
def test_outputs_are_finite(which, request):
    _, outputs = request.getfixturevalue(which)
    for leaf in jax.tree.leaves(outputs):
        assert np.all(np.isfinite(np.asarray(leaf, np.float64)))


def test_gradients_are_finite_on_degenerate_inputs(degenerate):
    (bank, order, ee, carry), _ = degenerate

    def loss(bank, ee):
        delta, new_carry, _ = jax.vmap(compose)(bank, order, ee, carry)
        return jnp.sum(delta ** 2) + jnp.sum(new_carry.force_integral)

    grads = jax.jit(jax.grad(loss, argnums=(0, 1), allow_int=True))(bank, ee)
    for leaf in jax.tree.leaves(grads):
        if np.asarray(leaf).dtype.kind == "f":
            assert np.all(np.isfinite(leaf))


def test_exactly_degenerate_single_cases_are_finite_with_finite_gradients():
    from objctrl import controllers as C
    ee = C.EndEffectorState(position=jnp.zeros(3), rotation=jnp.eye(3), force=jnp.zeros(3))
    x = jnp.array([1.0, 0.0, 0.0])
    bank = C.concatenate([
        C.null(),
        C.position_along_error(ee.position, ee.position, 1.0, 1.0),  # zero error, zero axis
        C.no_movement_along_axis(x, ee.position, 1.0, 1.0),
        C.position_along_axis(2 * x, x, 1.0, 1.0),  # identical axis
        C.position_along_axis(-2 * x, -x, 1.0, 1.0),  # antiparallel axis
        C.force_along_axis(0.0, x, 1.0, 0.5, 1e-4),  # zero force target, zero force
        C.rotation_align(-x, x, 1.0, np.pi / 2),  # antiparallel rotation target
        C.rotation_align(x, x, 1.0, np.pi / 2),  # already aligned
    ])
    orders = jnp.array([[1, 2, 3], [2, 3, 4], [3, 4, 5], [6, 7, 0], [7, 6, 6], [5, 5, 0],
                        [0, 0, 0]])

    def total(position, force):
        state = ee.replace(position=position, force=force)
        deltas = jax.vmap(lambda o: compose(bank, o, state, init_integrals())[0])(orders)
        return jnp.sum(deltas), deltas

    (_, deltas), grads = jax.value_and_grad(total, argnums=(0, 1), has_aux=True)(
        ee.position, ee.force)
    assert np.all(np.isfinite(deltas)) and all(np.all(np.isfinite(g)) for g in grads)
    np.testing.assert_allclose(deltas[0], 0.0, atol=1e-7)  # nothing to do: zero delta
    np.testing.assert_allclose(deltas[1, :3], 0.0, atol=1e-7)  # x locked by priority 0
    np.testing.assert_allclose(np.linalg.norm(deltas[3, 3:]), np.pi / 2, rtol=1e-5)  # capped


def test_repeated_selection_is_reported(generic):
    (bank, order, _, _), (_, _, info) = generic
    kinds = np.take_along_axis(bank.kind, order, 1)
    expected = [any(order[b, i] == order[b, j] and kinds[b, i] != NULL
                    for i in range(3) for j in range(i + 1, 3)) for b in range(BATCH)]
    np.testing.assert_array_equal(info.repeated_selection, expected)
    assert 0 < np.sum(expected) < BATCH


def test_force_integral_accumulates_per_slot_and_resets_on_change():
    from objctrl import controllers as C
    z = jnp.array([0.0, 0.0, 1.0])
    bank = C.concatenate([C.null(), C.force_along_axis(20.0, -z, 1.0, 1e-4, 1e-4)])
    ee = C.EndEffectorState(position=jnp.zeros(3), rotation=jnp.eye(3), force=jnp.zeros(3))
    carry = init_integrals()
    for _ in range(3):
        _, carry, _ = compose(bank, jnp.array([1, 0, 0]), ee, carry)
    np.testing.assert_allclose(carry.force_integral[0], [0, 0, -60.0], rtol=1e-6)
    _, carry, _ = compose(bank, jnp.array([0, 1, 0]), ee, carry)  # slot 1 is new
    np.testing.assert_allclose(carry.force_integral[1], [0, 0, -20.0], rtol=1e-6)
    np.testing.assert_allclose(carry.force_integral[0], 0.0)

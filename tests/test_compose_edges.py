"""objctrl.compose at its geometric edges: the paper's priority property holds exactly and
every gradient is finite, at exactly and nearly degenerate inputs (section 3.2, eqs. 1-7).

The regression tests named `test_repro_*` are the five defects found on main at 47da8dc,
each with its minimal input and the value it must now give."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from objctrl import controllers as C
from objctrl import geometry
from objctrl.compose import compose, init_integrals
from tests import reference_compose
from experiments.speed.banks import random_batch
from tests.banks import row

pytestmark = pytest.mark.smoke  # fast: the smoke tier runs it first

INF = np.inf
E_X, E_Y, E_Z = np.eye(3, dtype=np.float32)
PLANAR = np.diag([0.0, 0.0, 1.0]).astype(np.float32)  # the block turns about z only
ALL_AXES = np.eye(3, dtype=np.float32)  # a 6-DoF arm (the same as turnable=None)

# One compiled program per form, shared by every test here: batched banks, orders, states.
COMPOSE = jax.jit(jax.vmap(lambda bank, order, ee: compose(bank, order, ee, init_integrals())))
COMPOSE_TERM = jax.jit(jax.vmap(compose, in_axes=(0, 0, 0, 0, None, None)), static_argnums=5)


def stack(trees):
    """One batched tree of equally shaped trees (stacked on the host: one transfer a leaf)."""
    return jax.tree.map(lambda *leaves: jnp.asarray(np.stack(leaves)), *trees)


def f32(a):
    """`a` as float32: a NumPy array for host values (cheap to build by the thousand), a
    JAX array for traced ones."""
    return a.astype(jnp.float32) if isinstance(a, jax.Array) else np.asarray(a, np.float32)


def state(rotation=np.eye(3), position=np.zeros(3), force=np.zeros(3), turnable=ALL_AXES):
    return C.EndEffectorState(position=f32(position), rotation=f32(rotation), force=f32(force),
                              turnable=f32(turnable))


def unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


def turn(v, axis, angle):
    """v rotated by `angle` about the unit `axis` (float64)."""
    return Rotation.from_rotvec(angle * unit(axis)).apply(v)


@jax.jit
def two_rotations(target0, axis0, target1, axis1, cap=INF):
    """A bank [ROT 0, ROT 1, null] with unit gains and one cap (compiled once: the edge
    tests build it a thousand times)."""
    return C.concatenate([C.rotation_align(target0, axis0, 1.0, cap),
                          C.rotation_align(target1, axis1, 1.0, cap), C.null()])


@jax.jit
def three_positions(targets, axes, cap):
    """A bank of three position rows (targets and axes (3, 3)) with unit gains, one cap."""
    return C.concatenate([C.position_along_axis(targets[k], axes[k], 1.0, cap)
                          for k in range(3)])


@jax.jit
@jax.vmap
def axis_ends(delta_r, axis):
    """Where each rotation `delta_r` (axis-angle) takes its `axis`."""
    return geometry.axis_angle_to_matrix(delta_r) @ axis


def axis_end(delta_r, axis):
    """Where the rotation `delta_r` (axis-angle) takes `axis`."""
    return np.asarray(axis_ends(f32(delta_r)[None], f32(axis)[None]))[0]


def assert_first_rotation_unchanged(banks, states, atol=1e-5):
    """Composed with the second rotation row, a0 = R_c u^0 ends where the first row alone
    (order [0, 2, 2]) sends it."""
    n = len(banks)
    banks, states = stack(banks), stack(states)
    both = np.asarray(COMPOSE(banks, jnp.tile(jnp.array([0, 1, 2]), (n, 1)), states)[0])
    alone = np.asarray(COMPOSE(banks, jnp.tile(jnp.array([0, 2, 2]), (n, 1)), states)[0])
    rotations = np.asarray(states.rotation, np.float64)
    a0 = np.einsum("bij,bj->bi", rotations, np.asarray(banks.axis[:, 0], np.float64))
    a0 /= np.linalg.norm(a0, axis=1, keepdims=True)
    ends_both = np.asarray(axis_ends(both[:, 3:], f32(a0)), np.float64)
    ends_alone = np.asarray(axis_ends(alone[:, 3:], f32(a0)), np.float64)
    error = np.linalg.norm(ends_both - ends_alone, axis=1)
    assert error.max() < atol, (error.max(), int(error.argmax()))
    return both, alone


# ---- rotation priority (eqs. 5-7) ---------------------------------------------------------
def rotation_edge_cases(rng):
    """(banks, states) in 3D: random second rows, exactly and nearly antiparallel projected
    vectors, and the second axis or target exactly or nearly along a0."""
    banks, states = [], []
    offsets = [0.0] + list(np.logspace(-7, -1, 13))
    for case in range(600):
        rotation = Rotation.random(random_state=rng.integers(1 << 30)).as_matrix()
        u0 = unit(rng.normal(size=3))
        a0 = rotation @ u0
        w = unit(np.cross(a0, rng.normal(size=3)))  # a direction normal to a0
        kind = case % 5
        eps = offsets[case % len(offsets)] * rng.choice([-1.0, 1.0])
        lift = lambda v: unit(v + rng.uniform(-2, 2) * a0)  # same projection, off the plane
        if kind == 0:  # generic
            current1, target1 = unit(rng.normal(size=3)), unit(rng.normal(size=3))
        elif kind == 1:  # projections (nearly) antiparallel
            current1, target1 = lift(w), lift(turn(-w, a0, eps))
        elif kind == 2:  # second axis (nearly) along a0
            current1, target1 = turn(a0, w, eps) * rng.choice([-1, 1]), unit(rng.normal(size=3))
        elif kind == 3:  # second target (nearly) along a0
            current1, target1 = unit(rng.normal(size=3)), turn(a0, w, eps) * rng.choice([-1, 1])
        else:  # projections (nearly) parallel
            current1, target1 = lift(w), lift(turn(w, a0, eps))
        banks.append(two_rotations(unit(rng.normal(size=3)), u0, target1,
                                   rotation.T @ current1, cap=rng.choice([INF, 0.5, np.pi / 2])))
        states.append(state(rotation))
    return banks, states


def test_highest_priority_rotation_axis_ends_where_it_alone_would_at_every_edge():
    banks, states = rotation_edge_cases(np.random.default_rng(0))
    both, _ = assert_first_rotation_unchanged(banks, states)
    assert np.all(np.isfinite(both))


def test_planar_second_rotation_never_changes_the_first_ones_yaw():
    """For the block (turns about z only; rotation axes in the plane) the composed yaw is
    the first rotation row's alone, for every yaw and second row, including yaw 0."""
    banks, states = [], []
    yaw_rotations = {yaw: np.asarray(geometry.planar_rotation(jnp.float32(yaw)))
                     for yaw in [0.0, 0.3, -1.2, 2.9]}
    for yaw, phi, psi, (axis0, axis1) in itertools.product(
            [0.0, 0.3, -1.2, 2.9], np.linspace(-np.pi, np.pi, 9), np.linspace(0, 2 * np.pi, 7),
            [(E_X, E_Y), (E_X, E_X), (E_Y, E_X), (E_Y, E_Y)]):
        planar = lambda angle: np.array([np.cos(angle), np.sin(angle), 0.0])
        cap = [INF, np.pi / 2, np.radians(120)][len(banks) % 3]
        banks.append(two_rotations(planar(phi), axis0, planar(psi), axis1, cap))
        states.append(state(yaw_rotations[yaw], turnable=PLANAR))
    both, alone = assert_first_rotation_unchanged(banks, states, atol=1e-6)
    np.testing.assert_allclose(both[:, 5], alone[:, 5], atol=1e-6)
    np.testing.assert_allclose(both[:, 3:5], 0.0, atol=1e-6)


# ---- translation priority (eqs. 1-4) ------------------------------------------------------
def test_lower_priority_translation_is_orthogonal_to_nearly_parallel_higher_axes():
    rng = np.random.default_rng(1)
    banks, states = [], []
    for case in range(400):
        u0 = unit(rng.normal(size=3))
        apart = 10.0 ** rng.uniform(-4, 0)
        u1 = turn(u0, np.cross(u0, rng.normal(size=3)), apart) * rng.choice([-1, 1])
        u2 = unit(rng.normal(size=3)) if case % 2 else turn(u1, rng.normal(size=3), apart)
        x_c = rng.normal(size=3)
        targets = x_c + rng.normal(size=(3, 3)) * 3
        cap = rng.choice([INF, 0.5])
        banks.append(three_positions(targets, np.stack([u0, u1, u2]), cap))
        states.append(state(position=x_c))
    banks, states = stack(banks), stack(states)
    _, _, info = COMPOSE(banks, jnp.tile(jnp.arange(3), (len(banks.kind), 1)), states)
    terms, axes = np.asarray(info.translation_terms), np.asarray(banks.axis, np.float64)
    for high, low in ((0, 1), (0, 2), (1, 2)):
        along = np.abs(np.einsum("bi,bi->b", terms[:, low], axes[:, high]))
        assert along.max() < 1e-5, (high, low, along.max())


def test_both_cap_stages_match_the_float64_transcription():
    inputs = random_batch(np.random.default_rng(2), 512, 20)
    bank, order, ee, carry = inputs
    for cap_stage in ("error", "term"):
        delta, _, info = jax.device_get(COMPOSE_TERM(bank, order, ee, carry, 1000.0, cap_stage))
        for i in range(0, 512, 3):
            ee_i, carry_i = row(ee, i), row(carry, i)
            ref_delta, ref_terms, _ = reference_compose.compose(
                row(bank, i), order[i], ee_i["position"], ee_i["rotation"], ee_i["force"],
                carry_i["force_integral"], carry_i["slot_controller"], cap_stage=cap_stage)
            scale = max(1.0, float(np.abs(ref_terms).max()))
            np.testing.assert_allclose(info.translation_terms[i], ref_terms, rtol=1e-5,
                                       atol=1e-5 * scale, err_msg=f"{cap_stage}, row {i}")
            np.testing.assert_allclose(delta[i, :3], ref_delta[:3], rtol=1e-5,
                                       atol=1e-5 * scale, err_msg=f"{cap_stage}, row {i}")


def test_cap_stages_differ_where_a_lower_error_lies_along_a_higher_axis():
    """Cap 0.5, a lower-priority error of 2.027 at sin a = 0.148 off the higher axis:
    capping the error first leaves 0.5 sin a = 0.074; capping the projected term, 0.3."""
    angle = np.arcsin(0.148)
    u1 = np.array([np.cos(angle), np.sin(angle), 0.0])
    bank = C.concatenate([C.null(), C.position_along_axis(np.zeros(3), E_X, 1.0, 0.5),
                          C.position_along_axis(2.027 * u1, u1, 1.0, 0.5)])
    ee, order = state(), jnp.array([1, 2, 0])
    expected = {"error": 0.5 * 0.148, "term": min(2.027 * 0.148, 0.5)}
    for cap_stage, value in expected.items():
        _, _, info = compose(bank, order, ee, init_integrals(), cap_stage=cap_stage)
        np.testing.assert_allclose(np.linalg.norm(info.translation_terms[1]), value, rtol=1e-5)
    with pytest.raises(ValueError, match="cap_stage"):
        compose(bank, order, ee, init_integrals(), cap_stage="after")


# ---- finite gradients ---------------------------------------------------------------------
def degenerate_bank():
    """Rows whose targets or axes are zero, aligned, antiparallel or along one another."""
    zero = np.zeros(3)
    return C.concatenate([
        C.null(),
        C.position_along_axis(zero, E_X, 1.0, INF),  # zero target, unit axis
        C.force_along_axis(0.0, E_X, 1.0, INF, 1e-4),  # zero force target
        C.rotation_align(E_Y, E_X, 1.0, INF),
        C.rotation_align(E_X, E_X, 1.0, np.pi / 2),  # already aligned
        C.rotation_align(-E_X, E_X, 1.0, np.pi / 2),  # antiparallel
        C.position_along_error(zero, zero, 1.0, 1.0),  # zero error: zero axis
        C.position_along_axis(E_X, zero, 1.0, 0.5),  # zero axis, non-zero target
        C.rotation_align(zero, E_Z, 1.0, INF),  # zero target
        C.rotation_align(E_X, E_Y, 1.0, INF),  # target along another row's axis
        C.position_along_axis(E_X, E_X + 1e-6 * E_Y, 1.0, INF),  # nearly repeats row 1's axis
    ])


def degenerate_loss(floats, rotation, position, force, integral, turnable, order):
    """A sum of squares of everything `compose` returns for the degenerate bank's rows
    `floats` (target, axis, gain, cap, integral_gain) at one state and order."""
    ee = state(rotation, position, force, turnable)
    carry = init_integrals().replace(force_integral=integral,
                                     slot_controller=jnp.asarray(order, jnp.int32))
    delta, new_carry, info = compose(degenerate_bank().replace(**floats), order, ee, carry)
    return (jnp.sum(delta ** 2) + jnp.sum(new_carry.force_integral)
            + jnp.sum(info.translation_terms ** 2) + jnp.sum(info.rotation_terms ** 2))


# Every order at once; one program for both robots (the turnable axes are an input).
DEGENERATE_GRADS = jax.jit(jax.vmap(jax.grad(degenerate_loss, argnums=(0, 1, 2, 3, 4)),
                                    in_axes=(None,) * 6 + (0,)))


@pytest.mark.parametrize("turnable", [ALL_AXES, PLANAR], ids=["3d", "planar"])
def test_gradients_are_finite_for_every_selection(turnable):
    bank = degenerate_bank()
    orders = jnp.array(list(itertools.product(range(len(bank.kind)), repeat=3)))
    floats = {k: getattr(bank, k) for k in ("target", "axis", "gain", "cap", "integral_gain")}
    for rotation in (np.eye(3), Rotation.from_rotvec([0.3, -1.1, 0.4]).as_matrix()):
        grads = DEGENERATE_GRADS(floats, jnp.asarray(rotation, jnp.float32),
                                 jnp.array([0.5, 0.0, 0.0]), jnp.zeros(3),
                                 jnp.full((3, 3), 7.0), jnp.asarray(turnable), orders)
        for leaf in jax.tree.leaves(grads):
            assert np.all(np.isfinite(leaf)), np.argwhere(~np.isfinite(np.asarray(leaf)))[:3]


# ---- the five defects found at 47da8dc, as regressions ------------------------------------
def test_repro_1_antiparallel_projection_turns_about_the_first_axis():
    """ROT(u = e_x, r_d = e_x), ROT(u = e_z, r_d = -e_z): a half-turn about a0 = e_x, which
    stays at e_x (it was turned to -e_x)."""
    bank = two_rotations(E_X, E_X, -E_Z, E_Z)
    delta, _, _ = compose(bank, jnp.array([0, 1, 2]), state(), init_integrals())
    np.testing.assert_allclose(np.abs(delta[3:]), [np.pi, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(axis_end(delta[3:], E_X), E_X, atol=1e-6)


@pytest.mark.parametrize("yaw", [0.3, 0.0])
@pytest.mark.parametrize("cap_deg", [None, 90.0, 120.0])
def test_repro_2_block_second_rotation_keeps_the_first_ones_yaw(yaw, cap_deg):
    """Yaw 0.3, rotation_align((cos .8, sin .8, 0), e_x), then rotation_align((cos phi,
    sin phi, 0), e_y), phi = 0.3 + 3 pi / 2 + 0.4: the yaw command is the first alone's,
    0.5 (it was 0.000, 0.392 and 0.301; -2.342 at yaw 0)."""
    cap = INF if cap_deg is None else np.radians(cap_deg)
    phi = 0.3 + 3 * np.pi / 2 + 0.4
    bank = two_rotations([np.cos(0.8), np.sin(0.8), 0.0], E_X,
                         [np.cos(phi), np.sin(phi), 0.0], E_Y, cap)
    ee = state(geometry.planar_rotation(jnp.float32(yaw)), turnable=PLANAR)
    delta, _, _ = compose(bank, jnp.array([0, 1, 2]), ee, init_integrals())
    np.testing.assert_allclose(delta[5], min(0.8 - yaw, cap), atol=1e-6)
    np.testing.assert_allclose(delta[3:5], 0.0, atol=1e-7)


@pytest.mark.parametrize("bank, order", [
    (C.position_along_axis(np.zeros(3), E_X, 1.0, INF), [0, 0, 0]),
    (C.force_along_axis(0.0, E_X, 1.0, INF, 0.0), [0, 0, 0]),
    (C.rotation_align(E_Y, E_X, 1.0, INF), [0, 0, 0]),
], ids=["position-zero-target", "force-zero-target", "rotation-in-every-slot"])
def test_repro_3_gradients_finite(bank, order):
    def loss(rotation, target, axis):
        ee = state(rotation, position=[0.5, 0.0, 0.0], turnable=ALL_AXES)
        delta, _, _ = compose(bank.replace(target=target, axis=axis), jnp.array(order), ee,
                              init_integrals())
        return jnp.sum(delta ** 2)

    grads = jax.grad(loss, argnums=(0, 1, 2))(jnp.eye(3), bank.target, bank.axis)
    assert all(np.all(np.isfinite(g)) for g in grads)


def test_repro_4_non_unit_axes_are_normalised():
    """POS with u = 2 e_x, x_d = e_x, x_c = 0 gives (1, 0, 0) (it gave (4, 0, 0)); a
    non-unit first rotation axis keeps priority."""
    bank = C.ControllerBank(kind=jnp.array([C.POSITION]), target=jnp.array([E_X]),
                            axis=jnp.array([2 * E_X]), gain=jnp.ones(1),
                            cap=jnp.full(1, INF), integral_gain=jnp.zeros(1))
    delta, _, _ = compose(bank, jnp.array([0, 0, 0]), state(), init_integrals())
    np.testing.assert_allclose(delta, [1, 0, 0, 0, 0, 0], atol=1e-7)
    rotations = two_rotations(E_Y, E_X, E_Z, E_Y)
    rotations = rotations.replace(axis=rotations.axis.at[0].multiply(3.0))
    assert_first_rotation_unchanged([rotations], [state()], atol=1e-6)


@pytest.mark.parametrize("apart", [2e-5, 1e-4, 1e-3, 1e-2])
def test_repro_5_nearly_parallel_axes_stay_orthogonal(apart):
    """256 random pairs of translation axes `apart` rad apart: the basis is orthonormal to
    1e-6 (one Gram-Schmidt pass left 1.5e-2 at 2e-5 rad, 2.9e-5 at 1e-2)."""
    rng = np.random.default_rng(3)
    u0 = rng.normal(size=(256, 3))
    u0 /= np.linalg.norm(u0, axis=1, keepdims=True)
    normal = np.cross(u0, rng.normal(size=(256, 3)))
    u1 = Rotation.from_rotvec(apart * normal / np.linalg.norm(normal, axis=1, keepdims=True)
                              ).apply(u0)
    rows = jnp.asarray(np.stack([u0, u1], 1), jnp.float32)
    basis = np.asarray(jax.vmap(geometry.orthonormal_basis)(rows, jnp.ones((256, 2), bool)))
    assert np.abs(np.einsum("bi,bi->b", basis[:, 0], basis[:, 1])).max() < 1e-6
    np.testing.assert_allclose(np.linalg.norm(basis, axis=-1), 1.0, atol=1e-6)

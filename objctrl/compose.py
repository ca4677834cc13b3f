"""Priority composition of controllers by nullspace projection (paper section 3.2, A.2-A.3).

`compose(bank, order, ee, slots)` is the one function every task and action space uses:
it gathers the selected rows in priority order and returns the 6D delta target
(translation, then axis-angle rotation, world frame) that task-space impedance executes.
Axes and rotation targets are normalised as they are gathered: the paper's u and r_d are
unit vectors, and P(u) = u u^T is a projector only for those.

Translation (eqs. 1-4 with A.2-A.3): for slot i, with N_i = N([u^0..u^{i-1}]) over the
position and force rows above it and delta^i = delta_x (position) or delta_f (force),
    cap_stage "error": Delta_x^i = N_i clip(K delta^i, D) + N_i K_I integral^i
    cap_stage "term":  Delta_x^i = clip(N_i K delta^i, D) + N_i K_I integral^i.
"error" caps each controller's own error before projection, as the original
experiments' implementation did and our default; "term" caps the
projected term, appendix A.3 as written. In both the force integral is bounded by its own
clip instead of D_f, which on the Franka tasks (D_f = 1e-4 m) would silence it.
Rotation (eqs. 5-7): only the two highest-priority rotation rows act. With a0 = R_c u^0,
    Delta_R^0 = clip(K delta_R(r_d^0, u^0, R_c), D),
    Delta_R^1 = clip(K theta a0, D),  theta = the signed angle about a0 that turns
                N([a0]) R_c u^1 onto N([a0]) r_d^1 (eq. 6's delta_R of the projected vectors),
and Delta_R applies Delta_R^1 first, then Delta_R^0 (eq. 7). Delta_R^1 turns about a0
itself, so the higher-priority axis ends exactly where Delta_R^0 alone takes it, the
projected vectors antiparallel included (a half-turn about a0). Where the robot cannot turn
about a0 (`EndEffectorState.turnable`; the planar block turns about z only, and its
rotation axes lie in the plane) the second rotation row contributes nothing: any rotation
it could execute would move a0.
"""

from __future__ import annotations

import flax.struct
import jax
import jax.numpy as jnp

from objctrl import geometry
from objctrl.controllers import FORCE, NULL, POSITION, ROTATION, ControllerBank, \
    EndEffectorState, translation_error

NUM_SLOTS = 3  # N_c of the paper: at most 3 translation and 2 rotation controllers
MAX_ROTATION_SLOTS = 2
INTEGRAL_LIMIT = 1000.0  # clip of the accumulated force error (original implementation)
CAP_STAGES = ("error", "term")  # where D_x / D_f apply: before or after projection


@flax.struct.dataclass
class SlotIntegrals:
    """State carried between control steps: the force integral of each priority slot.

    A slot's integral belongs to the controller that filled it; it restarts from zero when
    a different controller takes the slot (appendix A.2).
    """

    force_integral: jnp.ndarray  # (num_slots, 3)
    slot_controller: jnp.ndarray  # (num_slots,) int32, -1 before the first step


@flax.struct.dataclass
class CompositionInfo:
    """Per-slot terms of the composition, for tests, rewards and visualisation."""

    translation_terms: jnp.ndarray  # (num_slots, 3): Delta_x^i after projection
    rotation_terms: jnp.ndarray  # (2, 3): Delta_R^0 and Delta_R^1
    repeated_selection: jnp.ndarray  # bool: a non-null controller was selected twice


def init_integrals(num_slots: int = NUM_SLOTS) -> SlotIntegrals:
    """Zero integrals, no controller in any slot."""
    return SlotIntegrals(force_integral=jnp.zeros((num_slots, 3), jnp.float32),
                         slot_controller=jnp.full((num_slots,), -1, jnp.int32))


def is_repeated_selection(bank: ControllerBank, order: jnp.ndarray) -> jnp.ndarray:
    """True if a non-null controller occurs more than once in `order` (section 3.1)."""
    same = order[:, None] == order[None, :]
    later = jnp.triu(jnp.ones_like(same), k=1)
    non_null = bank.kind[order] != NULL
    return jnp.any(same & later & non_null[:, None])


def _row(bank: ControllerBank, index: jnp.ndarray) -> ControllerBank:
    """Row `index` of the bank, its axis (and a rotation row's target r_d) made unit."""
    row = jax.tree.map(lambda field: field[index], bank)
    is_rotation = row.kind == ROTATION
    target = jnp.where(is_rotation, geometry.safe_normalize(row.target), row.target)
    return row.replace(axis=geometry.safe_normalize(row.axis), target=target)


def compose_translation(bank: ControllerBank, order: jnp.ndarray, ee: EndEffectorState,
                        slots: SlotIntegrals, integral_limit: float = INTEGRAL_LIMIT,
                        cap_stage: str = "error"):
    """Eqs. 1-4 with the integral term and caps; returns (Delta_x, terms, new slots)."""
    basis = jnp.zeros((order.shape[0], 3), jnp.float32)  # orthonormal higher-priority axes
    project = lambda v: v - basis.T @ (basis @ v)  # N([u^0..u^{i-1}]) v
    terms, integrals = [], []
    for slot in range(order.shape[0]):
        row = _row(bank, order[slot])
        is_force = row.kind == FORCE
        error = translation_error(row, ee)
        kept = slots.slot_controller[slot] == order[slot]
        integral = jnp.where(is_force & kept, slots.force_integral[slot], 0.0)
        integral = jnp.where(is_force, jnp.clip(integral + error, -integral_limit,
                                                integral_limit), 0.0)
        if cap_stage == "error":
            term = project(geometry.clip_norm(row.gain * error, row.cap)
                           + row.integral_gain * integral)
        else:
            term = (geometry.clip_norm(project(row.gain * error), row.cap)
                    + project(row.integral_gain * integral))
        terms.append(term)
        is_translation = (row.kind == POSITION) | is_force
        basis = basis.at[slot].set(geometry.next_basis_vector(basis, row.axis, is_translation))
        integrals.append(integral)
    terms = jnp.stack(terms)
    new_slots = SlotIntegrals(force_integral=jnp.stack(integrals),
                                 slot_controller=order.astype(jnp.int32))
    return terms.sum(0), terms, new_slots


def compose_rotation(bank: ControllerBank, order: jnp.ndarray, ee: EndEffectorState):
    """Eqs. 5-7 over the two highest-priority rotation rows; returns (Delta_R, terms)."""
    first = jnp.zeros(3, jnp.float32)
    second = jnp.zeros(3, jnp.float32)
    first_axis = jnp.zeros(3, jnp.float32)  # a0 = R_c u^0 of the first rotation row
    have_first = jnp.bool_(False)
    have_second = jnp.bool_(False)
    for slot in range(order.shape[0]):
        row = _row(bank, order[slot])
        is_rotation = row.kind == ROTATION
        as_first = is_rotation & ~have_first
        as_second = is_rotation & have_first & ~have_second
        current = ee.rotation @ row.axis
        alone = geometry.clip_norm(row.gain * geometry.rotation_between(current, row.target),
                                   row.cap)
        about_first = geometry.signed_angle_about(first_axis, current, row.target)
        about_first = geometry.clip_norm(row.gain * about_first * first_axis, row.cap)
        first = jnp.where(as_first, alone, first)
        first_axis = jnp.where(as_first, current, first_axis)
        second = jnp.where(as_second, about_first, second)
        have_first = have_first | as_first
        have_second = have_second | as_second
    if ee.turnable is not None:
        can_turn = geometry.safe_norm(ee.turnable @ first_axis) > 1.0 - geometry.RANK_TOL
        second = jnp.where(can_turn, second, 0.0)
    composed = geometry.compose_axis_angles(first=second, then=first)
    return jnp.where(jnp.any(second != 0.0), composed, first), jnp.stack([first, second])


def compose(bank: ControllerBank, order: jnp.ndarray, ee: EndEffectorState,
            slots: SlotIntegrals, integral_limit: float = INTEGRAL_LIMIT,
            cap_stage: str = "error"):
    """The composed 6D delta target (Delta_x, Delta_R) of the controllers `order`.

    `order` holds N_c bank indices, highest priority first; null controllers may repeat.
    `cap_stage` ("error" or "term", see the module docstring) is where D_x and D_f apply.
    Returns (delta (6,), new slots, CompositionInfo).
    """
    if cap_stage not in CAP_STAGES:
        raise ValueError(f"cap_stage must be one of {CAP_STAGES}, not {cap_stage!r}")
    order = jnp.asarray(order, jnp.int32)
    delta_x, translation_terms, slots = compose_translation(bank, order, ee, slots,
                                                            integral_limit, cap_stage)
    delta_r, rotation_terms = compose_rotation(bank, order, ee)
    info = CompositionInfo(translation_terms=translation_terms, rotation_terms=rotation_terms,
                           repeated_selection=is_repeated_selection(bank, order))
    return jnp.concatenate([delta_x, delta_r]), slots, info

"""Random controller banks and end-effector states: what the composition tests check and
the bench times."""

import numpy as np

from objctrl.compose import SlotIntegrals
from objctrl.controllers import ControllerBank, EndEffectorState


def unit(rng, shape):
    v = rng.normal(size=shape + (3,))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_batch(rng, batch, n_controllers, degenerate=False):
    """Banks, orders, states and carries as float32 numpy arrays with a leading batch axis.

    Mixes all kinds, repeated selections and nulls. With `degenerate`, axes repeat (identical
    or antiparallel), errors vanish (x_d = x_c), forces are zero and rotation targets are
    antiparallel to the current axis.
    """
    kind = rng.integers(0, 4, size=(batch, n_controllers))
    kind[:, 0] = 0  # every bank has a null controller
    axis = unit(rng, (batch, n_controllers))
    target = rng.normal(size=(batch, n_controllers, 3)) * rng.uniform(0.01, 5, (batch, n_controllers, 1))
    rot_rows = kind == 3
    target[rot_rows] = unit(rng, (int(rot_rows.sum()),))
    position = rng.normal(size=(batch, 3))
    rotation = np.stack([_random_rotation(rng) for _ in range(batch)])
    force = rng.normal(size=(batch, 3)) * 10
    if degenerate:
        axis[:, 1::2] = axis[:, 0:1] * rng.choice([-1.0, 1.0], size=(batch, 1, 1))
        target[kind == 1] = np.repeat(position[:, None], n_controllers, 1)[kind == 1]
        force[:] = 0.0
        current = np.einsum("bij,bnj->bni", rotation, axis)
        target[rot_rows] = -current[rot_rows]
    gain = rng.uniform(0.2, 2.0, size=(batch, n_controllers))
    cap = rng.uniform(0.05, 2.0, size=(batch, n_controllers))
    cap[rot_rows] = rng.uniform(0.1, np.pi / 2, size=int(rot_rows.sum()))
    integral_gain = np.where(kind == 2, rng.uniform(0, 1e-2, size=kind.shape), 0.0)
    order = rng.integers(0, n_controllers, size=(batch, 3))
    order[rng.uniform(size=(batch, 3)) < 0.2] = 0
    carry_integral = rng.normal(size=(batch, 3, 3)) * 600
    carry_slots = np.where(rng.uniform(size=(batch, 3)) < 0.5, order, -1)
    f32 = lambda a: np.asarray(a, np.float32)
    bank = ControllerBank(kind=kind.astype(np.int32), target=f32(target), axis=f32(axis),
                          gain=f32(gain), cap=f32(cap), integral_gain=f32(integral_gain))
    ee = EndEffectorState(position=f32(position), rotation=f32(rotation), force=f32(force))
    carry = SlotIntegrals(force_integral=f32(carry_integral),
                             slot_controller=carry_slots.astype(np.int32))
    return bank, order.astype(np.int32), ee, carry


def _random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q

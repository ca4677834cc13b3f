"""Projectors, safe normalisation and rotation helpers (paper section 3.1-3.2).

Everything here is a pure, batch-free JAX function of small vectors and matrices; callers
`vmap` over envs. Every function has a finite value *and* a finite gradient at degenerate
inputs (zero vectors, parallel or antiparallel axes), which is what lets PPO and `jax.grad`
pass through the composition without NaNs.
"""

from __future__ import annotations

import jax.numpy as jnp

# Below this norm a vector counts as zero: its direction is undefined and is replaced by 0.
EPS = 1e-9
# A Gram-Schmidt residual shorter than this fraction of its axis means the axis is already
# spanned by the higher-priority axes (parallel or identical axes): it adds no direction.
RANK_TOL = 1e-5


def safe_norm(v: jnp.ndarray, axis: int = -1, keepdims: bool = False) -> jnp.ndarray:
    """Euclidean norm whose gradient is 0 (not NaN) at v = 0 (the double-`where` trick)."""
    sq = jnp.sum(v * v, axis=axis, keepdims=keepdims)
    nonzero = sq > EPS * EPS
    return jnp.where(nonzero, jnp.sqrt(jnp.where(nonzero, sq, 1.0)), 0.0)


def safe_normalize(v: jnp.ndarray) -> jnp.ndarray:
    """v / |v| along the last axis, and exactly 0 where |v| is below `EPS`."""
    n = safe_norm(v, keepdims=True)
    return jnp.where(n > 0.0, v / jnp.where(n > 0.0, n, 1.0), 0.0)


def clip_norm(v: jnp.ndarray, max_norm: jnp.ndarray) -> jnp.ndarray:
    """Scale v so that |v| <= max_norm, keeping its direction (appendix A.3, eqs. 9-10).

    max_norm may be infinite (no cap); the gradient stays finite for every input.
    """
    n = safe_norm(v, keepdims=True)
    max_norm = jnp.asarray(max_norm)[..., None]
    over = n > max_norm
    scale = jnp.where(over, jnp.where(over, max_norm, 1.0) / jnp.where(over, n, 1.0), 1.0)
    return v * scale


def axis_projector(u: jnp.ndarray) -> jnp.ndarray:
    """P(u) = u u^T, the projector onto the unit axis u (section 3.1)."""
    return jnp.outer(u, u)


def orthonormal_basis(rows: jnp.ndarray, valid: jnp.ndarray) -> jnp.ndarray:
    """Masked Gram-Schmidt over the rows of U, in order.

    Returns Q of the same shape whose non-zero rows are an orthonormal basis of the span of
    the valid rows of U; a row that is invalid, zero, or already spanned by earlier rows
    yields a zero row. Then I - Q^T Q = I - pinv(U) U exactly (section 3.2), with no SVD.
    """
    basis = jnp.zeros_like(rows)
    for i in range(rows.shape[0]):
        basis = basis.at[i].set(next_basis_vector(basis, rows[i], valid[i]))
    return basis


def next_basis_vector(basis: jnp.ndarray, u: jnp.ndarray, valid: jnp.ndarray) -> jnp.ndarray:
    """The unit component of u orthogonal to the rows of `basis`, or 0 if there is none.

    Two Gram-Schmidt passes: one leaves a float32 residual of nearly parallel axes with a
    component along the basis of order eps / angle; the second brings it to order eps.
    """
    residual = u - basis.T @ (basis @ u)
    residual = residual - basis.T @ (basis @ residual)
    independent = valid & (safe_norm(residual) > RANK_TOL * jnp.maximum(safe_norm(u), EPS))
    return jnp.where(independent, safe_normalize(residual), 0.0)


def nullspace_projector(rows: jnp.ndarray, valid: jnp.ndarray) -> jnp.ndarray:
    """N(U) = I - pinv(U) U over the valid rows of U (section 3.2, eqs. 2-3)."""
    q = orthonormal_basis(rows, valid)
    return jnp.eye(rows.shape[-1], dtype=rows.dtype) - q.T @ q


def any_perpendicular(a: jnp.ndarray) -> jnp.ndarray:
    """A unit vector perpendicular to the 3-vector a (a deterministic choice)."""
    least_aligned = jnp.eye(3, dtype=a.dtype)[jnp.argmin(jnp.abs(a))]
    return safe_normalize(jnp.cross(a, least_aligned))


def safe_atan2(y: jnp.ndarray, x: jnp.ndarray, valid: jnp.ndarray) -> jnp.ndarray:
    """atan2(y, x) where `valid`, else 0, with a finite gradient everywhere (double `where`:
    atan2's gradient is NaN at (0, 0) even where the result is masked out)."""
    return jnp.where(valid, jnp.arctan2(jnp.where(valid, y, 0.0), jnp.where(valid, x, 1.0)), 0.0)


def rotation_between(a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
    """Axis-angle (angle times unit axis, world frame) of the shortest rotation taking a to b.

    The paper's delta_R (section 3.1): angle = arccos(a . b), axis along a x b. The angle is
    computed as atan2(|a x b|, a . b), which is exact near 0 and pi and has finite gradients.
    For antiparallel inputs the axis is a fixed perpendicular of a, so the result is a
    half-turn rather than an undefined direction. Inputs are axes (unit vectors or their
    projections): one shorter than `RANK_TOL` has no direction and gives the zero rotation.
    """
    valid = (safe_norm(a) > RANK_TOL) & (safe_norm(b) > RANK_TOL)
    a = safe_normalize(a)
    b = safe_normalize(b)
    cross = jnp.cross(a, b)
    sin, cos = safe_norm(cross), jnp.dot(a, b)
    angle = safe_atan2(sin, cos, valid)
    axis = jnp.where(sin > RANK_TOL, safe_normalize(cross),
                     jnp.where(cos < 0.0, any_perpendicular(a), 0.0))
    return jnp.where(valid, angle * axis, 0.0)


def signed_angle_about(axis: jnp.ndarray, a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
    """The angle in (-pi, pi] of the rotation about the unit `axis` that turns a's component
    normal to `axis` onto b's (right-handed about `axis`).

    atan2(axis . (a' x b'), a' . b') with a' = N([axis]) a, b' = N([axis]) b: exactly the
    paper's delta_R of the two projected vectors (eq. 6) read as a signed angle about
    `axis`, so the rotation it names never moves `axis`; antiparallel a' and b' give a
    half-turn about `axis`. 0 where `axis` is zero or a' or b' is shorter than `RANK_TOL`
    (a or b along `axis`: no direction to turn).
    """
    a = a - jnp.dot(axis, a) * axis
    b = b - jnp.dot(axis, b) * axis
    valid = (safe_norm(axis) > RANK_TOL) & (safe_norm(a) > RANK_TOL) & (safe_norm(b) > RANK_TOL)
    return safe_atan2(jnp.dot(axis, jnp.cross(a, b)), jnp.dot(a, b), valid)


def axis_angle_to_quat(rotvec: jnp.ndarray) -> jnp.ndarray:
    """Unit quaternion (w, x, y, z) of an axis-angle vector; smooth at the zero rotation."""
    angle = safe_norm(rotvec)
    half = 0.5 * angle
    # sin(half) / angle, with its limit 1/2 at angle = 0 (Taylor series below 1e-4).
    small = angle < 1e-4
    safe_angle = jnp.where(small, 1.0, angle)
    sinc_half = jnp.where(small, 0.5 - angle * angle / 48.0, jnp.sin(half) / safe_angle)
    return jnp.concatenate([jnp.cos(half)[None], sinc_half * rotvec])


def quat_to_axis_angle(q: jnp.ndarray) -> jnp.ndarray:
    """Axis-angle vector of a unit quaternion (w, x, y, z), angle in [0, pi]."""
    q = jnp.where(q[0] < 0.0, -q, q)
    vec_norm = safe_norm(q[1:])
    angle = 2.0 * jnp.arctan2(vec_norm, q[0])
    small = vec_norm < 1e-6
    scale = jnp.where(small, 2.0 / jnp.where(small, jnp.maximum(q[0], EPS), 1.0),
                      angle / jnp.where(small, 1.0, vec_norm))
    return scale * q[1:]


def quat_mul(p: jnp.ndarray, q: jnp.ndarray) -> jnp.ndarray:
    """Hamilton product p * q of quaternions (w, x, y, z): rotate by q, then by p."""
    pw, pv = p[0], p[1:]
    qw, qv = q[0], q[1:]
    return jnp.concatenate([
        (pw * qw - jnp.dot(pv, qv))[None],
        pw * qv + qw * pv + jnp.cross(pv, qv),
    ])


def quat_to_matrix(q: jnp.ndarray) -> jnp.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    return jnp.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def axis_angle_to_matrix(rotvec: jnp.ndarray) -> jnp.ndarray:
    """Rotation matrix of an axis-angle vector (via the quaternion, smooth at 0)."""
    return quat_to_matrix(axis_angle_to_quat(rotvec))


def compose_axis_angles(first: jnp.ndarray, then: jnp.ndarray) -> jnp.ndarray:
    """Axis-angle of the rotation `then` applied after `first` (R_then @ R_first)."""
    return quat_to_axis_angle(quat_mul(axis_angle_to_quat(then), axis_angle_to_quat(first)))


def planar_rotation(theta: jnp.ndarray) -> jnp.ndarray:
    """3x3 rotation by theta about z: the block tasks' 2D rotation R(theta) embedded in 3D."""
    c, s = jnp.cos(theta), jnp.sin(theta)
    zero, one = jnp.zeros_like(theta), jnp.ones_like(theta)
    return jnp.array([[c, -s, zero], [s, c, zero], [zero, zero, one]])

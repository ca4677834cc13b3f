"""Task-space impedance control (paper section 3.2, "Controlling the Robot"; appendix A.3).

    tau = J^T (K_S Delta + K_D dDelta/dt) + bias,

with the target held fixed over a control step, so dDelta/dt = -J qdot (damping on the
end-effector twist), and bias the gravity and Coriolis terms (MJX's `qfrc_bias`). Delta is
the 6D delta target of `objctrl.compose` (translation, axis-angle rotation, world frame),
capped in magnitude. The functions take plain arrays: the task reads J, qdot and the bias
from its simulator, so this module does not depend on one.
"""

from __future__ import annotations

import flax.struct
import jax.numpy as jnp

from objctrl import geometry


@flax.struct.dataclass
class ImpedanceGains:
    """Diagonal K_S, K_D of the task-space impedance (6,) and the caps on Delta."""

    stiffness: jnp.ndarray  # (6,): translation N/m, rotation N m/rad
    damping: jnp.ndarray  # (6,)
    max_translation: float = flax.struct.field(pytree_node=False, default=jnp.inf)
    max_rotation: float = flax.struct.field(pytree_node=False, default=jnp.inf)


def critical_damping(stiffness, inertia):
    """K_D = 2 sqrt(K_S m): the critically damped gain for a task-space inertia m.

    For unit inertia this is the paper's simulation value K_D = 2 sqrt(1000) (Table 4).
    """
    return 2.0 * jnp.sqrt(jnp.asarray(stiffness) * jnp.asarray(inertia))


def critically_damped_gains(translation_stiffness, rotation_stiffness, mass, rotational_inertia,
                            max_translation=jnp.inf, max_rotation=jnp.inf) -> ImpedanceGains:
    """Gains with K_D critical for a body of the given mass and rotational inertia."""
    stiffness = jnp.array([translation_stiffness] * 3 + [rotation_stiffness] * 3, jnp.float32)
    inertia = jnp.array([mass] * 3 + [rotational_inertia] * 3, jnp.float32)
    return ImpedanceGains(stiffness=stiffness, damping=critical_damping(stiffness, inertia),
                          max_translation=max_translation, max_rotation=max_rotation)


def cap_delta(delta: jnp.ndarray, max_translation, max_rotation) -> jnp.ndarray:
    """Clip the translation and rotation parts of a 6D delta to their maximum norms."""
    return jnp.concatenate([geometry.clip_norm(delta[:3], max_translation),
                            geometry.clip_norm(delta[3:], max_rotation)])


def task_space_wrench(delta: jnp.ndarray, twist: jnp.ndarray, gains: ImpedanceGains):
    """K_S Delta - K_D v: the spring-damper wrench pulling the end-effector to its target."""
    delta = cap_delta(delta, gains.max_translation, gains.max_rotation)
    return gains.stiffness * delta - gains.damping * twist


def joint_torques(jacobian: jnp.ndarray, qvel: jnp.ndarray, delta: jnp.ndarray,
                  gains: ImpedanceGains, bias: jnp.ndarray) -> jnp.ndarray:
    """tau = J^T (K_S Delta - K_D J qdot) + bias for a 6 x nv Jacobian (rows: lin, ang)."""
    return jacobian.T @ task_space_wrench(delta, jacobian @ qvel, gains) + bias


def planar_jacobian() -> jnp.ndarray:
    """The 6 x 3 Jacobian of a planar body on joints (slide x, slide y, hinge z) at its
    origin: the block tasks' robot, whose generalised forces are the planar wrench."""
    return jnp.zeros((6, 3), jnp.float32).at[0, 0].set(1.0).at[1, 1].set(1.0).at[5, 2].set(1.0)


def nullspace_projector(jacobian: jnp.ndarray, regularisation: float = 1e-6) -> jnp.ndarray:
    """I - J^T (J J^T)^-1 J (n x n): it removes from joint torques every part of the form
    J^T w, so a redundant arm's posture torques through it ask for no end-effector wrench
    and act only on the motion the end-effector does not see."""
    rows = jacobian.shape[0]
    normal = jacobian @ jacobian.T + regularisation * jnp.eye(rows, dtype=jacobian.dtype)
    return jnp.eye(jacobian.shape[1], dtype=jacobian.dtype) - jacobian.T @ jnp.linalg.solve(
        normal, jacobian)

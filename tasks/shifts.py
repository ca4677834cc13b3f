"""Shifts of the world a policy runs in: the physics, the robot's sensing and its timing,
each a value of a task's settings (the transfer evaluation of `experiments.studies.transfer` and
domain randomisation).

A controlled task's settings name them in text: `shift="friction=2,latency=1"` fixes
values for every env; `randomize="friction=0.5:2,mass=0.8:1.2"` draws each env's value
uniformly within the range at its reset, fixed for the episode (latency, a whole number
of control steps, uniformly among the whole numbers of its range). With either set, or
`per_env_shift`, each env's state carries its values (`info["shift"]`), so one compiled
program runs envs of different shifts; with neither, the task's program is the unshifted
one. Values at their `SHIFTS` nominal change no model field or reading, but the carrying
program agrees with the unshifted one to float rounding only (XLA rounds a model whose
fields are values differently from one whose fields are constants).

What each scales or adds is `SHIFTS`' text. The physics shifts scale fields of the MJX
model (`shifted_model`): the robot's are the bodies of the tree its joints move and the
dofs of those joints (`ShiftTargets`); every other dof is the scene's (a door's hinge and
latch, the screw, a pushed block's slide). Derived model constants (MuJoCo's invweights)
keep their nominal values, and the robot's gravity compensation reads the shifted
simulator's bias, so a mass shift changes the arm's inertial response, not its
gravity model. The sensing shifts act on what the robot reads: noise on the policy's
observation, and a force-sensor bias on the force its controllers and its observation read.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

# name: (the value that changes nothing, what it does)
SHIFTS = {
    "friction": (1.0, "x the sliding friction of every geom"),
    "mass": (1.0, "x the mass and rotational inertia of the robot's bodies"),
    "joint_damping": (1.0, "x the damping of the robot's joints"),
    "armature": (1.0, "x the armature (rotor inertia) of the robot's joints"),
    "torque_limit": (1.0, "x the robot's actuator torque limits"),
    "object_damping": (1.0, "x the damping and friction loss of the scene's other joints"),
    "position_noise": (0.0, "m: sd of Gaussian noise on every observed position"),
    "angle_noise": (0.0, "rad: sd of Gaussian noise on every observed angle (half of it "
                         "on each quaternion component)"),
    "force_noise": (0.0, "N: sd of Gaussian noise on every observed force component"),
    "force_bias": (0.0, "N: a constant error of the force sensor, along (1, 1, 1)/sqrt(3) "
                        "in the world frame, in the force the controllers and the "
                        "observation read"),
    "latency": (0.0, "control steps: a policy step's selection acts this many control "
                     "steps late; until then the previous step's last command holds"),
}
# The ranges of the sweep's `randomised` variant (`task.randomize`, drawn per env at its
# reset): each spans the fixed shifts of the transfer evaluation
# (experiments.studies.transfer) and
# the parts of its proxy-real composite, so a randomised policy has met every value it is
# tested at except the real-world impedance.
TRAINING_RANGES = {
    "friction": (0.5, 2.0), "mass": (0.8, 1.2), "joint_damping": (0.5, 2.0),
    "armature": (0.5, 2.0), "torque_limit": (0.8, 1.0), "object_damping": (0.5, 2.0),
    "position_noise": (0.0, 0.005), "angle_noise": (0.0, 0.0349), "force_noise": (0.0, 2.0),
    "force_bias": (-5.0, 5.0), "latency": (0.0, 1.0),
}
# A variant's `task.randomize` that stands for `TRAINING_RANGES` over what the task can
# feel (`training_randomization`), put in before a config is made.
TRAINING = "training"
SENSING = ("position_noise", "angle_noise", "force_noise", "force_bias")
POSITIVE = ("friction", "mass", "torque_limit")  # the rest may be 0 (bias: any sign)
OBSERVATION_KINDS = ("position", "angle", "quaternion", "force", "other")
FORCE_BIAS_AXIS = np.full(3, 1.0 / np.sqrt(3.0), np.float32)
KEY_STREAM = 0x5417  # folded into a reset's key for its shift draws: its starts are unchanged


def parse(text: str, ranges: bool = False) -> dict[str, tuple[float, float]]:
    """The comma-separated NAME=VALUE entries of `text` (NAME=LOW:HIGH where `ranges`) as
    {name: (low, high)}, checked: a ValueError naming the bad entry."""
    parsed = {}
    for entry in filter(None, (e.strip() for e in text.split(","))):
        name, sep, value = entry.partition("=")
        if not sep or name not in SHIFTS:
            form = "LOW:HIGH" if ranges else "VALUE"
            raise ValueError(f"shift entry {entry!r}: expected NAME={form} with NAME one of "
                             f"{', '.join(SHIFTS)}")
        if name in parsed:
            raise ValueError(f"shift {name} is named twice in {text!r}")
        try:
            low, high = (value.split(":") if ranges else (value, value))
            low, high = float(low), float(high)
        except ValueError:
            raise ValueError(f"shift entry {entry!r}: {'LOW:HIGH' if ranges else 'VALUE'} "
                             f"must be {'two numbers' if ranges else 'a number'}") from None
        if not (np.isfinite(low) and np.isfinite(high) and low <= high):
            raise ValueError(f"shift entry {entry!r}: need finite LOW <= HIGH")
        if name in POSITIVE and low <= 0 or name not in POSITIVE + ("force_bias",) and low < 0:
            raise ValueError(f"shift entry {entry!r}: {name} must be "
                             f"{'positive' if name in POSITIVE else 'at least 0'}")
        if name == "latency" and not (low.is_integer() and high.is_integer()):
            raise ValueError(f"shift entry {entry!r}: latency is a whole number of control steps")
        parsed[name] = (low, high)
    return parsed


def ranges_of(shift: str, randomize: str) -> dict[str, tuple[float, float]]:
    """Every shift's (low, high) from the settings' `shift` (fixed values) and `randomize`
    (ranges) texts, nominal where neither names it; a ValueError where both name one."""
    fixed, drawn = parse(shift), parse(randomize, ranges=True)
    both = sorted(set(fixed) & set(drawn))
    if both:
        raise ValueError(f"shift and randomize both name {', '.join(both)}")
    nominal = {name: (value, value) for name, (value, _) in SHIFTS.items()}
    return {**nominal, **fixed, **drawn}


def training_randomization(usable: set[str]) -> str:
    """The `task.randomize` text of `TRAINING_RANGES` over the shifts in `usable` (those a
    task's model can feel: `applicable`)."""
    return ",".join(f"{name}={low:g}:{high:g}" for name, (low, high) in TRAINING_RANGES.items()
                    if name in usable)


def nominal_values() -> dict[str, jax.Array]:
    """Every shift at its nominal value, as one env's `info["shift"]`."""
    return {name: jnp.float32(value) for name, (value, _) in SHIFTS.items()}


def draw(key: jax.Array, ranges: dict[str, tuple[float, float]]) -> dict[str, jax.Array]:
    """One env's shift values: each uniform in its (low, high), latency among the whole
    numbers from low to high; a fixed value (low == high) exactly."""
    values = {}
    for i, (name, (low, high)) in enumerate(ranges.items()):
        k = jax.random.fold_in(key, i)
        if low == high:
            values[name] = jnp.float32(low)
        elif name == "latency":
            values[name] = jax.random.randint(k, (), int(low), int(high) + 1).astype(jnp.float32)
        else:
            values[name] = jax.random.uniform(k, (), jnp.float32, low, high)
    return values


@dataclasses.dataclass(frozen=True)
class ShiftTargets:
    """Which entries of a scene's model are the robot's: its bodies (the tree its joints
    move) and its dofs, as masks."""

    robot_bodies: np.ndarray  # (nbody,) bool
    robot_dofs: np.ndarray  # (nv,) bool


def targets(mj_model, robot_dofs) -> ShiftTargets:
    """`ShiftTargets` of `mj_model` whose robot moves dofs `robot_dofs` (indices)."""
    dofs = np.zeros(mj_model.nv, bool)
    dofs[np.asarray(robot_dofs)] = True
    roots = set(mj_model.body_rootid[mj_model.dof_bodyid[dofs]].tolist())
    return ShiftTargets(robot_bodies=np.isin(mj_model.body_rootid, list(roots)),
                        robot_dofs=dofs)


def applicable(mj_model, shift_targets: ShiftTargets) -> set[str]:
    """The shifts that change something in `mj_model`: a physics shift where a field it
    scales is non-zero, every sensing and timing shift."""
    robot, scene = shift_targets.robot_dofs, ~shift_targets.robot_dofs
    has = {
        "friction": np.any(mj_model.geom_friction[:, 0] > 0),
        "mass": np.any(mj_model.body_mass[shift_targets.robot_bodies] > 0),
        "joint_damping": np.any(mj_model.dof_damping[robot] > 0),
        "armature": np.any(mj_model.dof_armature[robot] > 0),
        "torque_limit": mj_model.nu > 0 and np.any(mj_model.actuator_ctrllimited),
        "object_damping": np.any(mj_model.dof_damping[scene] > 0)
                          or np.any(mj_model.dof_frictionloss[scene] > 0),
    }
    return {name for name in SHIFTS if has.get(name, True)}


def check_applicable(ranges: dict, usable: set[str], task: str) -> None:
    """A ValueError naming the shifts of `ranges` away from nominal that task `task`'s
    model has nothing for (not in `usable`)."""
    idle = [name for name, bounds in ranges.items()
            if bounds != (SHIFTS[name][0],) * 2 and name not in usable]
    if idle:
        raise ValueError(f"task {task} has nothing for shift {', '.join(idle)} to change "
                         f"(e.g. no joint damping, armature or torque limits on its robot)")


def shifted_model(model, values: dict, shift_targets: ShiftTargets):
    """MJX `model` with the physics shifts of `values` (one env's) applied."""
    bodies = jnp.where(shift_targets.robot_bodies, values["mass"], 1.0)
    robot = shift_targets.robot_dofs
    return model.replace(
        geom_friction=model.geom_friction.at[:, 0].multiply(values["friction"]),
        body_mass=model.body_mass * bodies,
        body_inertia=model.body_inertia * bodies[:, None],
        dof_damping=model.dof_damping * jnp.where(robot, values["joint_damping"],
                                                  values["object_damping"]),
        dof_armature=model.dof_armature * jnp.where(robot, values["armature"], 1.0),
        dof_frictionloss=model.dof_frictionloss * jnp.where(robot, 1.0, values["object_damping"]),
        actuator_ctrlrange=model.actuator_ctrlrange * values["torque_limit"])


def biased_force(force: jax.Array, values: dict) -> jax.Array:
    """A sensed world-frame force (3,) with `values`' force-sensor bias."""
    return force + values["force_bias"] * jnp.asarray(FORCE_BIAS_AXIS)


def observation_noise_scale(layout, values: dict, force_per_newton: float) -> jax.Array:
    """The sd of each observation entry's noise under `values`, for an observation of
    `layout` ((kind, count) segments of OBSERVATION_KINDS) whose forces read
    `force_per_newton` observation units per N."""
    sd = {"position": values["position_noise"], "angle": values["angle_noise"],
          "quaternion": values["angle_noise"] / 2, "other": jnp.float32(0.0),
          "force": values["force_noise"] * abs(force_per_newton)}
    return jnp.concatenate([jnp.full(count, sd[kind]) for kind, count in layout])


def force_bias_reading(layout, values: dict, force_per_newton: float) -> jax.Array:
    """What the force-sensor bias adds to each observation entry: on the force segments
    (their world components x, y[, z] in order), `force_per_newton` times the bias."""
    parts, bias = [], values["force_bias"] * jnp.asarray(FORCE_BIAS_AXIS) * force_per_newton
    for kind, count in layout:
        parts.append(bias[:count] if kind == "force" else jnp.zeros(count))
    return jnp.concatenate(parts)


def sensed_observation(observation: jax.Array, key: jax.Array, values: dict, layout,
                       force_per_newton: float) -> jax.Array:
    """`observation` as the shifted sensors read it: biased force entries, then Gaussian
    noise of `observation_noise_scale` drawn from `key`."""
    noise = observation_noise_scale(layout, values, force_per_newton)
    return (observation + force_bias_reading(layout, values, force_per_newton)
            + noise * jax.random.normal(key, observation.shape))


def check_layout(layout, size: int, task: str) -> None:
    """A ValueError unless `layout`'s kinds are OBSERVATION_KINDS and its counts sum to
    the observation's `size`."""
    bad = [kind for kind, _ in layout if kind not in OBSERVATION_KINDS]
    total = sum(count for _, count in layout)
    if bad or total != size:
        raise ValueError(f"task {task}'s observation layout ({total} entries, kinds "
                         f"{bad or 'known'}) does not describe its {size} observations")

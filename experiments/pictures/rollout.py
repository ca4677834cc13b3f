"""python -m experiments.pictures.rollout --task blockfit [--run DIR [--seed K]] [--config A]
[--start S] [--set KEY=VALUE] [--trace] [--out DIR]

One episode of a task from a fixed start, by the hand-written policy
(`Task.scripted_policy`) or, with `--run`, by a trained checkpoint: a finished run's
(`train.record.load_policy`) or, where DIR holds a `state.json`, the learner of a run cut
off at a checkpoint (`train.checkpoint`, e.g. the transport's `experiments/artifacts/resume/...`),
jitted as one `lax.scan`, in the task's settings (the run's) changed by `--set`. Draws the
controller-selection picture of the paper's appendix (the trajectory over the walls where
the task draws one, and which controller held each priority at each policy step) and,
unless --no-frames, a strip of frames rendered by MuJoCo's renderer (MUJOCO_GL=egl where
there is no display); `--trace` prints the task's metrics at every policy step. Writes
<task>_<config>_<policy>_selections.png and _frames.png into DIR (default
experiments/report).
"""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()

import argparse
import sys
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from objctrl.compose import NUM_SLOTS
import tasks
from tasks.base import has_hook
from train.cli import add_task_arguments, entry_parser

NO_SELECTION = -1  # EE-Space steps select no controller


def scripted_advance(env) -> Callable:
    """`advance(state, key) -> (next state, selection)` of the task's hand-written selection
    policy (`scripted_policy`)."""
    def advance(state, key):
        order = env.scripted_policy(state)
        return env.step_selection(state, order), order
    return advance


def trained_advance(agent, params, stats, deterministic: bool = True) -> Callable:
    """`advance(state, key) -> (next state, selection)` of a trained policy, the mode of its
    distribution (or, not `deterministic`, a sample of it), through the training program's
    own `policy_step`."""
    from train.ppo import policy_step

    def advance(state, key):
        batch = jax.tree.map(lambda x: x[None], state)
        next_states, transitions, _ = policy_step(agent, params, stats, batch, key,
                                                  deterministic)
        action = transitions.action[:, 0]  # (policy sub-steps, ...) of the one env
        if agent.expanded:
            order = action
        elif agent.method == "ee-space":
            order = jnp.full(NUM_SLOTS, NO_SELECTION)
        else:
            order = agent.selection(action[0])
        return jax.tree.map(lambda x: x[0], next_states), order
    return advance


def record_episode(env, advance: Callable, key: jax.Array, config_id) -> dict:
    """One episode of `env.episode_length` policy steps from `env.reset_to(key, config_id)`:
    the simulation's qpos (T+1, nq), selections (T, N_c), done (T,) and the task's metrics,
    success among them (each (T,)). Steps after the episode ends are recorded as they come
    (no reset)."""
    reset_key, key = jax.random.split(key)
    start = env.reset_to(reset_key, config_id)

    def step(state, key):
        state, order = advance(state, key)
        return state, {"qpos": state.pipeline_state.qpos, "selection": order,
                       "done": state.done, "metrics": state.metrics}

    _, steps = jax.lax.scan(step, start, jax.random.split(key, env.episode_length))
    steps["qpos"] = jnp.concatenate([start.pipeline_state.qpos[None], steps["qpos"]])
    return steps


def resumed_config(checkpoint: Path):
    """The TrainConfig of the run that left the resume checkpoint `checkpoint`, read from
    its state.json alone (its files are checked where its learner is read:
    `resumed_learner`)."""
    from train.config import recorded_config
    from train.integrity import read_json

    state = read_json(checkpoint / "state.json",
                      f"take another checkpoint of that run than {checkpoint}")
    return recorded_config(state["config"])


def resumed_learner(checkpoint: Path) -> tuple:
    """(config, params, obs_stats) of the run cut off at the resume checkpoint
    `checkpoint`: every seed of its learner (the policy where it stopped), stacked on a
    leading seed axis, its files checked (`train.checkpoint.cut_off_learner`)."""
    from train.checkpoint import cut_off_learner
    from train.ppo import RunningStats

    config, learner = cut_off_learner(checkpoint)
    return config, learner["params"], RunningStats(**learner["obs_stats"])


def resumed_policy(checkpoint: Path, seed: int, task_settings: dict):
    """(agent, params, obs_stats) of one seed of the learner in the resume checkpoint
    `checkpoint` (`resumed_learner`), its env built with `task_settings`."""
    from train.agent import Agent
    from train.envs import make_env

    config, *learnt = resumed_learner(checkpoint)
    one = lambda tree: jax.tree.map(lambda x: x[seed], tree)
    return (Agent(config, make_env(config.task, **task_settings)), *one(tuple(learnt)))


def rollout(env, advance: Callable, config_id: int, start: int = 0) -> dict:
    """`record_episode` from random start number `start` of configuration `config_id`,
    compiled as one program, on the host."""
    program = jax.jit(lambda key: record_episode(env, advance, key, config_id))
    return jax.device_get(program(jax.random.PRNGKey(start)))


def episode_end(episode: dict) -> int:
    """Number of policy steps until the episode ended (success, fall or time)."""
    done = np.asarray(episode["done"]) > 0
    return int(np.argmax(done)) + 1 if done.any() else len(done)


def outcome(episode: dict) -> str:
    """"solved in N steps" or "not solved in N steps": the episode up to its end."""
    end = episode_end(episode)
    solved = bool(np.asarray(episode["metrics"]["success"])[:end].max() > 0)
    return f"{'solved' if solved else 'not solved'} in {end} steps"


def trace_lines(episode: dict) -> list[str]:
    """The episode's metrics, a line per policy step up to its end."""
    metrics = {name: np.asarray(values) for name, values in episode["metrics"].items()}
    names = sorted(name for name, values in metrics.items() if values.ndim == 1)
    lines = ["step " + " ".join(names)]
    for t in range(episode_end(episode)):
        lines.append(f"{t + 1:4d} " + " ".join(f"{metrics[name][t]:.4g}" for name in names))
    return lines


def plot_selections(env, episode: dict, config_id: int, title: str, path: Path):
    """Left: the task's picture of the episode's path (`plot_path(axes, qpos, config_id)`,
    where the task draws one). Right: the controller at each priority (1 = highest) at
    each step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    end = episode_end(episode)
    selection = np.asarray(episode["selection"])[:end]
    if has_hook(env, "plot_path"):
        figure, (scene, table) = plt.subplots(1, 2, figsize=(12, 4.5),
                                              gridspec_kw={"width_ratios": [1, 1.6]})
        env.plot_path(scene, np.asarray(episode["qpos"])[:end + 1], config_id)
        scene.set_title(title, fontsize=9)
    else:
        figure, table = plt.subplots(1, 1, figsize=(8, 4.5))
    table.set(xlim=(-0.5, end - 0.5), ylim=(NUM_SLOTS + 0.5, 0.5), xlabel="policy step",
              ylabel="priority", yticks=range(1, NUM_SLOTS + 1),
              title=f"controllers selected ({outcome(episode)})")
    for t, order in enumerate(selection):
        for slot, index in enumerate(order):
            name = "-" if index == NO_SELECTION else env.controller_names[int(index)]
            table.text(t, slot + 1, name, rotation=90, ha="center", va="center", fontsize=6)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def render_frames(env, episode: dict, config_id: int, path: Path, frames: int = 6):
    """`frames` images along the episode, rendered by MuJoCo from the task's camera
    (`render_camera(config_id)`: lookat, distance, elevation, azimuth), side by side."""
    import matplotlib.pyplot as plt
    import mujoco

    model = env.mj_model_for(config_id)
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    lookat, camera.distance, camera.elevation, camera.azimuth = env.render_camera(config_id)
    camera.lookat[:] = lookat
    end = episode_end(episode)
    images = []
    with mujoco.Renderer(model, 240, 240) as renderer:
        for t in np.linspace(0, end, frames).round().astype(int):
            data.qpos[:] = np.asarray(episode["qpos"])[t]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera)
            images.append(renderer.render())
    plt.imsave(path, np.concatenate(images, axis=1))


def main(argv: list[str] | None = None) -> int:
    parser = entry_parser(__spec__.name, __doc__)
    add_task_arguments(parser, "a key of the task's settings (the run's)")
    parser.add_argument("--run", type=Path, help="a training run directory; default: scripted")
    parser.add_argument("--seed", type=int, default=0, help="which seed of --run")
    parser.add_argument("--config", help="configuration name; default the first train one")
    parser.add_argument("--start", type=int, default=0, help="random start number")
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).resolve().parents[1] / "report")
    parser.add_argument("--frames", action=argparse.BooleanOptionalAction, default=True,
                        help="also render the MuJoCo frame strip (needs an OpenGL context)")
    parser.add_argument("--trace", action="store_true",
                        help="print the task's metrics at every policy step")
    args = parser.parse_args(argv)
    from train.cli import experiment_task_settings

    if args.run is None:
        env = tasks.make(args.task, **experiment_task_settings(parser, args.task,
                                                               args.overrides))
        if not has_hook(env, "scripted_policy"):
            print(f"error: task {args.task!r} has no scripted policy: pass --run DIR",
                  file=sys.stderr)
            return 2
        advance, policy = scripted_advance(env), "scripted"
    else:
        from train.integrity import CheckpointError
        from train.record import load_config, load_policy

        resumed = (args.run / "state.json").exists()
        try:
            trained = (resumed_config(args.run) if resumed else load_config(args.run))
            load = resumed_policy if resumed else load_policy
            agent, params, stats = load(args.run, args.seed, experiment_task_settings(
                parser, args.task, args.overrides, trained.task_settings))
        except CheckpointError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        env = agent.env  # the run's task, with the task settings it trained on and --set's
        advance, policy = trained_advance(agent, params, stats), f"{agent.method}-seed{args.seed}"
    if not has_hook(env, "mj_model_for"):
        print(f"error: task {args.task!r} has no MuJoCo scene (it gives no mj_model_for): "
              f"experiments.pictures.rollout records a scene's joint positions", file=sys.stderr)
        return 2
    name = args.config or env.config_names[env.split_ids("train")[0]]
    if name not in env.config_names:
        print(f"error: unknown configuration {name!r}; expected one of "
              f"{', '.join(env.config_names)}", file=sys.stderr)
        return 2
    config_id = env.config_names.index(name)
    if args.frames and not has_hook(env, "render_camera"):
        print(f"error: task {args.task!r} has no camera to render from: pass --no-frames",
              file=sys.stderr)
        return 2
    episode = rollout(env, advance, config_id, args.start)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.out / f"{args.task}_{name}_{policy}"
    plot_selections(env, episode, config_id, f"{args.task} {name}, {policy}",
                    Path(f"{stem}_selections.png"))
    if args.frames:
        render_frames(env, episode, config_id, Path(f"{stem}_frames.png"))
    if args.trace:
        print("\n".join(trace_lines(episode)))
    print(f"{stem}_selections.png{f', {stem}_frames.png' if args.frames else ''}: "
          f"{outcome(episode)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Rollouts shared by the Franka task tests."""

import jax
import jax.numpy as jnp


def random_selections(env, states, key):
    """Batched `states` after a whole episode of uniformly random controller selections."""
    orders = jax.random.randint(key, (env.episode_length, states.done.shape[0], 3), 0,
                                env.num_controllers)
    step = jax.vmap(env.step_selection)
    return jax.jit(lambda s, o: jax.lax.scan(lambda s, o: (step(s, o), None), s, o)[0])(
        states, orders)


def assert_finite_without_overflow(states) -> None:
    """No float of `states` is NaN or infinite, and no env ran out of contact room."""
    for leaf in jax.tree.leaves(states):
        if jnp.issubdtype(leaf.dtype, jnp.floating):
            assert bool(jnp.all(jnp.isfinite(leaf)))
    assert float(states.metrics["overflow"].sum()) == 0.0

"""Action spaces (paper section 3.3 and section 4, "Compared Approaches"): adapters from a
policy output to an ordered selection of N_c controllers, highest priority first.

Convention shared with every task: index 0 of a controller bank is the null controller.
A null controller may be selected any number of times; any other controller at most once
per selection (the original experiments' rule).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from objctrl.compose import NUM_SLOTS

NULL_INDEX = 0


def valid_combinations(num_controllers: int) -> np.ndarray:
    """3-Combo's discrete actions: every ordered N_c-tuple of controller indices in which no
    non-null controller repeats, shape (K, N_c), in lexicographic order."""
    grid = np.indices((num_controllers,) * NUM_SLOTS).reshape(NUM_SLOTS, -1).T
    valid = np.ones(len(grid), bool)
    for i in range(NUM_SLOTS):
        for j in range(i + 1, NUM_SLOTS):
            valid &= (grid[:, i] != grid[:, j]) | (grid[:, i] == NULL_INDEX)
    return grid[valid].astype(np.int32)


def single_controller(index: jax.Array) -> jax.Array:
    """1-Ctrlr: the chosen controller alone, then nulls."""
    return jnp.zeros(NUM_SLOTS, jnp.int32).at[0].set(index)


def top_priorities(scores: jax.Array) -> jax.Array:
    """3-Priority: the N_c controllers of highest score in [0, 1], in score order (ties go
    to the lower index)."""
    return jax.lax.top_k(jnp.clip(scores, 0.0, 1.0), NUM_SLOTS)[1].astype(jnp.int32)


def single_hot(selected: jax.Array, filled: int, num_controllers: int) -> jax.Array:
    """Expanded-MDP single-1-hot: one binary vector (N,) of the first `filled` selections."""
    hots = jax.nn.one_hot(selected[:filled], num_controllers)
    return jnp.max(hots, axis=0) if filled else jnp.zeros(num_controllers)


def multi_hot(selected: jax.Array, filled: int, num_controllers: int) -> jax.Array:
    """Expanded-MDP multi-1-hot: N_c - 1 one-hot vectors, ((N_c - 1) N,); the slots not yet
    filled are zero."""
    hots = jax.nn.one_hot(selected[:NUM_SLOTS - 1], num_controllers)
    filled_rows = (jnp.arange(NUM_SLOTS - 1) < filled)[:, None]
    return jnp.where(filled_rows, hots, 0.0).ravel()


def repeat_mask(selected: jax.Array, filled: int, num_controllers: int) -> jax.Array:
    """(N,) True where a choice would repeat a non-null controller among the first `filled`
    selections."""
    chosen = single_hot(selected, filled, num_controllers) > 0
    return chosen.at[NULL_INDEX].set(False)

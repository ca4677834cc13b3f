"""A task's controller bank at another size (appendix C.3: 3-Exp-Features "allows the
policy to operate on a variable number of controllers"): the bank with controllers
removed or repeated, over the task's own or a variant env (more walls, distractor
controllers), so that one policy can be evaluated on banks it never trained on.

`BankVariant` says what a variant is, `EditedBank` is the env it makes; a task names its
variants in its `TaskSpec.bank_variants` and `make_variant` builds one.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import State, Wrapper


@dataclasses.dataclass(frozen=True)
class BankVariant:
    """The env of the task's settings changed by `settings` (a layout with more walls,
    distractor controllers), its bank then edited: the controllers named in `remove` taken
    out, those named in `duplicate` appended again (a duplicate of a controller is that
    controller: selecting both composes it once). The null controller stays first."""

    settings: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    remove: tuple[str, ...] = ()
    duplicate: tuple[str, ...] = ()


class EditedBank(Wrapper):
    """`env` whose bank is `env`'s rows `rows` (bank indices in order; a row may appear more
    than once): `controller_features` are those rows of `env`'s, and `step_selection` runs
    the selected rows' controllers of `env`. Row 0 must be `env`'s null controller."""

    def __init__(self, env, rows):
        super().__init__(env)
        rows = np.asarray(rows, np.int32)
        if rows.ndim != 1 or not len(rows) or rows[0] != 0:
            raise ValueError(f"an edited bank starts with the null controller (row 0), got "
                             f"rows {rows.tolist()}")
        if rows.min() < 0 or rows.max() >= env.num_controllers:
            raise ValueError(f"rows {rows.tolist()} outside a bank of {env.num_controllers}")
        self.rows = rows
        seen: dict[int, int] = {}
        names = []
        for row in rows.tolist():
            seen[row] = seen.get(row, 0) + 1
            names.append(env.controller_names[row] + "'" * (seen[row] - 1))
        self.controller_names = tuple(names)

    @property
    def num_controllers(self) -> int:
        return len(self.rows)

    def controller_features(self, state: State) -> jax.Array:
        return self.env.controller_features(state)[jnp.asarray(self.rows)]

    def step_selection(self, state: State, order: jax.Array) -> State:
        return self.env.step_selection(state, jnp.asarray(self.rows)[order])

    def scripted_policy(self, state: State) -> jax.Array:
        raise NotImplementedError("an edited bank has no scripted policy: run the task's own")


def size_variants(spare: tuple[str, str], duplicated: tuple[str, str, str, str],
                  settings: Mapping[str, Any] | None = None) -> dict[str, BankVariant]:
    """A task's bank at sizes k - 2 to k + 4 (k its own size): "own", "without-1" and
    "without-2" (the `spare` controllers removed in turn: those its scripted policy needs
    least, the first never selected by it) and "with-1-duplicate" to "with-4-duplicates"
    (the `duplicated` ones appended again in turn), each over the env of `settings`."""
    settings = dict(settings or {})
    variants = {"own": BankVariant(settings)}
    for count in (1, 2):
        variants[f"without-{count}"] = BankVariant(settings, remove=tuple(spare[:count]))
    for count in range(1, 5):
        variants[f"with-{count}-duplicate{'s' * (count > 1)}"] = BankVariant(
            settings, duplicate=tuple(duplicated[:count]))
    return variants


def edited_rows(controller_names: tuple[str, ...], variant: BankVariant) -> np.ndarray:
    """The bank rows of `variant` over a bank of `controller_names`; a ValueError naming
    any controller the bank lacks, or the null controller in `remove`."""
    unknown = [n for n in variant.remove + variant.duplicate if n not in controller_names]
    if unknown:
        raise ValueError(f"no controller {', '.join(unknown)} in the bank "
                         f"({', '.join(controller_names)})")
    if controller_names[0] in variant.remove:
        raise ValueError("the null controller cannot be removed")
    kept = [i for i, name in enumerate(controller_names) if name not in variant.remove]
    return np.array(kept + [controller_names.index(n) for n in variant.duplicate], np.int32)


def make_variant(task: str, variant: str, split: str = "train", impl: str = "jax",
                 max_envs: int = 1, **settings):
    """Task `task`'s env on `split` with settings `settings`, its bank as its
    `TaskSpec.bank_variants[variant]` says; a ValueError listing the variants otherwise."""
    import tasks

    variants = tasks.spec(task).bank_variants
    if variant not in variants:
        raise ValueError(f"task {task!r} has no bank variant {variant!r}; it has "
                         f"{', '.join(variants) or 'none'}")
    chosen = variants[variant]
    env = tasks.make(task, split, impl, max_envs, **{**settings, **chosen.settings})
    return EditedBank(env, edited_rows(env.controller_names, chosen))

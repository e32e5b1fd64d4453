"""The paper's epsilon action noise (Section 5.2): one home for every environment that uses it."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces


def check_epsilon(epsilon: float) -> float:
    """
    Validate a noise level: a probability in [0, 1].

    :param epsilon: the probability that an action is replaced.
    """
    if not 0.0 <= float(epsilon) <= 1.0:
        raise ValueError(f"epsilon is a probability and must be in [0, 1], got {epsilon}")
    return float(epsilon)


def noisy_action(rng: np.random.Generator, action: int, n_actions: int, epsilon: float) -> tuple[int, bool]:
    """
    With probability ``epsilon`` replace ``action`` by one drawn uniformly from all ``n_actions``
    (possibly the same one), as in the authors' code.

    :param rng: the environment's generator.
    :param action: the action chosen.
    :param n_actions: the number of actions.
    :param epsilon: the probability of the replacement.
    :return: the action carried out and whether it was drawn at random.
    """
    if epsilon > 0.0 and rng.random() < epsilon:
        return int(rng.integers(n_actions)), True
    return int(action), False


def noisy_actions(
    rngs: list[np.random.Generator], actions: np.ndarray, n_actions: int, epsilon: float
) -> tuple[np.ndarray, np.ndarray]:
    """
    :func:`noisy_action` for a batch of copies, copy ``i`` drawing from ``rngs[i]``.

    Each copy draws from its own generator, in the order the single environment does, so that a
    batched environment equals its single copies step for step: the draws cannot be one numpy
    call, and at ``epsilon = 0`` there are none.

    :param rngs: one generator per copy.
    :param actions: ``(B,)`` actions chosen.
    :param n_actions: the number of actions.
    :param epsilon: the probability of the replacement.
    :return: ``(B,)`` actions carried out and ``(B,)`` whether each was drawn at random.
    """
    replaced = np.zeros(len(actions), dtype=bool)
    if epsilon == 0.0:
        return actions, replaced
    carried_out = actions.copy()
    for i, rng in enumerate(rngs):
        carried_out[i], replaced[i] = noisy_action(rng, int(actions[i]), n_actions, epsilon)
    return carried_out, replaced


def noisy_box_action(rng: np.random.Generator, action: Any, space: spaces.Box, epsilon: float) -> tuple[Any, bool]:
    """
    :func:`noisy_action` for a bounded ``Box`` action space: with probability ``epsilon`` the
    action is replaced by one drawn uniformly within the bounds (not in the paper, whose actions
    are discrete).

    :param rng: the environment's generator.
    :param action: the action chosen.
    :param space: the action space, with finite bounds.
    :param epsilon: the probability of the replacement.
    :return: the action carried out and whether it was drawn at random.
    """
    if epsilon > 0.0 and rng.random() < epsilon:
        return rng.uniform(space.low, space.high).astype(space.dtype), True
    return action, False

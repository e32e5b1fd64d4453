"""
What a collection of episodes keeps and checks at every step, one home for the training rollouts
and the evaluation: the running tallies of each environment's episode, the paper's ``%obs``, and the
refusal of a non-finite value from the environment.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def obs_fraction(acquisitions: np.ndarray, lengths: np.ndarray) -> float:
    """
    The paper's ``%obs`` (Section 5): acquisitions / steps of each episode, averaged over the
    episodes (the authors' definition), for the evaluation and the training logs alike.

    :param acquisitions: acquisitions of each episode.
    :param lengths: steps of each episode.
    """
    return float((np.asarray(acquisitions, dtype=float) / np.asarray(lengths)).mean())


def check_finite(what: str, values: np.ndarray | dict[str, np.ndarray], step: int) -> None:
    """
    Refuse a NaN or an infinity from the environment where it appears, before it reaches a
    batch: one would turn every parameter into NaN at the next update, and what was trained so
    far (the model as it is now) would be lost with it.

    :param what: ``"observations"`` or ``"rewards"``.
    :param values: a step's values, an array or a dict of arrays (batch first).
    :param step: the environment steps taken so far.
    :raises ValueError: naming the environments and the key.
    """
    for key, array in values.items() if isinstance(values, dict) else [("", values)]:
        if array.dtype.kind == "f" and not np.isfinite(array).all():
            bad = np.flatnonzero(~np.isfinite(array).reshape(len(array), -1).all(axis=-1))
            where = f"{what}[{key!r}]" if key else what
            raise ValueError(
                f"the environment returned a NaN or an infinity in {where} of environments {bad.tolist()} at step "
                f"{step}: the model is left as it was after its last update (save it with model.save)"
            )


class EpisodeTally:
    """
    The task return, acquisitions and length of the episode running in each environment, for
    the statistics the paper reports; one home for the training rollouts and the evaluation.

    :param n_envs: environments.
    """

    def __init__(self, n_envs: int) -> None:
        self.task_return = np.zeros(n_envs)
        self.acquired = np.zeros(n_envs)
        self.length = np.zeros(n_envs, dtype=np.int64)

    def add(self, idx: int | slice, task_reward: Any, acquired: Any) -> None:
        """
        One step in the environments ``idx``.

        :param idx: the environments stepped.
        :param task_reward: their task reward at this step (without the cost).
        :param acquired: whether each acquired ``y`` at this step.
        """
        self.task_return[idx] += task_reward
        self.acquired[idx] += acquired
        self.length[idx] += 1

    def close(self, idx: int) -> tuple[float, float, int]:
        """
        The finished episode of environment ``idx`` (task return, acquisitions, length); the next starts at 0.

        :param idx: the environment whose episode ended.
        """
        episode = float(self.task_return[idx]), float(self.acquired[idx]), int(self.length[idx])
        self.task_return[idx] = self.acquired[idx] = self.length[idx] = 0
        return episode

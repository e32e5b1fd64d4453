"""Returns and variance-reduction terms of the recurrent policy gradient (Sections 3.2 and 4.2)."""

from __future__ import annotations

import numpy as np


def discounted_returns(rewards: np.ndarray, mask: np.ndarray, gamma: float) -> np.ndarray:
    """
    Discounted reward-to-go ``R_t = sum_{k >= t} gamma^(k - t) r_k`` of each episode (Section 3.2).

    Episodes are complete, so nothing is bootstrapped: the paper's objective is a
    finite-horizon return, and a time-limit truncation ends the sum like a termination.

    :param rewards: rewards of a padded batch, shape ``(T, B)``.
    :param mask: ``True`` on the valid steps of each episode, shape ``(T, B)``; padding after
        an episode's end holds no reward.
    :param gamma: discount factor.
    :return: the returns, shape ``(T, B)``, zero on the padding.
    """
    rewards = np.where(mask, rewards, 0.0)
    returns = np.zeros_like(rewards, dtype=np.float64)
    running = np.zeros(rewards.shape[1], dtype=np.float64)
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = rewards[t] + gamma * running
        returns[t] = running
    return returns


def gae_advantages(rewards: np.ndarray, values: np.ndarray, mask: np.ndarray, gamma: float, gae_lambda: float) -> np.ndarray:
    """
    Generalised advantage estimates (Schulman et al., 2016) of complete episodes,
    ``A_t = sum_k (gamma lambda)^k delta_{t+k}`` with ``delta_t = r_t + gamma V_{t+1} - V_t`` and
    no value after an episode's last step (its return is complete: nothing is bootstrapped past
    it). ``gae_lambda = 1`` gives the Monte-Carlo return minus ``V_t``; 0 the one-step error.
    Not in the paper: the fast path's option of more learning per batch.

    :param rewards: ``(T, B)`` rewards of a padded batch.
    :param values: ``(T, B)`` the critic's values.
    :param mask: ``(T, B)``, True on the valid steps.
    :param gamma: discount factor.
    :param gae_lambda: the weight of the longer estimates, in [0, 1].
    :return: ``(T, B)`` advantages, zero on the padding.
    """
    rewards = np.where(mask, rewards, 0.0)
    values = np.where(mask, values, 0.0)
    advantages = np.zeros_like(rewards, dtype=np.float64)
    running = np.zeros(rewards.shape[1], dtype=np.float64)
    next_value = np.zeros(rewards.shape[1], dtype=np.float64)
    for t in range(rewards.shape[0] - 1, -1, -1):
        delta = rewards[t] + gamma * next_value - values[t]
        running = delta + gamma * gae_lambda * running
        advantages[t] = running
        next_value = values[t]
    return np.where(mask, advantages, 0.0)


class MovingAverageBaseline:
    """
    The paper's variance-reduction term ``b_t`` (Section 3.2 and equation 4): one value per time
    step, an exponential moving average of the return-to-go observed at that step.

    The authors' code updates it once per trajectory (rates 0.4 and 0.6), so that after a batch
    of 32 episodes it holds mostly the last few episodes' returns. Here it is updated once per
    batch, moving by ``rate`` toward the mean return of the batch's episodes that reached step
    ``t``: a different and steadier average (the mean of 32 returns, remembered over batches),
    chosen because a baseline made of a handful of single returns is as noisy as they are.
    Advantages use the values from before the update, so that an episode's own return never
    enters its baseline.

    :param rate: weight of the newest batch mean in the average, in ``(0, 1]``.
    """

    def __init__(self, rate: float = 0.5) -> None:
        if not 0.0 < rate <= 1.0:
            raise ValueError(f"baseline rate must be in (0, 1], got {rate}")
        self.rate = rate
        self.values = np.zeros(0, dtype=np.float64)
        self.seen = np.zeros(0, dtype=bool)

    def __call__(self, horizon: int) -> np.ndarray:
        """The current ``b_t`` for ``t < horizon``, shape ``(horizon,)``; zero where never observed."""
        out = np.zeros(horizon, dtype=np.float64)
        n = min(horizon, self.values.shape[0])
        out[:n] = self.values[:n]
        return out

    def update(self, returns: np.ndarray, mask: np.ndarray) -> None:
        """
        Fold a batch of returns into the average.

        :param returns: returns of a padded batch, shape ``(T, B)``.
        :param mask: valid steps, shape ``(T, B)``.
        """
        horizon = returns.shape[0]
        if horizon > self.values.shape[0]:
            grow = horizon - self.values.shape[0]
            self.values = np.concatenate([self.values, np.zeros(grow)])
            self.seen = np.concatenate([self.seen, np.zeros(grow, dtype=bool)])
        counts = mask.sum(axis=1)
        reached = counts > 0
        means = np.where(reached, (returns * mask).sum(axis=1) / np.maximum(counts, 1), 0.0)
        current = self.values[:horizon]
        # The first observation of a time step initialises it instead of being averaged with zero.
        first = reached & ~self.seen[:horizon]
        blended = (1.0 - self.rate) * current + self.rate * means
        self.values[:horizon] = np.where(first, means, np.where(reached, blended, current))
        self.seen[:horizon] |= reached

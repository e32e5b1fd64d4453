"""A buffer of complete episodes, padded into ``(T, B)`` batches for whole-episode BPTT."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.utils import get_device

Obs = np.ndarray | dict[str, np.ndarray]
TensorObs = th.Tensor | dict[str, th.Tensor]


@dataclass
class EpisodeBatch:
    """
    A batch of ``B`` complete episodes, time-major and padded to the longest one ``T``.

    :param observations: ``(T, B, ...)`` tensors (a dict of them for a ``Dict`` space).
    :param actions: the policy's recorded actions, ``(T, B, k)`` int64 (float32 with a Gaussian
        actor): the environment action, then any internal action of the policy.
    :param rewards: the rewards the environment returned (the budgeted ``r*`` for BONN), ``(T, B)``.
    :param task_rewards: ``info["task_reward"]`` where present, otherwise the reward, ``(T, B)``.
    :param log_probs: the log-probabilities of the actions at sampling time, ``(T, B)``.
    :param mask: ``True`` on the valid steps, ``(T, B)``.
    :param lengths: episode lengths, ``(B,)``.
    """

    observations: TensorObs
    actions: th.Tensor
    rewards: np.ndarray
    task_rewards: np.ndarray
    log_probs: th.Tensor
    mask: th.Tensor
    lengths: np.ndarray


class EpisodeBuffer:
    """
    Stores the steps of a collection and the extent of each complete episode in it.

    It takes the constructor arguments of SB3's rollout buffers, so that
    ``OnPolicyAlgorithm._setup_model`` builds it through ``rollout_buffer_class``; its size is
    counted in episodes, not steps, and it grows as the episodes run.

    :param buffer_size: the number of complete episodes per batch.
    :param observation_space: observation space of the (vectorised) environment.
    :param action_space: action space of the environment.
    :param device: torch device of the batches.
    :param gamma: discount factor (the algorithm computes the returns; kept for the protocol).
    :param gae_lambda: the algorithm's (it computes the returns and advantages of whole episodes; kept for the protocol).
    :param n_envs: number of parallel environments.
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        gamma: float = 0.99,
        gae_lambda: float = 1.0,
        n_envs: int = 1,
    ) -> None:
        self.buffer_size = buffer_size
        self.observation_space = observation_space
        self.action_space = action_space
        self.device = get_device(device)
        self.gamma = gamma
        self.gae_lambda = gae_lambda
        self.n_envs = n_envs
        self.reset()

    def reset(self) -> None:
        """Forget every step and episode, and start a recorded episode in every environment."""
        self._obs: list[Obs] = []
        self._actions: list[np.ndarray] = []
        self._rewards: list[np.ndarray] = []
        self._task_rewards: list[np.ndarray] = []
        self._log_probs: list[np.ndarray] = []
        self._start = np.zeros(self.n_envs, dtype=np.int64)
        self.episodes: list[tuple[int, int, int]] = []  # (env index, first step, length)

    @property
    def n_steps(self) -> int:
        """Vectorised steps stored so far."""
        return len(self._actions)

    def add(
        self,
        obs: Obs,
        actions: np.ndarray,
        rewards: np.ndarray,
        task_rewards: np.ndarray,
        log_probs: np.ndarray,
    ) -> None:
        """
        Store one vectorised step.

        :param obs: the observations the actions were chosen from, ``(n_envs, ...)``.
        :param actions: recorded actions, ``(n_envs, k)``.
        :param rewards: rewards returned by the environment, ``(n_envs,)``.
        :param task_rewards: task rewards, ``(n_envs,)``.
        :param log_probs: log-probabilities of ``actions``, ``(n_envs,)``.
        """
        # VecEnvs hand out fresh arrays at every step, so they are kept without a copy.
        self._obs.append(obs)
        self._actions.append(actions)
        self._rewards.append(rewards)
        self._task_rewards.append(task_rewards)
        self._log_probs.append(log_probs)

    def end_episode(self, env_idx: int) -> None:
        """
        Close the episode of environment ``env_idx``, whose last step is the last one added.

        :param env_idx: the environment whose episode ended.
        """
        start = int(self._start[env_idx])
        self.episodes.append((env_idx, start, self.n_steps - start))
        self._start[env_idx] = self.n_steps

    def get(self) -> EpisodeBatch:
        """The recorded episodes as one padded, time-major batch."""
        if not self.episodes:
            raise RuntimeError("the buffer holds no complete episode")
        env_idx = np.array([e[0] for e in self.episodes])
        starts = np.array([e[1] for e in self.episodes])
        lengths = np.array([e[2] for e in self.episodes])
        horizon = int(lengths.max())
        t = np.arange(horizon)[:, None]
        mask = t < lengths[None, :]
        # Padding repeats an episode's last step; the mask keeps it out of every sum.
        step_idx = starts[None, :] + np.minimum(t, lengths[None, :] - 1)
        envs = np.broadcast_to(env_idx[None, :], step_idx.shape)

        def pad(steps: list[np.ndarray]) -> np.ndarray:
            # One concatenation (a quarter of np.stack's cost over a few hundred small arrays).
            return np.concatenate(steps).reshape(len(steps), *steps[0].shape)[step_idx, envs]

        if isinstance(self._obs[0], dict):
            observations: TensorObs = {
                k: th.as_tensor(pad([o[k] for o in self._obs]), device=self.device)  # type: ignore[index]
                for k in self._obs[0]
            }
        else:
            observations = th.as_tensor(pad(self._obs), device=self.device)  # type: ignore[arg-type]
        return EpisodeBatch(
            observations=observations,
            actions=th.as_tensor(pad(self._actions), device=self.device),
            rewards=np.where(mask, pad(self._rewards), 0.0),
            task_rewards=np.where(mask, pad(self._task_rewards), 0.0),
            log_probs=th.as_tensor(pad(self._log_probs), device=self.device),
            mask=th.as_tensor(mask, device=self.device),
            lengths=lengths,
        )

"""The contract between a recurrent policy and the episode-batch policy gradient."""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3.common.utils import obs_as_tensor
from torch import nn

from sb3_bonn.common.acquisition import check_action_space
from sb3_bonn.common.distributions import (
    categorical_log_prob,
    categorical_log_prob_entropy,
    gaussian_log_prob_entropy,
    sample_categorical,
    sample_gaussian,
)

TensorObs = th.Tensor | dict[str, th.Tensor]
RecurrentState = tuple[th.Tensor, ...]
# A lazy environment's y for a step's acquisition choices (sb3_bonn.common.acquisition.LazyObservation.acquire).
Acquire = Callable[[np.ndarray], np.ndarray]


def acquirer(observation: Any) -> Acquire | None:
    """
    How to buy ``y`` on ``observation``: its ``acquire`` for an observation of an environment that
    supplies ``y`` lazily (a :class:`~sb3_bonn.common.acquisition.LazyObservation`), else ``None``.

    :param observation: an observation as the environment returned it.
    """
    return getattr(observation, "acquire", None)


class EpisodeEvaluation(NamedTuple):
    """
    What a policy says of a padded batch of whole episodes, each field ``(T, B)``.

    :param log_prob: log-probability of the recorded action at each step (for BONN, of
        ``sigma_t`` and ``a_t`` together).
    :param entropy: entropy of the policy's choices at each step.
    :param values: the learned value baseline at each step (an A2C-style critic on the
        recurrent state); it must not depend on the action of its own step.
    :param gate_entropy: for a policy with an acquisition gate, the entropy of ``sigma_t`` alone
        (part of ``entropy``), which BONN's ``gate_ent_coef`` rewards on its own; ``None`` otherwise.
    """

    log_prob: th.Tensor
    entropy: th.Tensor
    values: th.Tensor
    gate_entropy: th.Tensor | None = None


class EpisodicRecurrentPolicy(BasePolicy):
    """
    Base of the recurrent policies that the episode-batch policy gradient trains.

    A subclass builds its networks (``value_net`` among them, the critic of the learned value
    baseline, which the algorithm clips apart), sets ``state_sizes``, calls
    :meth:`_make_optimizer`, and
    implements :meth:`step` (one time step of ``n`` environments, used to act) and
    :meth:`evaluate_episodes` (a whole padded batch, used to learn). :meth:`predict` follows
    SB3's recurrent contract (that of sb3-contrib's ``RecurrentPPO``), so ``evaluate_policy``
    and ``EvalCallback`` work unchanged.

    :param observation_space: observation space.
    :param action_space: action space of the environment.
    :param lr_schedule: learning-rate schedule (its initial value sets the optimizer).
    :param use_sde: must be False (for the ``OnPolicyAlgorithm`` protocol).
    :param features_extractor_class: the features extractor of the observation.
    :param features_extractor_kwargs: its keyword arguments.
    :param normalize_images: whether to divide image observations by 255.
    :param optimizer_class: the optimizer, Adam by default (Section 5.1).
    :param optimizer_kwargs: its keyword arguments, without the learning rate.
    :param fast: on a CPU device, act during the collections with the numpy kernel of the
        policy (:meth:`numpy_kernel`) and run the update's recurrence through the hand-written
        BPTT of :mod:`sb3_bonn.common.kernels`: the same model, the same values and gradients
        for the same draws, at a fraction of the calls. ``False``: the torch reference path.
    """

    state_sizes: tuple[int, ...]
    value_net: th.nn.Module
    actor_space: spaces.Discrete | spaces.Box
    action_net: nn.Linear
    log_std: nn.Parameter | None

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        use_sde: bool = False,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        fast: bool = True,
    ) -> None:
        if use_sde:
            raise ValueError("state-dependent exploration is not offered: the Gaussian actor's log_std is state-independent")
        check_action_space(action_space, type(self).__name__)
        super().__init__(
            observation_space,
            action_space,
            features_extractor_class,
            features_extractor_kwargs,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
        )
        self.fast = bool(fast)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        # A policy loaded on its own (``BonnPolicy.load``) acts; its optimizer needs only a rate.
        data["lr_schedule"] = self._dummy_schedule
        data.update(optimizer_class=self.optimizer_class, optimizer_kwargs=self.optimizer_kwargs, fast=self.fast)
        return data

    @property
    def uses_kernels(self) -> bool:
        """Whether the fast path's numpy kernels run (``fast`` asked, on a CPU device)."""
        return self.fast and self.device.type == "cpu"

    def numpy_kernel(self) -> PolicyKernel | None:
        """
        The policy's rollout step in numpy over views of its parameters (``None``: none for this
        configuration, the torch step is used).
        """
        return None

    def rollout_stepper(self, n_envs: int) -> RolloutStepper:
        """
        What acts in ``n_envs`` environments through a collection, keeping their recurrent state:
        the numpy kernel when :attr:`uses_kernels` and the policy has one, otherwise :meth:`step`.

        :param n_envs: environments.
        """
        kernel = self.numpy_kernel() if self.uses_kernels else None
        return RolloutStepper(self, n_envs) if kernel is None else KernelStepper(kernel, n_envs)

    def _make_actor(self, actor_space: spaces.Space, latent_dim: int, log_std_init: float) -> None:
        """
        The actor's last layer on its ``latent_dim`` state: the logits of a softmax over a
        ``Discrete`` space (the paper's actor), or for a ``Box`` the mean of a diagonal Gaussian
        whose log standard deviation is a state-independent parameter ``log_std`` started at
        ``log_std_init``, as SB3's ``DiagGaussianDistribution``. The Gaussian is not in the paper,
        whose actions are discrete; it samples without squashing, its samples are clipped into the
        bounds only on their way to the environment (:meth:`env_actions`), and the
        log-probabilities are those of the unclipped samples, as SB3's PPO and A2C do.

        :param actor_space: the space of the actor's own action (for BONN, without ``sigma``).
        :param latent_dim: the size of the state the layer reads.
        :param log_std_init: the Gaussian's initial log standard deviation (unused for ``Discrete``).
        """
        self.actor_space = actor_space  # type: ignore[assignment]
        if isinstance(actor_space, spaces.Box):
            self.action_net = nn.Linear(latent_dim, actor_space.shape[0])
            self.log_std = nn.Parameter(th.full((actor_space.shape[0],), float(log_std_init)))
        else:
            assert isinstance(actor_space, spaces.Discrete)
            self.action_net = nn.Linear(latent_dim, int(actor_space.n))
            self.register_parameter("log_std", None)

    @property
    def actor_width(self) -> int:
        """The actor's columns in a recorded action: 1 (the index) for ``Discrete``, ``d`` for a ``Box``."""
        return self.actor_space.shape[0] if isinstance(self.actor_space, spaces.Box) else 1

    @property
    def actor_draws(self) -> int:
        """The uniform draws the actor takes per step: 1 for ``Discrete``, ``2 d`` (Box-Muller) for a ``Box``."""
        return 2 * self.actor_width if isinstance(self.actor_space, spaces.Box) else 1

    @property
    def action_dtype(self) -> th.dtype:
        """The dtype of the recorded actions: int64 for discrete choices, float32 with a Gaussian actor."""
        return th.float32 if isinstance(self.actor_space, spaces.Box) else th.int64

    def _act(self, h: th.Tensor, deterministic: bool, uniforms: th.Tensor | None = None) -> tuple[th.Tensor, th.Tensor]:
        """
        The actor's draw from the states ``h`` ``(n, H)``: the action's columns ``(n, m)`` in
        :attr:`action_dtype` and their log-probabilities ``(n,)``.

        :param h: the actor's states.
        :param deterministic: the most likely action instead.
        :param uniforms: ``(n, actor_draws)`` draws in [0, 1) (the kernel's); ``None``: torch's sampling.
        """
        out = self.action_net(h)
        if self.log_std is None:
            action = sample_categorical(out, deterministic, None if uniforms is None else uniforms[:, 0])
            return action.unsqueeze(-1), categorical_log_prob(out, action)
        action = sample_gaussian(out, self.log_std, deterministic, uniforms)
        return action, gaussian_log_prob_entropy(out, self.log_std, action)[0]

    def _actor_log_prob_entropy(self, h: th.Tensor, columns: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """
        Log-probabilities and entropies ``(...)`` of the recorded actor columns ``(..., m)``, given
        the states ``h`` ``(..., H)``.

        :param h: the actor's states.
        :param columns: the actor's part of the recorded actions.
        """
        out = self.action_net(h)
        if self.log_std is None:
            return categorical_log_prob_entropy(out, columns[..., 0].long())
        return gaussian_log_prob_entropy(out, self.log_std, columns.float())

    def _make_optimizer(self, lr_schedule: Schedule) -> None:
        """Create the optimizer over every parameter, once the networks exist."""
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]

    def initial_state(self, n_envs: int) -> RecurrentState:
        """
        The recurrent state at the start of an episode: zeros, one tensor per entry of ``state_sizes``.

        :param n_envs: environments.
        """
        return tuple(th.zeros(n_envs, size, device=self.device) for size in self.state_sizes)

    @staticmethod
    def reset_state(state: RecurrentState, episode_starts: th.Tensor) -> RecurrentState:
        """
        Zero the state of the environments whose episode starts now (``episode_starts`` is ``(n,)``).

        :param state: the state of ``n`` environments.
        :param episode_starts: ``(n,)``, 1 where an episode starts.
        """
        keep = (1.0 - episode_starts.float()).unsqueeze(-1)
        return tuple(s * keep for s in state)

    @abstractmethod
    def step(
        self,
        obs: TensorObs,
        state: RecurrentState,
        deterministic: bool = False,
        uniforms: th.Tensor | None = None,
        acquire: Acquire | None = None,
    ) -> tuple[th.Tensor, th.Tensor, RecurrentState]:
        """
        Act at one time step in ``n`` environments.

        :param obs: the observations, batch first (``n``).
        :param state: the recurrent state after the previous step.
        :param deterministic: take the most likely choices instead of sampling.
        :param uniforms: ``(n, d)`` draws in [0, 1) that the choices are made from, as the numpy
            kernel makes them (the parity of the two paths is tested this way); ``None``: torch's sampling.
        :param acquire: for an environment that supplies ``y`` lazily, what gives ``y`` for the
            step's acquisition choices (``obs["y"]`` is zeros); ``None``: ``obs`` holds ``y``.
        :return: the recorded actions ``(n, k)`` in :attr:`action_dtype` (the environment action
            first, see :meth:`env_actions`), their log-probabilities ``(n,)`` and the new state.
        """

    @abstractmethod
    def evaluate_episodes(self, obs: TensorObs, actions: th.Tensor) -> EpisodeEvaluation:
        """
        Replay a padded batch of whole episodes from the initial state, with gradients.

        :param obs: observations ``(T, B, ...)``.
        :param actions: the recorded actions ``(T, B, k)``.
        :return: log-probabilities, entropies and values, each ``(T, B)``. Padding after an
            episode's end holds values that the caller masks out.
        """

    def env_actions(self, actions: np.ndarray) -> np.ndarray:
        """
        The environment's part of recorded actions ``(n, k)``: what ``VecEnv.step`` takes.

        :param actions: recorded actions ``(n, k)``.
        """
        if isinstance(self.action_space, spaces.Discrete):
            return actions[:, 0]
        if isinstance(self.action_space, spaces.Box):
            # Clipped into the bounds on the way to the environment, as SB3 clips; the recorded,
            # unclipped sample is what the log-probabilities are of.
            return np.clip(actions[:, : self.action_space.shape[0]], self.action_space.low, self.action_space.high)
        assert isinstance(self.action_space, spaces.MultiDiscrete)
        return actions[:, : len(self.action_space.nvec)]

    def acquisitions(self, actions: np.ndarray) -> np.ndarray:
        """
        Whether each recorded action used the costly observation ``y``; a plain recurrent policy always does.

        :param actions: recorded actions ``(..., k)``.
        """
        return np.ones(actions.shape[:-1], dtype=np.float64)

    def batch_statistics(self, actions: np.ndarray, mask: np.ndarray) -> dict[str, float]:
        """
        Logger keys and values about a batch's recorded actions ``(T, B, k)`` (nothing by default).

        :param actions: the batch's recorded actions ``(T, B, k)``.
        :param mask: ``(T, B)``, 1 on recorded steps.
        """
        return {}

    def _features(self, obs: TensorObs, lead_dims: int) -> th.Tensor:
        """
        Features of observations with ``lead_dims`` batch axes in front (1 for ``(n, ...)``,
        2 for ``(T, B, ...)``), through SB3's preprocessing and the features extractor.
        """
        first = next(iter(obs.values())) if isinstance(obs, dict) else obs
        lead = first.shape[:lead_dims]
        if isinstance(obs, dict):
            flat: TensorObs = {k: v.flatten(0, lead_dims - 1) for k, v in obs.items()}
        else:
            flat = obs.flatten(0, lead_dims - 1)
        return self.extract_features(flat, self.features_extractor).reshape(*lead, -1)

    def _predict(  # type: ignore[override]
        self,
        observation: TensorObs,
        state: RecurrentState,
        episode_starts: th.Tensor,
        deterministic: bool = False,
        acquire: Acquire | None = None,
    ) -> tuple[th.Tensor, RecurrentState]:
        actions, _, state = self.step(observation, self.reset_state(state, episode_starts), deterministic, acquire=acquire)
        return actions, state

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """
        Act from an observation and the recurrent state, as SB3's recurrent policies do.

        :param observation: the observation (batched or not); one of an environment that supplies
            ``y`` lazily buys it for the environments that acquire (see :func:`acquirer`).
        :param state: the state returned by the previous call, ``None`` at the first one.
        :param episode_start: which environments start an episode now (their state is reset).
        :param deterministic: take the most likely choices instead of sampling.
        :return: the environment actions and the next state (a tuple of ``(n, size)`` arrays).
        """
        self.set_training_mode(False)
        acquire = acquirer(observation)  # taken first: obs_to_tensor works on a copy
        obs_tensor, vectorized_env = self.obs_to_tensor(observation)
        first = next(iter(obs_tensor.values())) if isinstance(obs_tensor, dict) else obs_tensor
        n_envs = first.shape[0]
        with th.inference_mode():
            if state is None:
                states = self.initial_state(n_envs)
            else:
                states = tuple(th.as_tensor(s, dtype=th.float32, device=self.device) for s in state)
            starts = th.zeros(n_envs) if episode_start is None else th.as_tensor(episode_start, dtype=th.float32)
            actions, states = self._predict(obs_tensor, states, starts.to(self.device), deterministic, acquire)
        env_actions = self.env_actions(actions.cpu().numpy())
        if not vectorized_env:
            env_actions = env_actions.squeeze(axis=0)
        return env_actions, tuple(s.cpu().numpy() for s in states)


class RolloutStepper:
    """
    Acts through a collection with the policy's torch :meth:`~EpisodicRecurrentPolicy.step` (the
    reference path), holding the recurrent state of its environments.

    :param policy: the policy.
    :param n_envs: environments.
    """

    def __init__(self, policy: EpisodicRecurrentPolicy, n_envs: int) -> None:
        self.policy = policy
        self.state = policy.initial_state(n_envs)

    def __call__(self, obs: np.ndarray | dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """
        Act on a step's observations: the recorded actions ``(n, k)`` and their log-probabilities ``(n,)``.

        :param obs: the observations of the ``n`` environments.
        """
        # Nothing of the collection is differentiated (the update recomputes whole episodes), and
        # inference mode makes a step of the small networks about a fifth cheaper than no_grad.
        with th.inference_mode():
            actions, log_probs, self.state = self.policy.step(
                obs_as_tensor(obs, self.policy.device),  # type: ignore[arg-type]
                self.state,
                acquire=acquirer(obs),
            )
        return actions.cpu().numpy(), log_probs.cpu().numpy()

    def reset(self, dones: np.ndarray) -> None:
        """
        Start the state afresh in the environments whose episode ended.

        :param dones: ``(n,)`` bools.
        """
        self.state = self.policy.reset_state(self.state, th.as_tensor(dones, device=self.policy.device))


class PolicyKernel:
    """
    A policy's rollout step in numpy (the fast path): :meth:`step` mirrors the policy's torch
    ``step`` layer for layer on views of the same parameters, and gives the same actions and
    log-probabilities for the same uniform draws.

    :param state_sizes: the sizes of the recurrent state's parts, as the policy's.
    :param n_draws: uniform draws a step takes per environment.
    """

    def __init__(self, state_sizes: tuple[int, ...], n_draws: int) -> None:
        self.state_sizes = state_sizes
        self.n_draws = n_draws

    @abstractmethod
    def step(
        self,
        obs: Any,
        state: tuple[np.ndarray, ...],
        uniforms: np.ndarray,
        deterministic: bool = False,
        acquire: Acquire | None = None,
    ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        """
        One step in ``n`` environments.

        :param obs: their observations (numpy, batch first).
        :param state: the recurrent state, numpy arrays ``(n, size)``.
        :param uniforms: ``(n, n_draws)`` draws in [0, 1).
        :param deterministic: the most likely choices instead.
        :param acquire: a lazy ``y`` for the step's acquisition choices, as the policy's ``step`` takes it.
        :return: the recorded actions ``(n, k)`` (int64, or float32 with a Gaussian actor), their
            log-probabilities ``(n,)`` and the new state.
        """


class KernelStepper(RolloutStepper):
    """
    Acts through a collection with a :class:`PolicyKernel`, its draws from numpy's global
    generator (seeded by SB3's ``set_random_seed`` and saved in the checkpoints).

    :param kernel: the policy's numpy kernel.
    :param n_envs: environments.
    """

    def __init__(self, kernel: PolicyKernel, n_envs: int) -> None:
        self.kernel = kernel
        self.n_envs = n_envs
        self.state_np = tuple(np.zeros((n_envs, size), dtype=np.float32) for size in kernel.state_sizes)

    def __call__(self, obs: np.ndarray | dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        uniforms = np.random.random_sample((self.n_envs, self.kernel.n_draws))
        actions, log_probs, self.state_np = self.kernel.step(obs, self.state_np, uniforms, acquire=acquirer(obs))
        return actions, log_probs

    def reset(self, dones: np.ndarray) -> None:
        for part in self.state_np:
            part[dones] = 0.0

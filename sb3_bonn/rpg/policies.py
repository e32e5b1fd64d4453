"""The recurrent policy of the R-PG baseline (Section 3.2 of the paper)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, CombinedExtractor, FlattenExtractor
from stable_baselines3.common.type_aliases import Schedule
from torch import nn

from sb3_bonn.common import kernels as K
from sb3_bonn.common.policies import (
    Acquire,
    EpisodeEvaluation,
    EpisodicRecurrentPolicy,
    PolicyKernel,
    RecurrentState,
    TensorObs,
)
from sb3_bonn.common.torch_layers import make_extractor


def refuse_lazy(acquire: Acquire | None) -> None:
    """
    Refuse a lazy ``y``: R-PG sees the whole observation at every step, there is nothing to buy.

    :param acquire: what a lazy environment's observation offers (``None``: an eager one).
    """
    if acquire is not None:
        raise TypeError("GruPolicy sees the whole observation at every step: it cannot act on a lazily supplied y")


class GruPolicy(EpisodicRecurrentPolicy):
    """
    A GRU over the full observation at every step, ``h_t = gru(relu(W o_t), h_{t-1})`` and
    ``a_t ~ softmax(f_act(h_t))``: the recurrent policy gradient (R-PG) that the paper compares
    BONN to, which sees the whole observation at every step and has no option model. Its input
    is the environment's observation alone: BONN's ``x`` also carries the previous action (as
    in the authors' code), which R-PG, whose every step observes everything, is not given.

    With a ``Box`` action space the actor is a diagonal Gaussian, its mean ``f_act(h_t)`` and a
    state-independent ``log_std``, as SB3's ``DiagGaussianDistribution`` (not in the paper; see
    :meth:`~sb3_bonn.common.policies.EpisodicRecurrentPolicy._make_actor`).

    :param observation_space: observation space (``Box``, ``Discrete`` or a flat ``Dict``).
    :param action_space: a ``Discrete`` action space, or a one-axis ``Box`` with finite bounds.
    :param lr_schedule: learning-rate schedule.
    :param n_repr: size of the linear + relu representation of the observation (0: none).
    :param n_gru: size of the GRU state.
    :param log_std_init: the Gaussian actor's initial log standard deviation (``Box`` actions;
        SB3's default, 0).
    :param use_sde: must be False.
    :param features_extractor_class: SB3's features extractor of the observation: by default it is
        flattened (``CombinedExtractor`` for a ``Dict`` observation, whose image keys go through
        ``NatureCNN``); :class:`~sb3_bonn.common.torch_layers.SmallCNN` or ``NatureCNN`` for an
        image. One that cannot take the observation space is refused when the policy is built.
    :param features_extractor_kwargs: its keyword arguments.
    :param normalize_images: whether to divide image observations by 255.
    :param optimizer_class: the optimizer.
    :param optimizer_kwargs: its keyword arguments.
    :param fast: act with the numpy kernel (:class:`GruKernel`) on a CPU device where the
        observation is a vector (or a ``Dict`` of them) and the extractor flattens it; otherwise
        (an image, another extractor) the torch step acts by itself. The update's GRU is torch's
        either way.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        n_repr: int = 16,
        n_gru: int = 16,
        log_std_init: float = 0.0,
        use_sde: bool = False,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        fast: bool = True,
    ) -> None:
        if not isinstance(action_space, (spaces.Discrete, spaces.Box)):
            raise TypeError(
                f"GruPolicy needs a Discrete or a Box action space, got {action_space}: R-PG observes everything, "
                "so pass the environment without an AcquisitionWrapper"
            )
        if n_repr < 0 or n_gru < 1:
            raise ValueError(f"GruPolicy needs n_repr >= 0 and n_gru >= 1, got n_repr={n_repr}, n_gru={n_gru}")
        if isinstance(observation_space, spaces.Dict) and features_extractor_class is FlattenExtractor:
            features_extractor_class = CombinedExtractor
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            use_sde=use_sde,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            fast=fast,
        )
        self.n_repr = n_repr
        self.n_gru = n_gru
        self.log_std_init = log_std_init
        self.state_sizes = (n_gru,)
        self.features_extractor = make_extractor(
            self.features_extractor_class,
            self.features_extractor_kwargs,
            observation_space,
            "the observation",
            normalize_images,
        )
        n_features = self.features_extractor.features_dim
        self.repr_net = nn.Sequential(nn.Linear(n_features, n_repr), nn.ReLU()) if n_repr else nn.Identity()
        self.gru = nn.GRU(n_repr or n_features, n_gru)
        self._make_actor(action_space, n_gru, log_std_init)
        self.value_net = nn.Linear(n_gru, 1)
        self._make_optimizer(lr_schedule)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            n_repr=self.n_repr,
            n_gru=self.n_gru,
            log_std_init=self.log_std_init,
            features_extractor_class=self.features_extractor_class,
            features_extractor_kwargs=self.features_extractor_kwargs,
        )
        return data

    def numpy_kernel(self) -> GruKernel | None:
        space = self.observation_space
        parts = space.spaces.values() if isinstance(space, spaces.Dict) else [space]
        default = self.features_extractor_class in (FlattenExtractor, CombinedExtractor)
        # Discrete parts are one-hot encoded by SB3's preprocessing, images divided by 255 (and a
        # Dict's go through NatureCNN): those stay with torch.
        vectors = all(isinstance(p, (spaces.Box, spaces.MultiBinary)) and not is_image_space(p) for p in parts)
        return GruKernel(self) if default and vectors else None

    def step(
        self,
        obs: TensorObs,
        state: RecurrentState,
        deterministic: bool = False,
        uniforms: th.Tensor | None = None,
        acquire: Acquire | None = None,
    ) -> tuple[th.Tensor, th.Tensor, RecurrentState]:
        refuse_lazy(acquire)
        inputs = self.repr_net(self._features(obs, lead_dims=1))
        _, h = self.gru(inputs.unsqueeze(0), state[0].unsqueeze(0))
        h = h.squeeze(0)
        action, log_prob = self._act(h, deterministic, uniforms)
        return action, log_prob, (h,)

    def evaluate_episodes(self, obs: TensorObs, actions: th.Tensor) -> EpisodeEvaluation:
        # Every step observes, so the whole batch goes through one GRU call; padding comes after
        # an episode's end and cannot reach its earlier steps.
        inputs = self.repr_net(self._features(obs, lead_dims=2))
        hidden, _ = self.gru(inputs)
        log_prob, entropy = self._actor_log_prob_entropy(hidden, actions)
        # The critic reads the state without shaping it (see BonnPolicy).
        return EpisodeEvaluation(log_prob, entropy, self.value_net(hidden.detach()).squeeze(-1))


class GruKernel(PolicyKernel):
    """
    :meth:`GruPolicy.step` in numpy on views of the policy's parameters (the fast path's rollout
    step): the observation flattened as SB3's ``FlattenExtractor`` (a ``Dict``'s keys in the
    space's order, as ``CombinedExtractor``), ``relu(W o + b)``, one GRU step, the action drawn
    by :class:`~sb3_bonn.common.kernels.ActorHead` (one uniform, or two per dimension of a ``Box``).

    :param policy: the policy whose layers it reads.
    """

    def __init__(self, policy: GruPolicy) -> None:
        super().__init__(policy.state_sizes, n_draws=policy.actor_draws)
        space = policy.observation_space
        self.keys = list(space.spaces) if isinstance(space, spaces.Dict) else None
        layer = policy.repr_net[0] if policy.n_repr else None
        self.repr = None if layer is None else (K.as_array(layer.weight), K.as_array(layer.bias))
        self.gru = K.GruCell(policy.gru)
        self.actor = K.ActorHead(policy.action_net, policy.log_std)

    def step(
        self,
        obs: Any,
        state: tuple[np.ndarray, ...],
        uniforms: np.ndarray,
        deterministic: bool = False,
        acquire: Acquire | None = None,
    ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        refuse_lazy(acquire)
        n = len(state[0])
        parts = [obs] if self.keys is None else [obs[k] for k in self.keys]
        features = np.concatenate([np.reshape(p, (n, -1)) for p in parts], axis=-1).astype(np.float32)
        inputs = features if self.repr is None else np.maximum(K.linear(features, *self.repr), 0.0)
        h, _ = self.gru.forward(self.gru.input_part(inputs), state[0])
        action, log_p = self.actor(h, uniforms, deterministic)
        return action, log_p.astype(np.float32), (h,)

"""The Budgeted Option Neural Network policy (Section 4.1 of the paper)."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import torch as th
import torch.nn.functional as F
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space, preprocess_obs
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import Schedule
from torch import nn

from sb3_bonn.common import kernels as K
from sb3_bonn.common.distributions import (
    bernoulli_log_prob,
    bernoulli_log_prob_entropy,
    categorical_log_prob,
    categorical_log_prob_entropy,
    sample_bernoulli,
    sample_categorical,
)
from sb3_bonn.common.policies import (
    Acquire,
    EpisodeEvaluation,
    EpisodicRecurrentPolicy,
    PolicyKernel,
    RecurrentState,
    TensorObs,
)
from sb3_bonn.common.torch_layers import make_extractor

OptionModel = Literal["gru", "linear"]
Gate = Literal["learned", "coin", "periodic"]
SURE = 50.0  # a logit whose Bernoulli is certain in float32, with finite log-probability and entropy


class BonnPolicy(EpisodicRecurrentPolicy):
    """
    BONN (Section 4.1, Algorithm 1), on the observations ``{"x", "y"}`` and the joint action
    ``(sigma, a)`` of :class:`~sb3_bonn.AcquisitionWrapper`.

    With ``x_t`` and ``y_t`` standing for their representations ``relu(W_x x_t)`` and
    ``relu(W_y y_t)`` (Section 5.1), each step is:

    - acquisition model: ``P(sigma_t = 1) = sigmoid(f_acq(h_{t-1}, x_t))``, ``f_acq`` linear
      over the concatenation, its bias at zero so that ``P`` starts near 0.5 (the authors' code
      sets it for 0.5; with ``h_{-1} = 0`` only the small random weights on ``x_0`` move it);
      nothing forces an acquisition at ``t = 0``;
    - option model, only when ``sigma_t = 1``: ``o_t = gru_opt([x_t, y_t], o_last)`` with
      ``o_last`` the last option computed, or, with ``option_model="linear"``, the feed-forward
      ``o_t = tanh(W [x_t, y_t])`` that the paper uses on CartPole and LunarLander (Section 5.2)
      and the authors' code uses everywhere;
    - actor model: ``h_t = o_t`` when ``sigma_t = 1``, else ``h_t = gru_act(x_t, h_{t-1})``;
      ``a_t ~ softmax(f_act(h_t))`` with ``f_act`` linear, or, for a ``Box`` action space (not
      in the paper), ``a_t ~ N(f_act(h_t), exp(log_std)^2)`` with a state-independent
      ``log_std`` as SB3's ``DiagGaussianDistribution``, the unclipped sample recorded and
      scored, clipped into the bounds only on its way to the environment;
    - the joint log-probability ``log P(sigma_t | h_{t-1}, x_t) + log P(a_t | h_t)`` of the
      update rule (equation 4).

    D-BONN (Section 4.3, ``n_options=K``): the option model holds ``K`` learned embeddings
    ``o^k`` and, on an acquisition, samples an index ``i_t ~ softmax_k l(o^k, x_t, y_t)`` with the
    differentiable score ``l(o^k, x, y) = o^k . (W [x, y] + b)``; the actor restarts from
    ``h_t = o^{i_t}``. The index is an internal action recorded as a third action column (the
    current option, -1 before the first), and ``log P(i_t | y_t)`` joins the log-probability on
    acquisition steps only (equation 5). The authors' code scores with a plain linear layer of
    ``[y, x, a_prev]``; the score here involves the embeddings, as the paper's ``l(o_{i_t}, y_t)``
    does, so that the embeddings are learned through the choice as well as through the actor.

    ``y_t`` enters nothing but the option model, whose output is selected only where
    ``sigma_t = 1``: on the other steps ``y_t`` reaches no action and no state (an extractor
    must treat the samples of a batch apart for this to hold: no batch normalisation). The recurrent
    state is ``(h, o_last, counters)``, the counters holding the D-BONN option index and the
    step in the episode. On an environment that supplies ``y`` lazily
    (:class:`~sb3_bonn.common.acquisition.ObservationSplit`), ``y_t`` is bought after ``sigma_t`` is
    drawn, for the copies that acquire only, and is zeros in the others. The value baseline (an
    addition to the paper, offered beside its moving average) reads the inputs of the acquisition
    model, ``(h_{t-1}, x_t)``, which do not depend on the step's own choices; its gradient stops there.

    :param observation_space: ``Dict({"x": Box, "y": Box})``, and ``"can_acquire"`` under a hard
        budget (``AcquisitionWrapper(..., max_acquisitions=K)``): where it is 0 the gate does not
        acquire, and its choice there counts in no log-probability nor entropy. ``x`` is a vector;
        ``y`` a vector or an image (``uint8``, channels first as SB3's ``VecTransposeImage``
        gives it), which without an extractor is flattened and divided by 255.
    :param action_space: the joint action ``(sigma, a)`` of :class:`~sb3_bonn.common.acquisition.JointAction`:
        ``MultiDiscrete([2, n])``, or ``Box(1 + d)`` with ``sigma`` in the first slot (within [0, 1]).
    :param lr_schedule: learning-rate schedule.
    :param n_x: size of the representation of ``x`` (``N_x``); unused with ``x_extractor_class``.
    :param n_y: size of the representation of ``y`` (``N_y``); ``None``: ``y`` enters the option
        model as it is, with no representation (the maze of Section 5.5); unused with
        ``y_extractor_class``.
    :param x_extractor_class: a features extractor in SB3's convention (a
        ``BaseFeaturesExtractor`` subclass, built on the space of ``x`` and applied after SB3's
        ``preprocess_obs``) in place of the paper's ``relu(W_x x_t)``; its ``features_dim`` is
        ``N_x``. ``None``: the paper's layer. Not in the paper.
    :param x_extractor_kwargs: its keyword arguments.
    :param y_extractor_class: the same for ``y`` in place of ``relu(W_y y_t)``: SB3's
        ``NatureCNN`` for an image ``y`` of 36 x 36 pixels or more,
        :class:`~sb3_bonn.common.torch_layers.SmallCNN` for smaller ones. Not in the paper,
        whose ``y`` are vectors.
    :param y_extractor_kwargs: its keyword arguments.
    :param normalize_images: divide an image ``y`` by 255 (SB3's ``normalize_images``).
    :param n_gru: size of the actor's and the option model's states (``N_gru``).
    :param option_model: ``"gru"`` (Section 4.1) or ``"linear"`` (Section 5.2).
    :param n_options: ``K`` for D-BONN (Section 4.3): the option model becomes a choice among
        ``K`` learned option embeddings (``option_model`` is then unused); ``None``: continuous
        options.
    :param gate: the acquisition model: ``"learned"`` (the paper's), or one of the two controls
        that show what learning *when* to acquire is worth: ``"coin"``, acquire with probability
        ``gate_rate`` at every step, and ``"periodic"``, a fixed schedule at exactly that rate:
        acquire at step ``t`` when ``ceil((t + 1) * rate) > ceil(t * rate)``, so at ``t = 0`` and
        then at intervals of ``floor(1 / rate)`` or ``ceil(1 / rate)`` steps (every 4 at 0.25;
        4, 4, 4, 5, ... at 0.234). A rounded period would compare it at a different rate from the
        learned gate's. The rest of the model is trained as usual.
    :param gate_rate: the acquisition rate of the control gates.
    :param log_std_init: the Gaussian actor's initial log standard deviation (``Box`` actions;
        SB3's default, 0).
    :param use_sde: must be False.
    :param optimizer_class: the optimizer (Adam in the paper).
    :param optimizer_kwargs: its keyword arguments.
    :param fast: the fast path's numpy kernels (:class:`BonnKernel` and
        :func:`sb3_bonn.common.kernels.recurrence`) on a CPU device; ``False``: the torch reference.
        With an extractor the rollout step is the torch one by itself (the kernel transcribes
        only the paper's layers); the update's recurrence stays the fast one.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        n_x: int = 5,
        n_y: int | None = 5,
        n_gru: int = 5,
        option_model: OptionModel = "gru",
        n_options: int | None = None,
        gate: Gate = "learned",
        gate_rate: float | None = None,
        x_extractor_class: type[BaseFeaturesExtractor] | None = None,
        x_extractor_kwargs: dict[str, Any] | None = None,
        y_extractor_class: type[BaseFeaturesExtractor] | None = None,
        y_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        log_std_init: float = 0.0,
        use_sde: bool = False,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        fast: bool = True,
    ) -> None:
        if not (
            isinstance(observation_space, spaces.Dict)
            and set(observation_space.spaces) in ({"x", "y"}, {"x", "y", "can_acquire"})
            and all(isinstance(s, spaces.Box) for s in observation_space.spaces.values())
            and len(observation_space["x"].shape) == 1
        ):
            raise TypeError(
                f"BonnPolicy needs the observation space of AcquisitionWrapper, Dict(x=Box, y=Box), got {observation_space}"
            )
        actor_space: spaces.Space
        if isinstance(action_space, spaces.MultiDiscrete) and len(action_space.nvec) == 2 and action_space.nvec[0] == 2:
            actor_space = spaces.Discrete(int(action_space.nvec[1]))
        elif (
            isinstance(action_space, spaces.Box)
            and action_space.shape[0] >= 2
            and (action_space.low[0], action_space.high[0]) == (0.0, 1.0)
        ):
            actor_space = spaces.Box(action_space.low[1:], action_space.high[1:], dtype=action_space.dtype)
        else:
            raise TypeError(
                f"BonnPolicy needs the joint action space (sigma, a) of AcquisitionWrapper, MultiDiscrete([2, n]) "
                f"or a Box of 1 + d slots whose first is within [0, 1]; got {action_space}"
            )
        if min(n_x, n_gru, 1 if n_y is None else n_y) < 1:
            raise ValueError(f"n_x, n_y and n_gru must be >= 1, got {n_x}, {n_y}, {n_gru}")
        if option_model not in ("gru", "linear"):
            raise ValueError(f"option_model must be 'gru' or 'linear', got {option_model!r}")
        if gate not in ("learned", "coin", "periodic"):
            raise ValueError(f"gate must be 'learned', 'coin' or 'periodic', got {gate!r}")
        if gate != "learned" and (gate_rate is None or not 0.0 < gate_rate <= 1.0):
            raise ValueError(f"the {gate} gate needs a gate_rate in (0, 1], got {gate_rate}")
        if gate == "learned" and gate_rate is not None:
            raise ValueError(f"gate_rate={gate_rate} is the rate of a control gate; the learned gate takes none")
        if n_options is not None and (int(n_options) != n_options or n_options < 1):
            raise ValueError(f"n_options must be an integer >= 1 (or None for continuous options), got {n_options}")
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            use_sde=use_sde,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            fast=fast,
        )
        self.n_x, self.n_y, self.n_gru = n_x, n_y, n_gru
        self.x_extractor_class, self.x_extractor_kwargs = x_extractor_class, x_extractor_kwargs
        self.y_extractor_class, self.y_extractor_kwargs = y_extractor_class, y_extractor_kwargs
        self.option_model = option_model
        self.n_options = None if n_options is None else int(n_options)
        self.gate, self.gate_rate = gate, None if gate_rate is None else float(gate_rate)
        self.log_std_init = log_std_init
        # The state: h, the last option, and two counters: the D-BONN option index + 1 (0: none
        # yet) and the steps taken in the episode (for the periodic gate).
        self.state_sizes = (n_gru, n_gru, 2)
        x_space, y_space = observation_space["x"], observation_space["y"]
        y_dim = int(np.prod(y_space.shape))  # an image without an extractor enters flattened
        self.x_net: nn.Module
        self.y_net: nn.Module
        if x_extractor_class is None:
            self.x_net = nn.Sequential(nn.Linear(x_space.shape[0], n_x), nn.ReLU())
        else:
            self.x_net = x_extractor = make_extractor(x_extractor_class, x_extractor_kwargs, x_space, "x", normalize_images)
            n_x = x_extractor.features_dim
        if y_extractor_class is not None:
            self.y_net = y_extractor = make_extractor(y_extractor_class, y_extractor_kwargs, y_space, "y", normalize_images)
            n_y = y_extractor.features_dim
        else:
            self.y_net = nn.Identity() if n_y is None else nn.Sequential(nn.Linear(y_dim, n_y), nn.ReLU())
            n_y = y_dim if n_y is None else n_y  # the width that enters the option model
        self.acquisition_net = nn.Linear(n_gru + n_x, 1)
        nn.init.zeros_(self.acquisition_net.bias)
        if self.n_options is None:
            self.option_net: nn.Module = (
                nn.GRUCell(n_x + n_y, n_gru)
                if option_model == "gru"
                else nn.Sequential(nn.Linear(n_x + n_y, n_gru), nn.Tanh())
            )
        else:
            self.option_embeddings = nn.Parameter(th.empty(self.n_options, n_gru).uniform_(-1.0, 1.0))
            self.option_score = nn.Linear(n_x + n_y, n_gru)
        self.actor_gru = nn.GRUCell(n_x, n_gru)
        self._make_actor(actor_space, n_gru, log_std_init)
        self.value_net = nn.Linear(n_gru + n_x, 1)
        self._make_optimizer(lr_schedule)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            n_x=self.n_x,
            n_y=self.n_y,
            n_gru=self.n_gru,
            option_model=self.option_model,
            n_options=self.n_options,
            gate=self.gate,
            gate_rate=self.gate_rate,
            x_extractor_class=self.x_extractor_class,
            x_extractor_kwargs=self.x_extractor_kwargs,
            y_extractor_class=self.y_extractor_class,
            y_extractor_kwargs=self.y_extractor_kwargs,
            log_std_init=self.log_std_init,
        )
        return data

    def acquisitions(self, actions: np.ndarray) -> np.ndarray:
        return actions[..., 0].astype(np.float64)

    def numpy_kernel(self) -> BonnKernel | None:
        # The kernel transcribes the paper's layers; an extractor acts through the torch step.
        if self.x_extractor_class is not None or self.y_extractor_class is not None:
            return None
        return BonnKernel(self)

    def _representations(self, obs: dict[str, th.Tensor], lead_dims: int) -> tuple[th.Tensor, th.Tensor]:
        """
        ``x_t`` and ``y_t``'s representations, for observations with ``lead_dims`` batch axes in
        front (1 for a step, 2 for a ``(T, B)`` batch): SB3's preprocessing (images divided by
        255), then the paper's layer on the flattened part or the part's extractor.
        """
        return self._represent("x", obs["x"], lead_dims), self._represent("y", obs["y"], lead_dims)

    def _represent(self, key: str, value: th.Tensor, lead_dims: int) -> th.Tensor:
        net = self.x_net if key == "x" else self.y_net
        value = preprocess_obs(value, self.observation_space[key], normalize_images=self.normalize_images)  # type: ignore[assignment]
        if not isinstance(net, BaseFeaturesExtractor):
            return net(value.flatten(lead_dims))
        # An extractor takes one batch axis, as SB3 calls it.
        lead = value.shape[:lead_dims]
        return net(value.flatten(0, lead_dims - 1)).reshape(*lead, -1)

    # One home for each part of the model, used step by step when acting and over whole
    # episodes when learning.
    def _decision_inputs(self, h_prev: th.Tensor, x_repr: th.Tensor) -> th.Tensor:
        """``[h_{t-1}, x_t]``: what the acquisition model and the value baseline see."""
        return th.cat([h_prev, x_repr], dim=-1)

    def _acquisition_logit(self, decision_in: th.Tensor, t: th.Tensor) -> th.Tensor:
        """
        The acquisition model, ``logit P(sigma_t = 1) = f_acq(h_{t-1}, x_t)``, or a control gate.

        :param decision_in: ``[h_{t-1}, x_t]``.
        :param t: the time step in the episode, broadcastable to the logit's shape.
        """
        if self.gate == "learned":
            return self.acquisition_net(decision_in).squeeze(-1)
        assert self.gate_rate is not None
        shape = decision_in.shape[:-1]
        if self.gate == "coin":
            rate = min(self.gate_rate, 1.0 - 1e-6)
            return th.full(shape, float(np.log(rate / (1.0 - rate))), device=decision_in.device)
        # In float64, so that a rate of 1 / k gives exactly one acquisition every k steps.
        t = t.expand(shape).to(th.float64)
        due = th.ceil((t + 1) * self.gate_rate) > th.ceil(t * self.gate_rate)
        return th.where(due, SURE, -SURE).to(decision_in.dtype)

    def _option(self, x_repr: th.Tensor, y_repr: th.Tensor, o_last: th.Tensor) -> th.Tensor:
        """The continuous option model: ``o_t = gru_opt([x_t, y_t], o_last)`` or ``tanh(W [x_t, y_t])``."""
        option_in = th.cat([x_repr, y_repr], dim=-1)
        return self.option_net(option_in, o_last) if self.option_model == "gru" else self.option_net(option_in)

    def _option_scores(self, x_repr: th.Tensor, y_repr: th.Tensor) -> th.Tensor:
        """D-BONN's ``l(o^k, x_t, y_t)`` for every ``k``, the logits of the option index."""
        return self.option_score(th.cat([x_repr, y_repr], dim=-1)) @ self.option_embeddings.T

    def _transition(
        self, x_repr: th.Tensor, option: th.Tensor, h_prev: th.Tensor, o_last: th.Tensor, sigma: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor]:
        """The actor model: ``(h_t, o_last)`` after a step with acquisition choice ``sigma``."""
        acquired = sigma.bool().unsqueeze(-1)
        # torch.where selects, it does not mix: where sigma = 0 the option (and so y) reaches
        # neither the value nor the gradient of h and o_last.
        h = th.where(acquired, option, self.actor_gru(x_repr, h_prev))
        return h, th.where(acquired, option, o_last)

    @property
    def index_column(self) -> int:
        """D-BONN's column of the current option in a recorded action: after ``sigma`` and the actor's columns."""
        return 1 + self.actor_width

    def batch_statistics(self, actions: np.ndarray, mask: np.ndarray) -> dict[str, float]:
        if self.n_options is None:
            return {}
        chosen = actions[..., self.index_column][mask & (actions[..., 0] == 1)].astype(np.int64)
        usage = np.bincount(chosen, minlength=self.n_options) / max(len(chosen), 1)
        used = usage[usage > 0]
        return {
            "rollout/options_used": float(len(used)),
            "rollout/option_choice_entropy": float(-(used * np.log(used)).sum()),
        }

    def step(
        self,
        obs: TensorObs,
        state: RecurrentState,
        deterministic: bool = False,
        uniforms: th.Tensor | None = None,
        acquire: Acquire | None = None,
    ) -> tuple[th.Tensor, th.Tensor, RecurrentState]:
        assert isinstance(obs, dict)
        # The draws' columns: sigma, the D-BONN index, the action's (as BonnKernel takes them).
        u_sigma, u_index, u_action = (
            (None, None, None) if uniforms is None else (uniforms[:, 0], uniforms[:, 1], uniforms[:, 2:])
        )
        h_prev, o_last, counters = state
        x_repr = self._represent("x", obs["x"], lead_dims=1)
        acq_logit = self._acquisition_logit(self._decision_inputs(h_prev, x_repr), counters[:, 1].long())
        sigma = sample_bernoulli(acq_logit, deterministic, u_sigma)
        log_p = bernoulli_log_prob(acq_logit, sigma)
        if "can_acquire" in obs:
            # A hard budget spent: no acquisition, and no choice to count.
            allowed = obs["can_acquire"][..., 0].float()
            sigma, log_p = sigma * allowed.long(), log_p * allowed
        # y once sigma is drawn: a lazy environment supplies it for the copies that acquire only.
        y = obs["y"] if acquire is None else th.as_tensor(acquire(sigma.cpu().numpy()), device=self.device)
        y_repr = self._represent("y", y, lead_dims=1)
        current = counters[:, 0].long()
        if self.n_options is None:
            option = self._option(x_repr, y_repr, o_last)
        else:
            scores = self._option_scores(x_repr, y_repr)
            index = sample_categorical(scores, deterministic, u_index)
            log_p_index = categorical_log_prob(scores, index)
            log_p = log_p + sigma * log_p_index
            option = self.option_embeddings[index]
            current = th.where(sigma.bool(), index + 1, current)
        h, o_last = self._transition(x_repr, option, h_prev, o_last, sigma)
        action, log_p_action = self._act(h, deterministic, u_action)
        columns = [sigma.unsqueeze(-1), action] + ([] if self.n_options is None else [(current - 1).unsqueeze(-1)])
        counters = th.stack([current.float(), counters[:, 1] + 1], dim=-1)
        recorded = th.cat([c.to(self.action_dtype) for c in columns], dim=-1)
        return recorded, log_p + log_p_action, (h, o_last, counters)

    def action_probs_without_y(self, obs: TensorObs, state: RecurrentState) -> th.Tensor:
        """
        The action distribution the actor would have at this step had it not acquired ``y``
        (``h_t = gru(x_t, h_{t-1})``): what the analysis reads to tell whether the actor could do
        without an acquisition it made. Changes nothing.

        :param obs: the observations of this step, batch first.
        :param state: the recurrent state before the step.
        :return: ``(n, n_actions)`` probabilities.
        """
        if not isinstance(self.actor_space, spaces.Discrete):
            raise TypeError(f"action probabilities are those of a Discrete actor; this one acts in {self.actor_space}")
        assert isinstance(obs, dict)
        with th.no_grad():
            x_repr = self._represent("x", obs["x"], lead_dims=1)
            h, _ = self._transition(x_repr, state[1], state[0], state[1], th.zeros(len(state[0])))
            return th.softmax(self.action_net(h), dim=-1)

    def _actor_states(
        self, x_repr: th.Tensor, y_repr: th.Tensor, sigma: th.Tensor, options: th.Tensor | None
    ) -> tuple[th.Tensor, th.Tensor]:
        """
        ``h_{t-1}`` and ``h_t`` over a padded batch ``(T, B, N_gru)`` from the initial state: the
        actor model's recurrence, through the fast path's one-node BPTT
        (:func:`sb3_bonn.common.kernels.recurrence`) or step by step in torch (the reference).

        :param x_repr: ``(T, B, N_x)``.
        :param y_repr: ``(T, B, N_y)``.
        :param sigma: ``(T, B)`` acquisitions.
        :param options: D-BONN's embeddings of the recorded indices ``(T, B, N_gru)``, else ``None``.
        """
        if self.uses_kernels:
            if options is None and self.option_model == "gru":
                assert isinstance(self.option_net, nn.GRUCell)
                option_in = th.cat([x_repr, y_repr], dim=-1)
                gi_opt = F.linear(option_in, self.option_net.weight_ih, self.option_net.bias_ih)
                h_seq = K.recurrence(sigma, self._gru_input(x_repr), self.actor_gru, gi_opt, self.option_net)
            else:
                given = options if options is not None else self.option_net(th.cat([x_repr, y_repr], dim=-1))
                h_seq = K.recurrence(sigma, self._gru_input(x_repr), self.actor_gru, given)
            return th.cat([th.zeros_like(h_seq[:1]), h_seq[:-1]]), h_seq
        h, o_last, _ = self.initial_state(sigma.shape[1])
        h_prev_seq, h_seq_list = [], []
        for t in range(sigma.shape[0]):
            h_prev_seq.append(h)
            option = options[t] if options is not None else self._option(x_repr[t], y_repr[t], o_last)
            h, o_last = self._transition(x_repr[t], option, h, o_last, sigma[t])
            h_seq_list.append(h)
        return th.stack(h_prev_seq), th.stack(h_seq_list)

    def _gru_input(self, x_repr: th.Tensor) -> th.Tensor:
        """The actor GRU's input part ``W_i x_t + b_i``, for the whole batch in one call."""
        return F.linear(x_repr, self.actor_gru.weight_ih, self.actor_gru.bias_ih)

    def evaluate_episodes(self, obs: TensorObs, actions: th.Tensor) -> EpisodeEvaluation:
        assert isinstance(obs, dict)
        x_repr, y_repr = self._representations(obs, lead_dims=2)
        sigma = actions[..., 0].long()
        options = None
        if self.n_options is not None:
            # The index column holds the current option; on acquisition steps, the one just drawn.
            index = actions[..., self.index_column].long().clamp(min=0)
            options = self.option_embeddings[index]
        h_prev_seq, h_seq = self._actor_states(x_repr, y_repr, sigma, options)
        # The decisions given the states are batched over the whole episode after the recurrence.
        decision_in = self._decision_inputs(h_prev_seq, x_repr)
        steps = th.arange(actions.shape[0], device=actions.device).unsqueeze(-1)
        log_p_sigma, ent_sigma = bernoulli_log_prob_entropy(self._acquisition_logit(decision_in, steps), sigma)
        if "can_acquire" in obs:
            # Where the budget was spent the gate had no choice: it is neither credited nor blamed.
            allowed = obs["can_acquire"][..., 0].float()
            log_p_sigma, ent_sigma = log_p_sigma * allowed, ent_sigma * allowed
        log_p_action, ent_action = self._actor_log_prob_entropy(h_seq, actions[..., 1 : self.index_column])
        log_p, entropy = log_p_sigma + log_p_action, ent_sigma + ent_action
        if self.n_options is not None:
            # Equation (5): the option index is a choice only where an acquisition was made.
            log_p_index, ent_index = categorical_log_prob_entropy(self._option_scores(x_repr, y_repr), index)
            log_p, entropy = log_p + sigma * log_p_index, entropy + sigma * ent_index
        # The critic reads the recurrent state without shaping it: returns are large next to the
        # log-probabilities, and a shared gradient would let the value loss drive the policy.
        values = self.value_net(decision_in.detach()).squeeze(-1)
        return EpisodeEvaluation(log_p, entropy, values, gate_entropy=ent_sigma)


class BonnKernel(PolicyKernel):
    """
    :meth:`BonnPolicy.step` in numpy, on views of the policy's parameters (the fast path's
    rollout step; Section 4.1, Algorithm 1, as the policy's docstring gives it). Draws: one
    uniform each for ``sigma_t`` and D-BONN's index, then the actor's (one for a discrete
    ``a_t``, two per dimension of a Gaussian one: :class:`~sb3_bonn.common.kernels.ActorHead`).

    :param policy: the policy whose layers it reads.
    """

    def __init__(self, policy: BonnPolicy) -> None:
        super().__init__(policy.state_sizes, n_draws=2 + policy.actor_draws)
        self.policy = policy
        self.x_layer = self._layer(policy.x_net[0])
        self.y_layer = None if policy.n_y is None else self._layer(policy.y_net[0])
        # An image y is flattened, and divided by 255 as SB3's preprocessing does.
        self.image_y = policy.normalize_images and is_image_space(policy.observation_space["y"])
        self.acquisition = self._layer(policy.acquisition_net)
        self.actor = K.GruCell(policy.actor_gru)
        self.actor_head = K.ActorHead(policy.action_net, policy.log_std)
        self.dtype = np.float32 if policy.log_std is not None else np.int64
        self.option_gru = K.GruCell(policy.option_net) if isinstance(getattr(policy, "option_net", None), nn.GRUCell) else None
        if policy.n_options is not None:
            self.option_layer = self._layer(policy.option_score)
            self.embeddings = K.as_array(policy.option_embeddings)
        elif self.option_gru is None:
            self.option_layer = self._layer(policy.option_net[0])
        if policy.gate == "coin":
            assert policy.gate_rate is not None
            rate = min(policy.gate_rate, 1.0 - 1e-6)
            self.coin_logit = np.float32(np.log(rate / (1.0 - rate)))

    @staticmethod
    def _layer(layer: nn.Linear) -> tuple[np.ndarray, np.ndarray]:
        return K.as_array(layer.weight), K.as_array(layer.bias)

    def _gate_logit(self, decision_in: np.ndarray, t: np.ndarray) -> np.ndarray:
        """:meth:`BonnPolicy._acquisition_logit` for one step."""
        policy = self.policy
        if policy.gate == "learned":
            return K.linear(decision_in, *self.acquisition)[:, 0]
        if policy.gate == "coin":
            return np.full(len(t), self.coin_logit, dtype=np.float32)
        assert policy.gate_rate is not None
        t64 = t.astype(np.float64)
        due = np.ceil((t64 + 1) * policy.gate_rate) > np.ceil(t64 * policy.gate_rate)
        return np.where(due, SURE, -SURE).astype(np.float32)

    def step(
        self,
        obs: Any,
        state: tuple[np.ndarray, ...],
        uniforms: np.ndarray,
        deterministic: bool = False,
        acquire: Acquire | None = None,
    ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        h_prev, o_last, counters = state
        x_repr = np.maximum(K.linear(np.asarray(obs["x"], dtype=np.float32), *self.x_layer), 0.0)
        logit = self._gate_logit(np.concatenate([h_prev, x_repr], axis=-1), counters[:, 1])
        sigma, log_p = K.sample_bernoulli(logit, uniforms[:, 0], deterministic)
        if "can_acquire" in obs:
            allowed = np.asarray(obs["can_acquire"])[:, 0] > 0
            sigma, log_p = sigma * allowed, log_p * allowed
        current = counters[:, 0].astype(np.int64)
        # The option model runs on the rows that acquire only: elsewhere its output is never
        # selected, and a step costs what its calls cost, so the few rows are nearly free.
        rows = np.flatnonzero(sigma)
        option = o_last.copy()
        if rows.size:
            # A lazy environment supplies y for these rows only, once sigma is drawn.
            y = np.asarray(obs["y"] if acquire is None else acquire(sigma))[rows].astype(np.float32).reshape(len(rows), -1)
            if self.image_y:
                y = y / np.float32(255.0)
            y_repr = y if self.y_layer is None else np.maximum(K.linear(y, *self.y_layer), 0.0)
            option_in = np.concatenate([x_repr[rows], y_repr], axis=-1)
            if self.policy.n_options is not None:
                scores = K.linear(option_in, *self.option_layer) @ self.embeddings.T
                index, log_p_index = K.sample_categorical(scores, uniforms[rows, 1], deterministic)
                log_p[rows] += log_p_index
                option[rows] = self.embeddings[index]
                current[rows] = index + 1
            elif self.option_gru is not None:
                option[rows], _ = self.option_gru.forward(self.option_gru.input_part(option_in), o_last[rows])
            else:
                option[rows] = np.tanh(K.linear(option_in, *self.option_layer))
        h_act, _ = self.actor.forward(self.actor.input_part(x_repr), h_prev)
        h = np.where(sigma.astype(bool)[:, None], option, h_act)
        o_last = option
        action, log_p_action = self.actor_head(h, uniforms[:, 2:], deterministic)
        columns = [sigma[:, None], action] + ([] if self.policy.n_options is None else [(current - 1)[:, None]])
        counters = np.stack([current.astype(np.float32), counters[:, 1] + 1], axis=-1)
        recorded = np.concatenate(columns, axis=-1).astype(self.dtype)
        return recorded, (log_p + log_p_action).astype(np.float32), (h, o_last, counters)


class DiscreteBonnPolicy(BonnPolicy):
    """
    D-BONN (Section 4.3): :class:`BonnPolicy` with ``K`` discrete options, 9 unless
    ``n_options`` says otherwise (the paper's 2 x 2 rooms experiment).

    :param args: the arguments of :class:`BonnPolicy`.
    :param n_options: ``K``.
    :param kwargs: the keywords of :class:`BonnPolicy`.
    """

    def __init__(self, *args: Any, n_options: int = 9, **kwargs: Any) -> None:
        super().__init__(*args, n_options=n_options, **kwargs)

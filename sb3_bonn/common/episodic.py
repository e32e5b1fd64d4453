"""The episode-batch recurrent policy gradient shared by BONN and R-PG (Sections 3.2 and 4.2)."""

from __future__ import annotations

import io
import warnings
from collections import deque
from pathlib import Path
from typing import Any, ClassVar, Literal, TypeVar

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.type_aliases import MaybeCallback, Schedule
from stable_baselines3.common.utils import check_for_correct_spaces, safe_mean
from stable_baselines3.common.vec_env import VecEnv

from sb3_bonn.common.acquisition import check_action_space
from sb3_bonn.common.baselines import MovingAverageBaseline, discounted_returns, gae_advantages
from sb3_bonn.common.buffers import EpisodeBatch, EpisodeBuffer
from sb3_bonn.common.policies import EpisodeEvaluation, EpisodicRecurrentPolicy
from sb3_bonn.common.rollout import EpisodeTally, check_finite, obs_fraction
from sb3_bonn.common.vec_env import AcquisitionVecEnv, EnvSource, env_copies, pausable, vec_high_level, vectorize

Baseline = Literal["moving_average", "value", "none"]
SelfEpisodic = TypeVar("SelfEpisodic", bound="EpisodicPolicyGradient")


def step_mean(values: th.Tensor, mask: th.Tensor) -> th.Tensor:
    """
    The mean of ``values`` over the recorded steps of a padded ``(T, B)`` batch: every step of
    every episode weighs the same (the normalisation of equation (4) over the batch's steps).

    :param values: ``(T, B)`` per-step values.
    :param mask: ``(T, B)``, 1 on the steps of recorded episodes, 0 on the padding.
    """
    return (values * mask).sum() / mask.sum()


def _is_count(value: Any) -> bool:
    """Whether ``value`` is an integer >= 1 (not a bool, not a float)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= 1


class EpisodicPolicyGradient(OnPolicyAlgorithm):
    """
    REINFORCE on batches of complete episodes with whole-episode backpropagation through time:
    the recurrent policy gradient of Section 3.2 and the update rule of equation (4).

    Each update collects ``n_episodes`` complete episodes with the current parameters, computes
    the discounted return-to-go ``R_t`` of the environment's reward (for BONN the budgeted
    ``r* = r - lambda * sigma``), subtracts a variance-reduction term ``b_t`` and takes one
    optimizer step on::

        loss = -sum_t log pi(choice_t) (R_t - b_t) / N  -  ent_coef * entropy  +  vf_coef * value loss

    with ``N`` the number of steps in the batch, less any bonus a
    subclass adds through :meth:`_extra_bonus` (BONN's ``gate_ent_coef``). The policy says what
    its choices are (for BONN ``sigma_t`` and ``a_t``, with one shared advantage) through
    :meth:`EpisodicRecurrentPolicy.evaluate_episodes`; everything else lives here.

    Departure from the paper: equations (2) and (4) average over the ``M`` episodes of the batch,
    the authors' code over its ``N`` steps, which this follows. Within a batch the two differ by
    the constant ``N / M`` (the direction of the step is the same, every step of every episode
    weighing alike in both); across batches the per-step average keeps the scale of the gradient
    from growing with the episodes' lengths, which Adam and the norm clipping would otherwise
    see as a change of step size as the agent learns to end its episodes sooner (or later).

    Episodes and updates: every collection starts by resetting the environments, and the first
    ``n_episodes`` episodes started are recorded whole, so every episode an update learns from
    was sampled entirely with the parameters of that update and short episodes are not
    favoured. An environment that has finished its share waits for the others: the copies of
    single environments (SB3's ``DummyVecEnv`` as :func:`~sb3_bonn.common.vec_env.vectorize`
    makes it) are paused, not stepped, and cost nothing; a batched environment steps all its
    copies in one call, and those steps belong to no recorded episode, are counted in
    ``num_timesteps`` (as every step the environment took) and are dropped. A time-limit truncation ends an
    episode like a termination: the objective is the paper's finite-horizon return.

    :param policy: the policy (an alias in ``policy_aliases`` or an
        :class:`EpisodicRecurrentPolicy` class).
    :param env: the environment: a registered id (or a function making an environment), a
        ``gymnasium.Env`` or a ``VecEnv``.
    :param learning_rate: Adam's learning rate, or a schedule of the remaining progress.
    :param n_episodes: complete episodes per update (the authors' code: 32).
    :param gamma: discount factor.
    :param baseline: the variance-reduction term: ``"moving_average"``, the paper's per-time-step
        average of returns; ``"value"``, a learned value of the recurrent state (A2C-style);
        ``"none"``, plain REINFORCE.
    :param baseline_rate: weight of each new batch in the moving average.
    :param normalize_advantage: standardise the advantages over each batch (not in the paper;
        off by default, on for the rooms with action noise, whose seeds wandered without it).
    :param ent_coef: weight of the entropy bonus (not in the paper nor the authors' code; 0 by
        default, 0.01 for the maze and R-PG on the noisy rooms, ``benchmarks/hyperparams``).
    :param vf_coef: weight of the value loss (``baseline="value"``, itself not in the paper).
    :param max_grad_norm: clip the gradient to this global norm (``None``: no clipping), the
        critic's apart from the policy's. The authors' code clips each element to ``[-1, 1]``;
        the global norm keeps the step's direction, which element-wise clipping bends.
    :param n_epochs: optimizer steps on each batch (not in the paper, which takes one: 1 by
        default). Beyond the first, each step weighs the log-probability's gradient by the
        likelihood ratio to the policy that sampled the batch, as PPO does.
    :param clip_range: clip that ratio to ``[1 - clip_range, 1 + clip_range]`` in PPO's
        surrogate (``None``: the plain REINFORCE loss of equation (4) when ``n_epochs`` is 1,
        the unclipped ratio otherwise). Not in the paper.
    :param gae_lambda: with ``baseline="value"``, advantages by GAE(lambda) from the critic
        (:func:`~sb3_bonn.common.baselines.gae_advantages`); 1, the default, is the paper's
        Monte-Carlo return minus the baseline, for any baseline. Not in the paper below 1.
    :param n_envs: number of parallel environments when ``env`` is an id or a function; a
        ``VecEnv`` given as it is must hold that many when ``n_envs > 1``, and a plain
        environment is one.
    :param batched: make an id's copies as its batched environment where it has one
        (``sb3_bonn_envs.make_batched``: CartPole, the rooms, the maze; see :func:`~sb3_bonn.common.vec_env.vectorize`);
        ``False``: one environment object per copy in SB3's ``DummyVecEnv``.
    :param stats_window_size: number of episodes the ``rollout/`` statistics average over.
    :param tensorboard_log: TensorBoard log folder (``None``: no logging).
    :param policy_kwargs: keyword arguments of the policy.
    :param verbose: 0 silent, 1 training statistics, 2 debug.
    :param seed: seed of the random generators and of the environments.
    :param device: torch device.
    :param _init_setup_model: build the networks now (``load`` builds them later).
    """

    policy: EpisodicRecurrentPolicy  # type: ignore[assignment]
    rollout_buffer: EpisodeBuffer  # type: ignore[assignment]
    policy_aliases: ClassVar[dict[str, type[EpisodicRecurrentPolicy]]] = {}  # type: ignore[assignment]

    def __init__(
        self,
        policy: str | type[EpisodicRecurrentPolicy],
        env: EnvSource | None,
        learning_rate: float | Schedule = 1e-2,
        n_episodes: int = 32,
        gamma: float = 0.99,
        baseline: Baseline = "moving_average",
        baseline_rate: float = 0.5,
        normalize_advantage: bool = False,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float | None = 1.0,
        n_epochs: int = 1,
        clip_range: float | None = None,
        gae_lambda: float = 1.0,
        n_envs: int = 1,
        batched: bool = True,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        if not _is_count(n_episodes):
            raise ValueError(f"n_episodes is a number of complete episodes, an integer >= 1; got {n_episodes!r}")
        if baseline not in ("moving_average", "value", "none"):
            raise ValueError(f"baseline must be 'moving_average', 'value' or 'none', got {baseline!r}")
        if not 0.0 < gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {gamma}")
        if not _is_count(n_envs):
            raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
        if max_grad_norm is not None and max_grad_norm <= 0:
            raise ValueError(f"max_grad_norm must be > 0 or None, got {max_grad_norm}")
        if ent_coef < 0 or vf_coef < 0:
            raise ValueError(f"ent_coef and vf_coef must be >= 0, got {ent_coef} and {vf_coef}")
        if not callable(learning_rate) and learning_rate <= 0:
            raise ValueError(f"learning_rate must be > 0, got {learning_rate}")
        if not _is_count(n_epochs):
            raise ValueError(f"n_epochs must be an integer >= 1, got {n_epochs!r}")
        if clip_range is not None and not clip_range > 0:
            raise ValueError(f"clip_range must be > 0 or None, got {clip_range}")
        if not 0.0 <= gae_lambda <= 1.0:
            raise ValueError(f"gae_lambda must be in [0, 1], got {gae_lambda}")
        if gae_lambda < 1.0 and baseline != "value":
            raise ValueError(
                f"gae_lambda={gae_lambda} bootstraps from the critic: it needs baseline='value', not {baseline!r}"
            )
        copies = env_copies(env, n_envs)
        if n_envs > 1 and copies != n_envs:
            raise ValueError(
                f"n_envs={n_envs} makes copies of an id or a function; this environment is {copies}: "
                "pass an id, or a VecEnv of n_envs environments"
            )
        if env is not None and copies > n_episodes:
            warnings.warn(
                f"{copies} environments for {n_episodes} episodes per update: the environments beyond the "
                "first n_episodes record nothing, yet their steps count toward total_timesteps",
                stacklevel=2,
            )
        self.moving_average = MovingAverageBaseline(baseline_rate)
        self.batched = batched
        if env is not None:
            env = self.prepare_env(env, n_envs=n_envs, seed=seed)
        super().__init__(
            policy,
            env,  # type: ignore[arg-type]
            learning_rate=learning_rate,
            n_steps=n_episodes,
            gamma=gamma,
            gae_lambda=gae_lambda,
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,  # type: ignore[arg-type]
            use_sde=False,
            sde_sample_freq=-1,
            rollout_buffer_class=EpisodeBuffer,  # type: ignore[arg-type]
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
            supported_action_spaces=(spaces.Discrete, spaces.MultiDiscrete, spaces.Box),
        )
        self.n_episodes = n_episodes
        self.baseline = baseline
        self.baseline_rate = baseline_rate
        self.normalize_advantage = normalize_advantage
        self.n_epochs = n_epochs
        self.clip_range = clip_range
        self.ep_acquisition_buffer: deque[tuple[float, int]] = deque(maxlen=stats_window_size)
        if _init_setup_model:
            self._setup_model()

    # ----------------------------------------------------------------------------- environment
    def _wrap_vec_env(self, vec_env: VecEnv) -> VecEnv:
        """What a subclass puts around the vectorised environment (nothing here)."""
        return vec_env

    def prepare_env(self, env: EnvSource, n_envs: int = 1, seed: int | None = None, batched: bool | None = None) -> VecEnv:
        """
        Turn an id or an environment into the ``VecEnv`` this algorithm trains and evaluates on.

        :param env: a registered id, an :class:`~sb3_bonn.common.vec_env.EnvMaker` or a function
            that makes an environment (copied ``n_envs`` times), a ``gymnasium.Env``, or a
            ``VecEnv`` (used as it is).
        :param n_envs: number of copies of an id or a function.
        :param seed: seed of the copies.
        :param batched: take an environment's batched form where it has one (see :func:`~sb3_bonn.common.vec_env.vectorize`;
            ``None``: the model's ``batched``).
        :return: the vectorised environment, its image observations (BONN's image ``y`` among them)
            channels first through SB3's ``VecTransposeImage``, as SB3 puts it around its own.
        """
        batched = getattr(self, "batched", True) if batched is None else batched
        verbose = getattr(self, "verbose", 0)
        vec_env = self._wrap_vec_env(vectorize(env, n_envs, seed, verbose, batched))
        check_action_space(vec_env.action_space, type(self).__name__)  # before SB3's bare assertion
        # SB3's own wrapping last (it sees the acquisition step's image y), so that training and
        # evaluation environments are the same kind.
        vec_env = BaseAlgorithm._wrap_env(vec_env, verbose)
        monitored = [i for i, wrapped in enumerate(vec_env.env_is_wrapped(Monitor)) if wrapped]
        if monitored and not all(vec_env.get_attr("allow_early_resets", monitored)):
            # Refused now rather than at the second update: every collection resets all the
            # environments, those still inside an episode too.
            raise ValueError("every update starts its episodes afresh: a Monitor here needs allow_early_resets=True")
        if not isinstance(vec_env, AcquisitionVecEnv) and vec_high_level(vec_env) is not None:
            # Only the acquisition step asks a lazy environment for y, and only when it is the
            # outermost VecEnv: anything above it rebuilds the observations without their acquire.
            raise ValueError(
                f"the environment supplies y lazily (high_level_observation), which {type(self).__name__} would never "
                "see here: only BONN's acquisition step, AcquisitionVecEnv as the outermost VecEnv, asks for it. "
                "Use the environment's eager form (e.g. lazy=False), or give BONN the environment without "
                "AcquisitionWrapper and without VecEnv wrappers above its acquisition step"
            )
        if hasattr(self, "observation_space"):
            # A model meets an environment after training too (evaluation): it must be the same kind.
            check_for_correct_spaces(vec_env, self.observation_space, self.action_space)
        return vec_env

    def set_env(self, env: EnvSource, force_reset: bool = True) -> None:
        """
        SB3's ``set_env``, after the wrapping the constructor gives (for BONN the acquisition
        wrapper), so a plain environment or an id serves as it did at construction.

        :param env: an id, a function making an environment, a ``gymnasium.Env`` or a ``VecEnv``.
        :param force_reset: reset the environments before the next training.
        """
        vec_env = self.prepare_env(env, n_envs=self.n_envs)
        if vec_env.num_envs != self.n_envs:
            raise ValueError(
                f"set_env keeps the number of environments: this model has {self.n_envs}, the environment "
                f"{vec_env.num_envs}; load the model with {type(self).__name__}.load(path, env=...) to change it"
            )
        super().set_env(vec_env, force_reset)

    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfEpisodic],
        path: str | Path | io.BufferedIOBase,
        env: EnvSource | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> SelfEpisodic:
        """
        SB3's ``load``; ``env`` gets the constructor's wrapping (:meth:`prepare_env`) once the
        model, whose settings that wrapping needs (BONN's lambda, ``low_level``), is rebuilt.

        :param path: the saved model.
        :param env: the environment to go on with (any number of copies), or ``None``.
        :param device: torch device.
        :param custom_objects: objects that replace saved ones, as in SB3.
        :param print_system_info: print the saving and the loading system's versions.
        :param force_reset: reset the environments before the next training.
        :param kwargs: attributes to set on the loaded model, as in SB3.
        """
        if isinstance(env, (gym.Env, VecEnv)) and "n_envs" not in kwargs:
            # load, unlike set_env, takes another number of environments: the episode buffer that
            # load builds must be sized for them (an id or a function keeps the saved number).
            kwargs["n_envs"] = env_copies(env, 1)
        model = super().load(path, None, device, custom_objects, print_system_info, force_reset, **kwargs)
        if env is not None:
            model.set_env(env, force_reset)
        return model

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        callback = super()._init_callback(callback, progress_bar)
        # An EvalCallback given the raw environment would fail at its first evaluation, mid-run.
        pending = [callback]
        while pending:
            cb = pending.pop()
            pending += [*getattr(cb, "callbacks", []), *[c for c in (getattr(cb, "callback", None),) if c is not None]]
            if isinstance(cb, EvalCallback):
                try:
                    check_for_correct_spaces(cb.eval_env, self.observation_space, self.action_space)
                except ValueError as err:
                    raise ValueError(
                        f"the EvalCallback's environment is not the kind this model acts in ({err}): "
                        "make it with model.prepare_env(env)"
                    ) from err
        return callback

    # ----------------------------------------------------------------------------- collection
    def collect_rollouts(  # type: ignore[override]
        self,
        env: VecEnv,
        callback: BaseCallback,
        rollout_buffer: EpisodeBuffer,
        n_rollout_steps: int,
    ) -> bool:
        """
        Collect ``n_rollout_steps`` complete episodes with the current policy (for this algorithm
        the rollout is counted in episodes; see the class docstring for how they are chosen).

        :param env: the training environment.
        :param callback: called at every step, and at the start and end of the collection.
        :param rollout_buffer: the episode buffer to fill.
        :param n_rollout_steps: the number of complete episodes to collect.
        :return: False if a callback stopped the training.
        """
        self.policy.set_training_mode(False)
        n_envs = env.num_envs
        rollout_buffer.reset()
        callback.on_rollout_start()
        obs = env.reset()
        act = self.policy.rollout_stepper(n_envs)
        recording = np.arange(n_envs) < n_rollout_steps
        n_started = int(recording.sum())
        tally = EpisodeTally(n_envs)
        # A copy of single environments that owes no more episodes is paused, not stepped: its
        # steps would be paid for and thrown away (the next collection resets every copy).
        copies = pausable(env)
        stepped = n_envs if copies is None else copies.pause(np.flatnonzero(~recording))
        check_finite("observations", obs, self.num_timesteps)
        try:
            while recording.any():
                actions, log_probs = act(obs)
                new_obs, rewards, dones, infos = env.step(self.policy.env_actions(actions))
                self.num_timesteps += stepped
                check_finite("rewards", rewards, self.num_timesteps)
                check_finite("observations", new_obs, self.num_timesteps)
                callback.update_locals(locals())
                if not callback.on_step():
                    return False
                if isinstance(env, AcquisitionVecEnv):  # its infos' task rewards as one array
                    task_rewards = env.task_rewards
                else:
                    task_rewards = np.array([info.get("task_reward", r) for info, r in zip(infos, rewards, strict=True)])
                rollout_buffer.add(obs, actions, rewards, task_rewards, log_probs)
                tally.add(slice(None), task_rewards, self.policy.acquisitions(actions))
                for idx in np.flatnonzero(dones):
                    task_return, acquired, length = tally.close(idx)
                    if recording[idx]:
                        rollout_buffer.end_episode(idx)
                        self.ep_info_buffer.extend([{"r": task_return, "l": length}])  # type: ignore[union-attr]
                        self.ep_acquisition_buffer.append((acquired, length))
                        self._episode_num += 1
                        recording[idx] = n_started < n_rollout_steps
                        n_started += int(recording[idx])
                        if copies is not None and not recording[idx]:
                            stepped = copies.pause([idx])
                if dones.any():
                    act.reset(dones)
                obs = new_obs
        finally:
            if copies is not None:  # a checkpoint between two updates sees every copy as it was made
                copies.resume()
        self._last_obs = obs  # type: ignore[assignment]
        self._last_episode_starts = np.ones(n_envs, dtype=bool)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    # ----------------------------------------------------------------------------- update
    def _training_rewards(self, batch: EpisodeBatch) -> np.ndarray:
        """The rewards the returns are computed from, ``(T, B)``: the environment's, here."""
        return batch.rewards

    def _advantages(
        self, returns: np.ndarray, mask: np.ndarray, values: th.Tensor, rewards: np.ndarray | None = None
    ) -> th.Tensor:
        """``R_t - b_t`` for the chosen baseline (the moving average is updated after it is read), or GAE's estimates."""
        if self.baseline == "moving_average":
            base = self.moving_average(returns.shape[0])[:, None]
            self.moving_average.update(returns, mask)
            advantages = th.as_tensor(returns - base, dtype=th.float32, device=self.device)
        elif self.baseline == "value" and self.gae_lambda < 1.0:
            gae = gae_advantages(rewards, values.detach().cpu().numpy(), mask, self.gamma, self.gae_lambda)
            advantages = th.as_tensor(gae, dtype=th.float32, device=self.device)
        elif self.baseline == "value":
            advantages = th.as_tensor(returns, dtype=th.float32, device=self.device) - values.detach()
        else:
            advantages = th.as_tensor(returns, dtype=th.float32, device=self.device)
        if self.normalize_advantage:
            valid = advantages[th.as_tensor(mask, device=self.device)]
            advantages = (advantages - valid.mean()) / (valid.std() + 1e-8)
        return advantages

    def train(self) -> None:
        """
        The update of equation (4) on the collected batch of episodes: one optimizer step, or
        ``n_epochs`` on PPO's (clipped) surrogate when asked.
        """
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        batch = self.rollout_buffer.get()
        mask_np = batch.mask.cpu().numpy()
        rewards = self._training_rewards(batch)
        returns = discounted_returns(rewards, mask_np, self.gamma)
        returns_t = th.as_tensor(returns, dtype=th.float32, device=self.device)
        mask = batch.mask.float()
        evaluation = self.policy.evaluate_episodes(batch.observations, batch.actions)
        advantages = self._advantages(returns, mask_np, evaluation.values, rewards)
        old_log_prob = evaluation.log_prob.detach()
        surrogate = self.n_epochs > 1 or self.clip_range is not None
        for epoch in range(self.n_epochs):
            if epoch > 0:
                evaluation = self.policy.evaluate_episodes(batch.observations, batch.actions)
            if surrogate:
                ratio = th.exp(evaluation.log_prob - old_log_prob)
                clipped = ratio if self.clip_range is None else ratio.clamp(1 - self.clip_range, 1 + self.clip_range)
                policy_loss = -step_mean(th.min(ratio * advantages, clipped * advantages), mask)
            else:
                policy_loss = -step_mean(evaluation.log_prob * advantages, mask)
            entropy = step_mean(evaluation.entropy, mask)
            loss = policy_loss - self.ent_coef * entropy - self._extra_bonus(evaluation, mask)
            if self.baseline == "value":
                value_loss = step_mean((returns_t - evaluation.values) ** 2, mask)
                loss = loss + self.vf_coef * value_loss
            self.policy.optimizer.zero_grad()
            loss.backward()
            # The critic is clipped on its own: its loss is on the scale of squared returns and would
            # otherwise take the whole norm budget from the policy.
            max_norm = self.max_grad_norm if self.max_grad_norm is not None else float("inf")
            critic = set(self.policy.value_net.parameters())
            grad_norm = th.nn.utils.clip_grad_norm_([p for p in self.policy.parameters() if p not in critic], max_norm)
            th.nn.utils.clip_grad_norm_(list(critic), max_norm)
            self.policy.optimizer.step()
        self._n_updates += 1

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/policy_loss", policy_loss.item())
        self.logger.record("train/entropy", entropy.item())
        self.logger.record("train/grad_norm", grad_norm.item())
        self.logger.record("train/episodes", len(batch.lengths))
        if self.baseline == "value":
            self.logger.record("train/value_loss", value_loss.item())
        if surrogate:
            with th.no_grad():
                log_ratio = evaluation.log_prob - old_log_prob
                self.logger.record("train/approx_kl", step_mean(th.exp(log_ratio) - 1 - log_ratio, mask).item())
                if self.clip_range is not None:
                    outside = (th.abs(th.exp(log_ratio) - 1) > self.clip_range).float()
                    self.logger.record("train/clip_fraction", step_mean(outside, mask).item())
        for key, value in self.policy.batch_statistics(batch.actions.cpu().numpy(), mask_np).items():
            self.logger.record(key, value)

    def _extra_bonus(self, evaluation: EpisodeEvaluation, mask: th.Tensor) -> th.Tensor | float:
        """A bonus a subclass adds to the objective beside the entropy bonus (none here).

        :param evaluation: the policy's evaluation of the batch.
        :param mask: ``(T, B)``, 1 on the steps of recorded episodes (see :func:`step_mean`).
        """
        return 0.0

    def dump_logs(self, iteration: int = 0) -> None:
        """
        Write the SB3 statistics and the acquisition statistics of the last episodes.

        :param iteration: the number of updates so far, as SB3 passes it.
        """
        if self.ep_acquisition_buffer:
            acquired = np.array([a for a, _ in self.ep_acquisition_buffer])
            lengths = np.array([n for _, n in self.ep_acquisition_buffer])
            self.logger.record("rollout/acquisition_rate", obs_fraction(acquired, lengths))
            self.logger.record("rollout/ep_acquisitions_mean", safe_mean(acquired))
        super().dump_logs(iteration)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "ep_acquisition_buffer"]

    def learn(  # type: ignore[override]
        self: SelfEpisodic,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfEpisodic:
        """
        Train for at least ``total_timesteps`` environment steps (whole batches of episodes).

        :param total_timesteps: environment steps to train for.
        :param callback: callback(s) called at every step.
        :param log_interval: log every this many updates.
        :param tb_log_name: name of the TensorBoard run (default: the class name).
        :param reset_num_timesteps: restart the step counter.
        :param progress_bar: show a progress bar (tqdm and rich).
        :return: the trained model.
        """
        if reset_num_timesteps or self.ep_acquisition_buffer.maxlen != self._stats_window_size:
            # load builds the model with the default window before it sets the saved one, as SB3
            # rebuilds its episode buffers at the start of learn.
            self.ep_acquisition_buffer = deque(maxlen=self._stats_window_size)
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name or type(self).__name__,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

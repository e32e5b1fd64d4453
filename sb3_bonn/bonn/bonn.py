"""BONN: the budgeted option network trained by the recurrent policy gradient (Section 4)."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.env_util import is_wrapped
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.type_aliases import GymEnv
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from sb3_bonn.bonn.policies import BonnPolicy, DiscreteBonnPolicy
from sb3_bonn.common.acquisition import LowLevel, as_low_level, check_budget, check_cost
from sb3_bonn.common.buffers import EpisodeBatch
from sb3_bonn.common.episodic import EpisodicPolicyGradient, step_mean
from sb3_bonn.common.lagrangian import PIDLagrangian
from sb3_bonn.common.policies import EpisodeEvaluation, EpisodicRecurrentPolicy
from sb3_bonn.common.rollout import obs_fraction
from sb3_bonn.common.vec_env import AcquisitionVecEnv, EnvSource
from sb3_bonn.common.wrappers import AcquisitionWrapper

DEFAULT_ACQUISITION_COST = 0.5


class BONN(EpisodicPolicyGradient):
    """
    Budgeted Option Neural Network (Section 4 of the paper): the episode-batch recurrent policy
    gradient of :class:`~sb3_bonn.common.episodic.EpisodicPolicyGradient` with the acquisition
    decision ``sigma_t`` as an internal action, trained on the budgeted reward
    ``r* = r - lambda * sigma`` (equations 3 and 4).

    The environment gets the acquisition step when it has none: pass an id, a plain environment
    or a plain ``VecEnv`` (``make_vec_env("CartPole-v0", n_envs=8)``) with ``acquisition_cost``
    and ``low_level``, and :class:`~sb3_bonn.common.vec_env.AcquisitionVecEnv` goes around its
    ``VecEnv``; an id with a batched form (CartPole, the rooms, the maze) trains on the batched
    environment. An environment (or a ``VecEnv`` of environments) already wrapped in
    :class:`~sb3_bonn.AcquisitionWrapper` or ``AcquisitionVecEnv`` is used as it is, and its
    cost is the one used.

    :param policy: ``"BonnPolicy"``, ``"DiscreteBonnPolicy"`` (D-BONN, Section 4.3) or a policy class.
    :param env: a registered id, a ``gymnasium.Env`` or a ``VecEnv``.
    :param acquisition_cost: lambda, the cost of one acquisition of ``y`` (default 0.5 when the
        environment has to be wrapped; read from the wrapper otherwise).
    :param low_level: what goes to ``x`` (see :class:`~sb3_bonn.AcquisitionWrapper`); ``None``
        is the blind setting.
    :param cost_warmup: fraction of the training during which lambda rises linearly from 0 to
        ``acquisition_cost`` in the training reward (the authors' optional warm-up; 0: none).
        The rewards logged and evaluated are unaffected. The schedules follow the progress of
        the ``learn`` call, as SB3's learning-rate schedules do, but lambda never falls below the
        highest value it reached: training on after a ``load`` or a first ``learn`` keeps it.
    :param cost_delay: fraction of the training, before the warm-up, during which lambda is 0
        in the training reward (acquisitions free while the option code forms; 0: none). Not in
        the paper.
    :param gate_ent_coef: weight of a bonus on the entropy of the acquisition decision alone, on
        top of ``ent_coef`` (which rewards the entropy of every choice). Not in the paper: it keeps
        the gate trying not to acquire where it has become sure it must, so that the actor learns
        those steps without ``y``.
    :param target_obs_rate: the acquisition rate to keep to instead of a price: lambda in the
        training reward becomes the Lagrange multiplier of "acquisitions / steps <= target",
        moved after every batch by :class:`~sb3_bonn.common.lagrangian.PIDLagrangian` from
        ``acquisition_cost``, so that no sweep of lambda is needed to reach a rate
        (``train/acquisition_cost`` logs it). A constraint, not a set point: where the task needs
        fewer acquisitions than the target, the multiplier falls to 0 and the rate stays under it.
        Not in the paper, whose lambda is fixed. It takes ``cost_delay`` (lambda 0 and the
        multiplier idle for that fraction) but no ``cost_warmup``, which would fight the controller.
    :param lagrangian_kwargs: the multiplier's gains (``ki``, ``kp``, ``kd``), its ``initial``
        value (default: ``acquisition_cost``), and ``equality=True`` to hold the rate at the
        target rather than under it (the price may then turn negative).
    :param max_acquisitions: a hard budget of acquisitions per episode, given to the acquisition
        step that BONN puts around an environment (see :class:`~sb3_bonn.AcquisitionWrapper`);
        an environment already wrapped keeps its own. Not in the paper.
    :param exclude: keys of a ``Dict`` observation that neither ``x`` nor ``y`` takes, given to the
        acquisition step as ``max_acquisitions`` is (see :class:`~sb3_bonn.AcquisitionWrapper`). Not
        in the paper.
    :param kwargs: the keywords of
        :class:`~sb3_bonn.common.episodic.EpisodicPolicyGradient` (``learning_rate``,
        ``n_episodes``, ``baseline``, ``n_envs``, ``seed``, ``policy_kwargs``, ...).
    """

    policy: BonnPolicy  # type: ignore[assignment]
    policy_aliases: ClassVar[dict[str, type[EpisodicRecurrentPolicy]]] = {  # type: ignore[assignment]
        "BonnPolicy": BonnPolicy,
        "DiscreteBonnPolicy": DiscreteBonnPolicy,
    }

    def __init__(
        self,
        policy: str | type[EpisodicRecurrentPolicy],
        env: EnvSource | None,
        acquisition_cost: float | None = None,
        low_level: LowLevel = None,
        cost_warmup: float = 0.0,
        cost_delay: float = 0.0,
        gate_ent_coef: float = 0.0,
        target_obs_rate: float | None = None,
        lagrangian_kwargs: dict[str, float | bool] | None = None,
        max_acquisitions: int | None = None,
        exclude: list[str] | None = None,
        **kwargs: Any,
    ) -> None:
        if acquisition_cost is not None:
            acquisition_cost = check_cost(acquisition_cost)
        for name, fraction in (("cost_warmup", cost_warmup), ("cost_delay", cost_delay)):
            if not 0.0 <= fraction <= 1.0:
                raise ValueError(f"{name} is a fraction of the training, in [0, 1]; got {fraction}")
        if cost_delay + cost_warmup > 1.0:
            raise ValueError(f"cost_delay + cost_warmup must be <= 1 (the whole training); got {cost_delay} + {cost_warmup}")
        if gate_ent_coef < 0:
            raise ValueError(f"gate_ent_coef must be >= 0, got {gate_ent_coef}")
        if target_obs_rate is not None and cost_warmup:
            raise ValueError(
                "target_obs_rate moves lambda by itself from 0 (acquisitions free while the rate is under the "
                "target): it takes no cost_warmup schedule (cost_delay, a time at lambda 0 first, it takes)"
            )
        self.target_obs_rate = target_obs_rate
        self.lagrangian_kwargs = lagrangian_kwargs
        self.max_acquisitions = check_budget(max_acquisitions)
        self.exclude = None if exclude is None else list(exclude)
        self.acquisition_cost = acquisition_cost
        self.low_level = as_low_level(low_level)
        self.cost_warmup = cost_warmup
        self.cost_delay = cost_delay
        self.gate_ent_coef = gate_ent_coef
        self._cost_reached = 0.0
        if isinstance(env, (gym.Env, VecEnv)):
            self._adopt_wrapper_settings(env)
        if self.acquisition_cost is None:
            self.acquisition_cost = DEFAULT_ACQUISITION_COST
        # Built before any work, so that a bad target or gain is refused first; the price starts
        # from the environment's lambda.
        self.lagrangian = (
            None
            if target_obs_rate is None
            else PIDLagrangian(target_obs_rate, **{"initial": self.acquisition_cost, **(lagrangian_kwargs or {})})
        )
        super().__init__(policy, env, **kwargs)

    @staticmethod
    def _wrapper_settings(env: GymEnv) -> tuple[float, list[Any] | None] | None:
        """The cost and split an environment is already wrapped with (``None`` if it is not)."""
        if isinstance(env, VecEnv):
            level = env
            while isinstance(level, VecEnvWrapper):
                if isinstance(level, AcquisitionVecEnv):
                    return level.acquisition_cost, level.low_level
                level = level.venv
            wrapped = env.env_is_wrapped(AcquisitionWrapper)
            if not any(wrapped):
                return None  # a plain VecEnv: BONN puts the acquisition step around it
            if not all(wrapped):
                raise ValueError("some environments of the VecEnv are wrapped in AcquisitionWrapper and some are not")
            costs = env.get_attr("acquisition_cost")
            low_levels = env.get_attr("low_level")
        elif is_wrapped(env, AcquisitionWrapper):
            costs = [env.get_wrapper_attr("acquisition_cost")]
            low_levels = [env.get_wrapper_attr("low_level")]
        else:
            return None
        if len(set(costs)) != 1 or any(level != low_levels[0] for level in low_levels):
            raise ValueError(f"the environments of the VecEnv are wrapped differently: costs {costs}, low_level {low_levels}")
        return costs[0], low_levels[0]

    def _adopt_wrapper_settings(self, env: GymEnv) -> None:
        """Take the cost and split of an already wrapped environment where none were passed (a
        conflict with the ones passed is refused by :meth:`prepare_env`, as for any later environment)."""
        settings = self._wrapper_settings(env)
        if settings is not None:
            if self.acquisition_cost is None:
                self.acquisition_cost = settings[0]
            if self.low_level is None:
                self.low_level = settings[1]

    def prepare_env(self, env: EnvSource, n_envs: int = 1, seed: int | None = None, batched: bool | None = None) -> VecEnv:
        """
        :meth:`EpisodicPolicyGradient.prepare_env` for BONN: an environment already wrapped must
        carry this model's cost and split (``set_env``, ``load`` and the evaluation meet
        environments after the constructor chose them); any other, a plain ``VecEnv`` among them,
        gets the acquisition step of :class:`~sb3_bonn.common.vec_env.AcquisitionVecEnv` above its
        ``Monitor`` (which then records the task's reward).

        :param env: a registered id, an ``EnvMaker``, a function making an environment, a
            ``gymnasium.Env`` or a ``VecEnv``.
        :param n_envs: number of copies of an id or a function.
        :param seed: seed of the copies.
        :param batched: take an environment's batched form where it has one (``None``: the model's).
        :return: the vectorised, wrapped environment.
        """
        settings = self._wrapper_settings(env) if isinstance(env, (gym.Env, VecEnv)) else None
        if settings is not None and (settings[0] != self.acquisition_cost or settings[1] != self.low_level):
            raise ValueError(
                f"the environment is wrapped with acquisition_cost={settings[0]}, low_level={settings[1]}; "
                f"the model's are acquisition_cost={self.acquisition_cost}, low_level={self.low_level}: pass one or the other"
            )
        if isinstance(env, gym.Env) and settings is not None and not is_wrapped(env, Monitor):
            if not isinstance(env, AcquisitionWrapper):
                raise ValueError(
                    "the environment is wrapped in AcquisitionWrapper under other wrappers and has no Monitor: "
                    "put a Monitor under the AcquisitionWrapper (or pass the unwrapped environment)"
                )
            env = AcquisitionWrapper(Monitor(env.env), env.acquisition_cost, env.low_level, env.max_acquisitions, env.exclude)
        return super().prepare_env(env, n_envs, seed, batched)

    def _wrap_vec_env(self, vec_env: VecEnv) -> VecEnv:
        if self._wrapper_settings(vec_env) is not None:
            return vec_env
        assert self.acquisition_cost is not None
        return AcquisitionVecEnv(
            vec_env,
            self.acquisition_cost,
            self.low_level,
            getattr(self, "max_acquisitions", None),
            getattr(self, "exclude", None),
        )

    def current_acquisition_cost(self) -> float:
        """The lambda of the schedule now, delay and warm-up applied (training uses the highest reached)."""
        assert self.acquisition_cost is not None
        progress = 1.0 - self._current_progress_remaining - self.cost_delay
        if progress < 0.0:
            return 0.0
        if self.cost_warmup <= 0.0:
            return self.acquisition_cost
        return self.acquisition_cost * min(1.0, progress / self.cost_warmup)

    def _extra_bonus(self, evaluation: EpisodeEvaluation, mask: th.Tensor) -> th.Tensor | float:
        """``gate_ent_coef`` times the mean entropy of ``sigma_t`` over the batch's steps."""
        if self.gate_ent_coef == 0.0 or evaluation.gate_entropy is None:
            return 0.0
        gate_entropy = step_mean(evaluation.gate_entropy, mask)
        self.logger.record("train/gate_entropy", gate_entropy.item())
        return self.gate_ent_coef * gate_entropy

    def _training_rewards(self, batch: EpisodeBatch) -> np.ndarray:
        """``r - lambda_now * sigma``: the environment charged the full lambda, the warm-up (or the
        multiplier of ``target_obs_rate``) gives part back, or charges more."""
        assert self.acquisition_cost is not None
        sigma = self.policy.acquisitions(batch.actions.cpu().numpy())
        if self.lagrangian is not None:
            # The price of this batch is the one it was sampled under; the rate it shows moves the next.
            # During cost_delay acquisitions are free and the multiplier waits, so that the task is
            # learned before its price is set.
            delayed = 1.0 - self._current_progress_remaining < self.cost_delay
            cost_now = 0.0 if delayed else self.lagrangian.value
            if not delayed:
                self.lagrangian.update(obs_fraction(sigma.sum(axis=0, where=batch.mask.cpu().numpy()), batch.lengths))
            self.logger.record("train/acquisition_cost", cost_now)
            return batch.rewards + (self.acquisition_cost - cost_now) * sigma * batch.mask.cpu().numpy()
        # lambda never falls back: a model that goes on learning (loaded, or with a second learn
        # call, whose progress starts again) is not retrained at a lower cost than it reached.
        cost_now = max(self.current_acquisition_cost(), self._cost_reached)
        self._cost_reached = cost_now
        self.logger.record("train/acquisition_cost", cost_now)
        return batch.rewards + (self.acquisition_cost - cost_now) * sigma * batch.mask.cpu().numpy()

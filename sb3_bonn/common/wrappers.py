"""Gymnasium wrappers that set up the budgeted-observation problem of the paper (Section 4): the
acquisition step of one environment (its parts, shared with the ``VecEnv``'s step, are in
:mod:`sb3_bonn.common.acquisition`) and the epsilon action noise."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_bonn.common.acquisition import (
    HighLevelSupply,
    JointAction,
    LowLevel,
    ObservationSplit,
    as_low_level,
    check_action_space,
    check_cost,
    lazy_high_level,
)
from sb3_bonn_envs.noise import check_epsilon, noisy_action, noisy_box_action


class AcquisitionWrapper(gym.Wrapper[dict[str, np.ndarray], np.ndarray, Any, int], gym.utils.RecordConstructorArgs):
    """
    Turn an environment into the budgeted problem of BONN (Section 4 of the paper).

    At every step the agent sees a cheap low-level observation ``x`` and may pay
    ``acquisition_cost`` to also use the high-level observation ``y``. The decision is part of
    the action: the joint action is ``(sigma, a)`` with ``sigma = 1`` for "acquire ``y``" and
    ``a`` the base action, and the reward is the budgeted reward of equation (3),
    ``r* = r - acquisition_cost * sigma``.

    The wrapper always emits ``y``: the acquisition decision for step ``t`` is taken after
    ``x_t`` is seen, so the policy is the one that must leave ``y_t`` unused when it does not
    pay for it (``BonnPolicy`` guarantees this). ``x`` always ends with the previous action
    (zeros after a reset), which the paper folds into ``x_t``: its one-hot for a ``Discrete``
    action space, its value for a ``Box`` one, whose joint action is the ``Box`` of ``(sigma, a)``
    described in :class:`JointAction` (``sigma`` thresholded at 0.5, ``a`` clipped into the bounds).

    An environment that supplies ``y`` lazily (``high_level_observation_space`` and
    ``high_level_observation()``, see :class:`ObservationSplit`) is asked for it only when the
    policy acquires: the observations are then :class:`LazyObservation`, ``y`` zeros until
    ``obs.acquire(sigma)``, which ``BonnPolicy.predict`` calls. Not in the paper.

    :param env: the environment, with a ``Discrete`` or a bounded one-axis ``Box`` action space
        and a ``Box`` or a (flat) ``Dict`` observation space.
    :param acquisition_cost: lambda, the price of one acquisition of ``y`` (>= 0).
    :param low_level: what goes to ``x``. ``None`` is the paper's blind setting: ``x`` is only the
        previous action and ``y`` the whole observation. For a ``Box`` observation, a list of
        indices into the flattened observation; for a ``Dict`` observation, a list of keys. The
        rest of the observation is ``y``.
    :param max_acquisitions: a hard budget: at most this many acquisitions an episode (``None``:
        no budget, the paper's setting). ``x`` then carries the fraction of the budget left and
        the observation a ``"can_acquire"`` key (see :class:`ObservationSplit`); an acquisition
        asked for past the budget is an error. Not in the paper.
    :param exclude: keys of a ``Dict`` observation that neither ``x`` nor ``y`` takes: the ones
        the task does not need (a mission string) or that cannot be flattened (text, nested
        spaces), which are refused otherwise. Not in the paper.
    """

    def __init__(
        self,
        env: gym.Env,
        acquisition_cost: float,
        low_level: LowLevel = None,
        max_acquisitions: int | None = None,
        exclude: Sequence[str] | None = None,
    ) -> None:
        self.joint = JointAction(env.action_space, "AcquisitionWrapper")
        acquisition_cost = check_cost(acquisition_cost)
        low_level = as_low_level(low_level)
        lazy = lazy_high_level(env)
        self.split = ObservationSplit(
            env.observation_space, low_level, self.joint, max_acquisitions, exclude=exclude,
            high_level_space=None if lazy is None else lazy[0],
        )  # fmt: skip
        self._supply = None if lazy is None else HighLevelSupply(self.split, lambda rows: lazy[1](), lazy[2], 1, batched=False)
        self.max_acquisitions = self.split.max_acquisitions
        self.exclude = None if exclude is None else list(exclude)
        self._used = 0
        # Recorded so that gymnasium can rebuild the wrapped environment from its spec.
        gym.utils.RecordConstructorArgs.__init__(
            self,
            acquisition_cost=acquisition_cost,
            low_level=low_level,
            max_acquisitions=max_acquisitions,
            exclude=self.exclude,
        )
        gym.Wrapper.__init__(self, env)
        self.acquisition_cost = acquisition_cost
        self.low_level = low_level
        self._prev_action = self.joint.blank()
        self.observation_space = self.split.observation_space
        self.action_space = self.joint.space

    def _observation(self, obs: Any) -> dict[str, np.ndarray]:
        """Cut a base observation into ``{"x": ..., "y": ...}``; ``x`` ends with the previous action."""
        parts = self.split(obs, self._prev_action, self._used)
        return parts if self._supply is None else self._supply.observation(obs, parts)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._prev_action = self.joint.blank()
        self._used = 0
        return self._observation(obs), info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        sigmas, env_actions, previous = self.joint.split(np.asarray(action)[None])
        sigma = int(sigmas[0])
        self.split.check_acquisitions(sigma, self._used)
        if self._supply is not None:
            self._supply.check_step(sigma)
        self._used += sigma
        obs, reward, terminated, truncated, info = self.env.step(env_actions[0])
        self._prev_action = previous[0]
        info["task_reward"] = float(reward)
        info["acquired"] = sigma
        return self._observation(obs), float(reward) - self.acquisition_cost * sigma, terminated, truncated, info


class ActionNoiseWrapper(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """
    The paper's stochastic variants (Section 5.2, Table 1's epsilon = 0.25 columns): with
    probability ``epsilon`` the chosen action is replaced by one drawn uniformly from the action
    space (possibly the same). The agent is trained on the action it chose, as in the paper;
    ``info["action_replaced"]`` tells when the environment carried out another.

    The rooms and the maze take ``epsilon`` themselves; this wrapper gives the same noise to
    any environment with a ``Discrete`` action space (CartPole, LunarLander), or with a bounded
    ``Box`` one (Pendulum, LunarLanderContinuous), where the random action is drawn uniformly
    within the bounds: the same coin, and the nearest thing to "any action alike" that a
    continuous space has. The continuous case is not in the paper.

    :param env: the environment.
    :param epsilon: the probability of a random action, in [0, 1].
    """

    def __init__(self, env: gym.Env, epsilon: float) -> None:
        space = env.action_space
        if not isinstance(space, (spaces.Discrete, spaces.Box)):
            raise TypeError(f"ActionNoiseWrapper needs a Discrete or a Box action space, got {space}")
        check_action_space(space, "ActionNoiseWrapper")
        self.epsilon = check_epsilon(epsilon)
        gym.utils.RecordConstructorArgs.__init__(self, epsilon=epsilon)
        gym.Wrapper.__init__(self, env)
        self._box = isinstance(space, spaces.Box)
        self._n = 0 if isinstance(space, spaces.Box) else int(space.n)
        self._start = 0 if isinstance(space, spaces.Box) else int(space.start)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._box:
            carried_out, replaced = noisy_box_action(self.np_random, action, self.action_space, self.epsilon)
        else:
            index, replaced = noisy_action(self.np_random, int(action) - self._start, self._n, self.epsilon)
            carried_out = index + self._start
        obs, reward, terminated, truncated, info = self.env.step(carried_out)
        info["action_replaced"] = replaced
        return obs, reward, terminated, truncated, info

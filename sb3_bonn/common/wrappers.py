"""Gymnasium wrappers that set up the budgeted-observation problem of the paper (Section 4)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_bonn_envs.noise import check_epsilon, noisy_action

LowLevel = Sequence[int] | Sequence[str] | None


def as_low_level(low_level: LowLevel) -> list[Any] | None:
    """
    ``low_level`` as a list (or ``None``, the blind setting), a bare string refused.

    :param low_level: the keys or indices that go to ``x``.
    :raises TypeError: for a string, which would otherwise be read as a list of its letters.
    """
    if low_level is None:
        return None
    if isinstance(low_level, (str, bytes)):
        raise TypeError(f"low_level is a list of keys or indices, got the string {low_level!r}: write [{low_level!r}]")
    return list(low_level)


def _flat_bounds(space: spaces.Space) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of ``space`` once flattened by :func:`gymnasium.spaces.flatten`, as float32."""
    flat = spaces.flatten_space(space)
    assert isinstance(flat, spaces.Box)
    return flat.low.astype(np.float32), flat.high.astype(np.float32)


def _flattener(space: spaces.Space) -> Callable[[Any], Any] | None:
    """
    A fast function doing what :func:`gymnasium.spaces.flatten` does for ``space``, or ``None``
    where a value of ``space`` is flat already (a 1-D ``Box`` or ``MultiBinary``): the wrapper
    then takes it as it is, which saves a call per key and step on the rooms.
    """
    if isinstance(space, (spaces.Box, spaces.MultiBinary)):
        return None if len(space.shape) == 1 else np.ravel
    return lambda value: spaces.flatten(space, value)


def check_cost(acquisition_cost: Any) -> float:
    """
    ``acquisition_cost`` as a float, or a ``ValueError`` that says what is wrong with it.

    :param acquisition_cost: lambda, the price of one acquisition: a finite number >= 0.
    :return: it as a float.
    """
    number = isinstance(acquisition_cost, (int, float, np.floating, np.integer)) and not isinstance(acquisition_cost, bool)
    if not number or not math.isfinite(float(acquisition_cost)) or acquisition_cost < 0:
        raise ValueError(f"acquisition_cost must be a finite number >= 0, got {acquisition_cost!r}")
    return float(acquisition_cost)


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
    pay for it (``BonnPolicy`` guarantees this). ``x`` always ends with the one-hot of the
    previous action (zeros after a reset), which the paper folds into ``x_t``.

    :param env: the environment, with a ``Discrete`` action space and a ``Box`` or a (flat)
        ``Dict`` observation space.
    :param acquisition_cost: lambda, the price of one acquisition of ``y`` (>= 0).
    :param low_level: what goes to ``x``. ``None`` is the paper's blind setting: ``x`` is only the
        previous action and ``y`` the whole observation. For a ``Box`` observation, a list of
        indices into the flattened observation; for a ``Dict`` observation, a list of keys. The
        rest of the observation is ``y``.
    """

    def __init__(self, env: gym.Env, acquisition_cost: float, low_level: LowLevel = None) -> None:
        if not isinstance(env.action_space, spaces.Discrete):
            raise TypeError(
                f"AcquisitionWrapper needs a Discrete action space, got {env.action_space}: "
                "the acquisition decision is joined to a discrete action"
            )
        acquisition_cost = check_cost(acquisition_cost)
        low_level = as_low_level(low_level)
        self._x_select, self._y_select, x_low, x_high, y_low, y_high = self._split(env.observation_space, low_level)
        # Recorded so that gymnasium can rebuild the wrapped environment from its spec.
        gym.utils.RecordConstructorArgs.__init__(self, acquisition_cost=acquisition_cost, low_level=low_level)
        gym.Wrapper.__init__(self, env)
        self.acquisition_cost = acquisition_cost
        self.low_level = low_level
        self.n_actions = int(env.action_space.n)
        self._action_start = int(env.action_space.start)
        self._prev_action = np.zeros(self.n_actions, dtype=np.float32)
        # Resolved once: the observation space's type and each part's flattening, looked up per step otherwise.
        base = env.observation_space
        self._keyed = isinstance(base, spaces.Dict)
        if self._keyed:
            flatten = {k: _flattener(sub) for k, sub in base.spaces.items()}
            self._x_parts = [(k, flatten[k]) for k in self._x_select]
            self._y_parts = [(k, flatten[k]) for k in self._y_select]
        else:
            self._flatten_base = _flattener(base)
        self.observation_space = spaces.Dict(
            {
                "x": spaces.Box(
                    np.concatenate([x_low, np.zeros(self.n_actions, np.float32)]),
                    np.concatenate([x_high, np.ones(self.n_actions, np.float32)]),
                    dtype=np.float32,
                ),
                "y": spaces.Box(y_low, y_high, dtype=np.float32),
            }
        )
        self.action_space = spaces.MultiDiscrete([2, self.n_actions])

    @staticmethod
    def _split(space: spaces.Space, low_level: LowLevel) -> tuple[Any, Any, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """
        Validate ``low_level`` against ``space`` and return how to cut an observation into x and y.

        :return: the selectors of x and y (index arrays for a ``Box``, key lists for a ``Dict``)
            and the flat bounds of each part.
        """
        if isinstance(space, spaces.Dict):
            for key, sub in space.spaces.items():
                if isinstance(sub, (spaces.Dict, spaces.Tuple)):
                    raise ValueError(f"nested observation spaces are not supported: key {key!r} is a {type(sub).__name__}")
            keys = list(space.spaces)
            if low_level is None:
                x_keys: list[str] = []
            else:
                x_keys = list(low_level)
                missing = [k for k in x_keys if k not in space.spaces]
                if missing:
                    raise KeyError(f"low_level keys {missing} are not in the observation space (keys: {keys})")
                if len(set(x_keys)) != len(x_keys):
                    raise ValueError(f"low_level has repeated keys: {x_keys}")
            y_keys = [k for k in keys if k not in x_keys]
            if not y_keys:
                raise ValueError("low_level takes every key: nothing is left for the high-level observation y")

            def bounds(ks: list[str]) -> tuple[np.ndarray, np.ndarray]:
                parts = [_flat_bounds(space.spaces[k]) for k in ks]
                empty = np.zeros(0, np.float32)
                return (
                    np.concatenate([p[0] for p in parts]) if parts else empty,
                    np.concatenate([p[1] for p in parts]) if parts else empty,
                )

            return (x_keys, y_keys, *bounds(x_keys), *bounds(y_keys))

        if isinstance(space, (spaces.Box, spaces.Discrete, spaces.MultiBinary, spaces.MultiDiscrete)):
            low, high = _flat_bounds(space)
            size = low.shape[0]
            if low_level is None:
                x_idx = np.zeros(0, dtype=np.int64)
            else:
                if any(isinstance(i, str) for i in low_level):
                    raise TypeError(f"low_level for a {type(space).__name__} observation must be indices, got {low_level}")
                x_idx = np.asarray(list(low_level), dtype=np.int64)
                bad = [int(i) for i in x_idx if not -size <= i < size]
                if bad:
                    raise IndexError(f"low_level indices {bad} are out of range for an observation of size {size}")
                x_idx = x_idx % size
                if len(set(x_idx.tolist())) != len(x_idx):
                    raise ValueError(f"low_level has repeated indices: {list(low_level)}")
            y_idx = np.setdiff1d(np.arange(size), x_idx)
            if y_idx.size == 0:
                raise ValueError("low_level takes every index: nothing is left for the high-level observation y")
            return (x_idx, y_idx, low[x_idx], high[x_idx], low[y_idx], high[y_idx])

        raise TypeError(f"unsupported observation space {space}: use a Box or a flat Dict")

    def _observation(self, obs: Any) -> dict[str, np.ndarray]:
        """Cut a base observation into ``{"x": ..., "y": ...}``; ``x`` ends with the previous action."""
        if self._keyed:
            x_parts = [obs[k] if f is None else f(obs[k]) for k, f in self._x_parts]
            y_parts = [obs[k] if f is None else f(obs[k]) for k, f in self._y_parts]
            x = np.concatenate([*x_parts, self._prev_action], dtype=np.float32)
            y = np.concatenate(y_parts, dtype=np.float32)
        else:
            flat = np.asarray(obs) if self._flatten_base is None else self._flatten_base(obs)
            x = np.concatenate([flat[self._x_select], self._prev_action], dtype=np.float32)
            y = flat[self._y_select].astype(np.float32)
        return {"x": x, "y": y}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._prev_action = np.zeros(self.n_actions, dtype=np.float32)
        return self._observation(obs), info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        sigma, a = int(action[0]), int(action[1])
        if sigma not in (0, 1) or not 0 <= a < self.n_actions:
            # Caught here: a sigma of 2 would charge twice, of -1 pay the agent, a negative a wrap around.
            raise ValueError(f"the action must be (sigma, a) in MultiDiscrete([2, {self.n_actions}]), got {action}")
        obs, reward, terminated, truncated, info = self.env.step(a + self._action_start)
        self._prev_action = np.zeros(self.n_actions, dtype=np.float32)
        self._prev_action[a] = 1.0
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
    any environment with a ``Discrete`` action space (CartPole, LunarLander).

    :param env: the environment.
    :param epsilon: the probability of a random action, in [0, 1].
    """

    def __init__(self, env: gym.Env, epsilon: float) -> None:
        if not isinstance(env.action_space, spaces.Discrete):
            raise TypeError(f"ActionNoiseWrapper needs a Discrete action space, got {env.action_space}")
        self.epsilon = check_epsilon(epsilon)
        gym.utils.RecordConstructorArgs.__init__(self, epsilon=epsilon)
        gym.Wrapper.__init__(self, env)
        self._n = int(env.action_space.n)
        self._start = int(env.action_space.start)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        chosen = int(action) - self._start
        carried_out, replaced = noisy_action(self.np_random, chosen, self._n, self.epsilon)
        obs, reward, terminated, truncated, info = self.env.step(carried_out + self._start)
        info["action_replaced"] = replaced
        return obs, reward, terminated, truncated, info

"""Gymnasium wrappers that set up the budgeted-observation problem of the paper (Section 4)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_bonn_envs.noise import check_epsilon, noisy_action, noisy_box_action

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
    A function doing what :func:`gymnasium.spaces.flatten` does for ``space``, on one value or on
    a batch of them (leading axes kept), or ``None`` where a value is flat already (a 1-D ``Box``
    or ``MultiBinary``): the split then takes it as it is, which saves a call per key and step.

    :raises TypeError: for a space that has no flat form here (nested, text, graphs, ...).
    """
    if isinstance(space, (spaces.Box, spaces.MultiBinary)):
        if len(space.shape) == 1:
            return None
        n_axes = len(space.shape)
        return lambda value: np.reshape(value, (*np.shape(value)[: np.ndim(value) - n_axes], -1))
    if isinstance(space, spaces.Discrete):
        eye, start = np.eye(int(space.n), dtype=np.float32), int(space.start)
        return lambda value: eye[np.asarray(value) - start]
    if isinstance(space, spaces.MultiDiscrete) and space.nvec.ndim == 1:
        eyes, starts = [np.eye(int(n), dtype=np.float32) for n in space.nvec], space.start
        return lambda value: np.concatenate(
            [eye[np.asarray(value)[..., i] - starts[i]] for i, eye in enumerate(eyes)], axis=-1
        )
    raise TypeError(f"a {type(space).__name__} observation cannot be flattened into x or y")


def check_action_space(space: spaces.Space, who: str) -> None:
    """
    Refuse a ``Box`` action space that the Gaussian actor and the joint action cannot take: one
    of more than one axis, or one with an infinite bound.

    :param space: an action space (any other kind passes).
    :param who: the class named in the error.
    :raises ValueError: naming the problem.
    """
    if not isinstance(space, spaces.Box):
        return
    if len(space.shape) != 1:
        raise ValueError(f"{who} takes a Box action space of one axis, shape (d,); got shape {space.shape}")
    if not (np.isfinite(space.low).all() and np.isfinite(space.high).all()):
        raise ValueError(
            f"{who} needs finite bounds on a Box action space, got low={space.low}, high={space.high}: the "
            "Gaussian actor's samples are clipped into the bounds before the environment steps, and BONN's x "
            "carries the previous action within them; declare the bounds the environment accepts"
        )


class JointAction:
    """
    BONN's joint action ``(sigma, a)`` over an environment's action space (Section 4), and the
    previous action that ends ``x``: one home for :class:`AcquisitionWrapper` (one action) and
    :class:`~sb3_bonn.common.vec_env.AcquisitionVecEnv` (a batch).

    - ``Discrete(n)``: the joint space is ``MultiDiscrete([2, n])`` and ``x`` ends with the one-hot of ``a``.
    - ``Box`` of shape ``(d,)`` with finite bounds: the joint space is the ``Box`` of ``1 + d``
      slots, ``sigma`` in the first (within [0, 1]) and ``a`` in the others (within the
      environment's bounds), a form that SB3's buffers, ``predict`` and ``evaluate_policy`` carry
      as they carry any ``Box`` (they take no ``Tuple``). ``sigma = 1`` where the first slot is at
      least 0.5, so that every point of the space is an action; ``a`` is clipped into the bounds,
      as SB3 clips before the environment steps, and ``x`` ends with its value (zeros at an
      episode's start: that part of ``x`` has bounds that take in 0). Not in the paper, whose
      actions are discrete.

    :param action_space: the environment's action space.
    :param who: the class named in errors.
    """

    def __init__(self, action_space: spaces.Space, who: str) -> None:
        self.continuous = isinstance(action_space, spaces.Box)
        if isinstance(action_space, spaces.Box):
            check_action_space(action_space, who)
            self.low, self.high = action_space.low.astype(np.float32), action_space.high.astype(np.float32)
            self.dtype = action_space.dtype
            self.space: spaces.Space = spaces.Box(
                np.concatenate([[0.0], self.low]).astype(np.float32),
                np.concatenate([[1.0], self.high]).astype(np.float32),
                dtype=np.float32,
            )
            self.previous_low, self.previous_high = np.minimum(self.low, 0.0), np.maximum(self.high, 0.0)
        elif isinstance(action_space, spaces.Discrete):
            self.n, self.start = int(action_space.n), int(action_space.start)
            self.space = spaces.MultiDiscrete([2, self.n])
            self.previous_low, self.previous_high = np.zeros(self.n, np.float32), np.ones(self.n, np.float32)
            self._eye = np.eye(self.n, dtype=np.float32)
        else:
            raise TypeError(
                f"{who} needs a Discrete or a Box action space, got {action_space}: "
                "the acquisition decision is joined to the action"
            )

    def blank(self, *lead: int) -> np.ndarray:
        """
        The previous action at an episode's start: zeros, ``(*lead, width)``.

        :param lead: leading axes (the number of environments of a batch; none for one).
        """
        return np.zeros((*lead, len(self.previous_low)), dtype=np.float32)

    def split(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        A batch of joint actions ``(n, 1 + m)`` as ``sigma`` ``(n,)`` int64, the environment's
        actions and the previous-action part of the next ``x`` ``(n, width)``.

        :param actions: the joint actions.
        :raises ValueError: for actions outside the joint space (a discrete ``sigma`` of 2 would
            charge twice, of -1 pay the agent, a negative ``a`` wrap around), or not finite.
        """
        actions = np.asarray(actions)
        if self.continuous:
            if actions.ndim != 2 or actions.shape[1] != self.space.shape[0] or not np.isfinite(actions).all():
                raise ValueError(f"the actions must be finite (sigma, a) rows of {self.space}, got {actions.tolist()}")
            a = np.clip(actions[:, 1:], self.low, self.high)
            return (actions[:, 0] >= 0.5).astype(np.int64), a.astype(self.dtype), a.astype(np.float32)
        whole = actions.dtype.kind in "iu" or (actions.dtype.kind == "f" and bool((actions == np.round(actions)).all()))
        if actions.ndim != 2 or actions.shape[1] != 2 or not whole:
            raise ValueError(f"the actions must be (sigma, a) integer pairs of shape (n, 2), got {actions.tolist()}")
        sigma, a = actions[:, 0].astype(np.int64), actions[:, 1].astype(np.int64)
        if ((sigma != 0) & (sigma != 1)).any() or (a < 0).any() or (a >= self.n).any():
            raise ValueError(f"the actions must be (sigma, a) in MultiDiscrete([2, {self.n}]), got {actions.tolist()}")
        return sigma, a + self.start, self._eye[a]


class ObservationSplit:
    """
    How an environment's observation is cut into ``{"x", "y"}``, ``x`` ending with the previous
    action (a one-hot, or a ``Box``'s value; see :class:`JointAction`): one home for
    :class:`AcquisitionWrapper` (one observation) and
    :class:`~sb3_bonn.common.vec_env.AcquisitionVecEnv` (a batch of them).

    :param space: the environment's observation space, a ``Box`` (or another flat space) or a flat ``Dict``.
    :param low_level: what goes to ``x`` (see :class:`AcquisitionWrapper`).
    :param joint: the joint action, whose previous-action part ends ``x``.
    :param max_acquisitions: a hard budget of acquisitions per episode (``None``: none). With one,
        ``x`` carries the fraction of the budget left before the action's one-hot, and the key
        ``"can_acquire"`` (1 while the budget lasts, 0 once it is spent) tells the policy which
        choices it has.
    """

    def __init__(
        self, space: spaces.Space, low_level: LowLevel, joint: JointAction, max_acquisitions: int | None = None
    ) -> None:
        low_level = as_low_level(low_level)
        self.max_acquisitions = check_budget(max_acquisitions)
        self.keyed = isinstance(space, spaces.Dict)
        if self.keyed:
            assert isinstance(space, spaces.Dict)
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
            self.x_parts = [(k, self._key_flattener(k, space.spaces[k])) for k in x_keys]
            self.y_parts = [(k, self._key_flattener(k, space.spaces[k])) for k in y_keys]

            def bounds(ks: list[str]) -> tuple[np.ndarray, np.ndarray]:
                parts = [_flat_bounds(space.spaces[k]) for k in ks]
                empty = np.zeros(0, np.float32)
                return (
                    np.concatenate([p[0] for p in parts]) if parts else empty,
                    np.concatenate([p[1] for p in parts]) if parts else empty,
                )

            (x_low, x_high), (y_low, y_high) = bounds(x_keys), bounds(y_keys)
        elif isinstance(space, (spaces.Box, spaces.Discrete, spaces.MultiBinary, spaces.MultiDiscrete)):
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
            self.x_index, self.y_index = x_idx, y_idx
            self.flatten = _flattener(space)
            x_low, x_high, y_low, y_high = low[x_idx], high[x_idx], low[y_idx], high[y_idx]
        else:
            raise TypeError(f"unsupported observation space {space}: use a Box or a flat Dict")
        budget = np.zeros(int(self.max_acquisitions is not None), np.float32)
        parts = {
            "x": spaces.Box(
                np.concatenate([x_low, budget, joint.previous_low]),
                np.concatenate([x_high, budget + 1.0, joint.previous_high]),
                dtype=np.float32,
            ),
            "y": spaces.Box(y_low, y_high, dtype=np.float32),
        }
        if self.max_acquisitions is not None:
            parts["can_acquire"] = spaces.Box(0.0, 1.0, (1,), dtype=np.float32)
        self.observation_space = spaces.Dict(parts)

    @staticmethod
    def _key_flattener(key: str, space: spaces.Space) -> Callable[[Any], Any] | None:
        try:
            return _flattener(space)
        except TypeError as error:
            raise TypeError(f"the observation's key {key!r}: {error}") from None

    def __call__(self, obs: Any, prev_action: np.ndarray, used: Any = 0) -> dict[str, np.ndarray]:
        """
        ``{"x": [x part, prev_action], "y": y part}`` of one observation, or of a batch (then
        ``prev_action`` is ``(n, width)``); with a budget, ``x`` holds the fraction of it left
        before ``prev_action``, and ``"can_acquire"`` is there.

        :param obs: the environment's observation(s).
        :param prev_action: the previous action(s) as :meth:`JointAction.split` gives them, zeros at an episode's start.
        :param used: the acquisitions made so far in the episode(s) (with a budget).
        """
        tail = [prev_action]
        if self.max_acquisitions is not None:
            left = np.asarray(self.max_acquisitions - np.asarray(used), dtype=np.float32)[..., None]
            tail = [left / max(self.max_acquisitions, 1), prev_action]
        if self.keyed:
            x_parts = [obs[k] if f is None else f(obs[k]) for k, f in self.x_parts]
            y_parts = [obs[k] if f is None else f(obs[k]) for k, f in self.y_parts]
            x = np.concatenate([*x_parts, *tail], axis=-1, dtype=np.float32)
            y = np.concatenate(y_parts, axis=-1, dtype=np.float32)
        else:
            flat = np.asarray(obs) if self.flatten is None else self.flatten(obs)
            x = np.concatenate([flat[..., self.x_index], *tail], axis=-1, dtype=np.float32)
            y = flat[..., self.y_index].astype(np.float32)
        if self.max_acquisitions is None:
            return {"x": x, "y": y}
        return {"x": x, "y": y, "can_acquire": (left > 0).astype(np.float32)}

    def check_acquisitions(self, sigma: np.ndarray, used: np.ndarray) -> None:
        """
        Refuse an acquisition asked for once the budget is spent (a policy that reads
        ``"can_acquire"`` never asks).

        :param sigma: the acquisition choices, one or a batch.
        :param used: the acquisitions made so far in the episode(s).
        """
        if self.max_acquisitions is not None and np.any(
            (np.asarray(sigma) == 1) & (np.asarray(used) >= self.max_acquisitions)
        ):
            raise ValueError(
                f"an acquisition was asked for after the episode's budget of {self.max_acquisitions} was spent: "
                "the observation's 'can_acquire' is 0 there"
            )


def check_budget(max_acquisitions: Any) -> int | None:
    """
    ``max_acquisitions`` as an int (or ``None``), or a ``ValueError`` naming what is wrong.

    :param max_acquisitions: a hard budget of acquisitions per episode, an integer >= 0.
    """
    if max_acquisitions is None:
        return None
    if isinstance(max_acquisitions, bool) or not isinstance(max_acquisitions, (int, np.integer)) or max_acquisitions < 0:
        raise ValueError(
            f"max_acquisitions is a number of acquisitions per episode, an integer >= 0; got {max_acquisitions!r}"
        )
    return int(max_acquisitions)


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
    pay for it (``BonnPolicy`` guarantees this). ``x`` always ends with the previous action
    (zeros after a reset), which the paper folds into ``x_t``: its one-hot for a ``Discrete``
    action space, its value for a ``Box`` one, whose joint action is the ``Box`` of ``(sigma, a)``
    described in :class:`JointAction` (``sigma`` thresholded at 0.5, ``a`` clipped into the bounds).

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
    """

    def __init__(
        self, env: gym.Env, acquisition_cost: float, low_level: LowLevel = None, max_acquisitions: int | None = None
    ) -> None:
        self.joint = JointAction(env.action_space, "AcquisitionWrapper")
        acquisition_cost = check_cost(acquisition_cost)
        low_level = as_low_level(low_level)
        self.split = ObservationSplit(env.observation_space, low_level, self.joint, max_acquisitions)
        self.max_acquisitions = self.split.max_acquisitions
        self._used = 0
        # Recorded so that gymnasium can rebuild the wrapped environment from its spec.
        gym.utils.RecordConstructorArgs.__init__(
            self, acquisition_cost=acquisition_cost, low_level=low_level, max_acquisitions=max_acquisitions
        )
        gym.Wrapper.__init__(self, env)
        self.acquisition_cost = acquisition_cost
        self.low_level = low_level
        self._prev_action = self.joint.blank()
        self.observation_space = self.split.observation_space
        self.action_space = self.joint.space

    def _observation(self, obs: Any) -> dict[str, np.ndarray]:
        """Cut a base observation into ``{"x": ..., "y": ...}``; ``x`` ends with the previous action."""
        return self.split(obs, self._prev_action, self._used)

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

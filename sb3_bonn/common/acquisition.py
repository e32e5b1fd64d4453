"""The parts of the budgeted-observation problem (Section 4 of the paper) that the single
environment's :class:`~sb3_bonn.AcquisitionWrapper` and the ``VecEnv``'s
:class:`~sb3_bonn.common.vec_env.AcquisitionVecEnv` share: the joint action ``(sigma, a)``
(:class:`JointAction`), the cut of an observation into ``x`` and ``y`` (:class:`ObservationSplit`),
``y`` supplied only when bought (:class:`LazyObservation`, :class:`HighLevelSupply`), and the
checks of the cost and of the budget.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space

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


def leave_out(space: spaces.Space, exclude: Sequence[str] | None, low_level: list[Any] | None) -> spaces.Space:
    """
    ``space`` without the keys of ``exclude``, which neither ``x`` nor ``y`` holds.

    :param space: the environment's observation space.
    :param exclude: keys of a ``Dict`` observation to leave out (``None``: none).
    :param low_level: the keys that go to ``x``, which cannot be left out too.
    :raises TypeError: for ``exclude`` on an observation that is not a ``Dict``, or a bare string.
    :raises KeyError: for a key that is not in the observation.
    :raises ValueError: for a key that ``low_level`` gives to ``x``.
    """
    if not exclude:
        return space
    if isinstance(exclude, (str, bytes)):
        raise TypeError(f"exclude is a list of keys, got the string {exclude!r}: write [{exclude!r}]")
    if not isinstance(space, spaces.Dict):
        raise TypeError(f"exclude leaves keys of a Dict observation out; this observation is a {type(space).__name__}")
    missing = [k for k in exclude if k not in space.spaces]
    if missing:
        raise KeyError(f"exclude keys {missing} are not in the observation space (keys: {list(space.spaces)})")
    both = [k for k in exclude if k in (low_level or [])]
    if both:
        raise ValueError(f"keys {both} are both in low_level and in exclude: x cannot hold a key that is left out")
    return spaces.Dict({k: sub for k, sub in space.spaces.items() if k not in exclude})


def merged_space(space: spaces.Space, high_level_space: spaces.Space, low_level: list[Any] | None) -> spaces.Dict:
    """
    The observation space of a lazy environment once its lazily supplied keys are in: its
    observation's ``Dict`` and its ``high_level_observation_space``, in one ``Dict`` (gymnasium
    orders the keys, so the eager form of the same environment has the same space).

    :param space: the environment's observation space.
    :param high_level_space: its ``high_level_observation_space``.
    :param low_level: the keys that go to ``x``.
    :raises TypeError: for spaces that are not both ``Dict``.
    :raises ValueError: for keys in both, an empty ``high_level_observation_space``, or a lazy key in ``x``.
    """
    if not (isinstance(space, spaces.Dict) and isinstance(high_level_space, spaces.Dict)):
        raise TypeError(
            "an environment that supplies y lazily needs a Dict observation space and a Dict "
            f"high_level_observation_space, whose keys join y; got {space} and {high_level_space}"
        )
    if not high_level_space.spaces:
        raise ValueError("high_level_observation_space is an empty Dict: a lazy environment supplies at least one key")
    shared = sorted(set(space.spaces) & set(high_level_space.spaces))
    if shared:
        raise ValueError(f"the keys {shared} are in both the observation and high_level_observation_space: each comes one way")
    in_x = [key for key in low_level or [] if key in high_level_space.spaces]
    if in_x:
        raise ValueError(
            f"low_level keys {in_x} are supplied by high_level_observation() on the steps that acquire only: "
            "they cannot be in x, which is seen at every step"
        )
    return spaces.Dict({**space.spaces, **high_level_space.spaces})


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
        # Both columns' bounds in two reductions: per call, not per element, is what a check costs here.
        low, high = (actions.min(axis=0).tolist(), actions.max(axis=0).tolist()) if len(actions) else ((0, 0), (0, 0))
        if low[0] < 0 or high[0] > 1 or low[1] < 0 or high[1] >= self.n:
            raise ValueError(f"the actions must be (sigma, a) in MultiDiscrete([2, {self.n}]), got {actions.tolist()}")
        sigma, a = actions[:, 0].astype(np.int64), actions[:, 1].astype(np.int64)
        return sigma, a + self.start, self._eye[a]


class ObservationSplit:
    """
    How an environment's observation is cut into ``{"x", "y"}``, ``x`` ending with the previous
    action (a one-hot, or a ``Box``'s value; see :class:`JointAction`): one home for
    :class:`AcquisitionWrapper` (one observation) and
    :class:`~sb3_bonn.common.vec_env.AcquisitionVecEnv` (a batch of them).

    **Lazy y** (not in the paper): an environment whose ``y`` is costly to compute (a planner, a
    sensor, a large model) can compute it only on the steps that acquire. Its observation holds the
    cheap keys only, and it declares the others:

    - a single environment (``gymnasium.Env``): ``high_level_observation_space``, a ``Dict`` of
      the keys it supplies lazily, and ``high_level_observation()``, their values for the
      current observation (a dict of arrays of those shapes);
    - a batched one (``gymnasium.vector.VectorEnv``): ``single_high_level_observation_space`` and
      ``high_level_observation(rows)``, the values of the copies ``rows``, batch first.

    The acquisition step then calls the method for the copies that acquire and for no other:
    its observations are :class:`LazyObservation`, whose ``y`` is zeros until the policy, having
    drawn ``sigma_t``, calls ``acquire(sigma)`` (``BonnPolicy`` does, in training, ``predict``
    and evaluation). ``y`` is cut as for the eager environment whose observation holds every key
    (:func:`merged_space`), so a model trained on one acts on the other. Where ``sigma_t = 0``,
    ``y`` is zeros: it reaches nothing by construction, and a step whose action has ``sigma = 0``
    where ``y`` was supplied is refused. A ``high_level_observation_space`` of ``None`` is an eager
    environment.

    :param space: the environment's observation space, a ``Box`` (or another flat space) or a flat ``Dict``.
        ``y`` keeps the shape and dtype of an image (SB3's ``is_image_space``) when it is the
        whole observation or the one key it takes, for a CNN (the policy's ``y_extractor_class``);
        otherwise ``y`` is flattened to float32, as ``x`` always is.
    :param low_level: what goes to ``x`` (see :class:`AcquisitionWrapper`).
    :param joint: the joint action, whose previous-action part ends ``x``.
    :param max_acquisitions: a hard budget of acquisitions per episode (``None``: none). With one,
        ``x`` carries the fraction of the budget left before the action's one-hot, and the key
        ``"can_acquire"`` (1 while the budget lasts, 0 once it is spent) tells the policy which
        choices it has.
    :param exclude: keys of a ``Dict`` observation that neither part takes (:func:`leave_out`).
    :param high_level_space: a lazy environment's ``high_level_observation_space`` (``None``: an
        eager one, whose observation holds ``y``).
    """

    def __init__(
        self,
        space: spaces.Space,
        low_level: LowLevel,
        joint: JointAction,
        max_acquisitions: int | None = None,
        exclude: Sequence[str] | None = None,
        high_level_space: spaces.Space | None = None,
    ) -> None:
        low_level = as_low_level(low_level)
        self.max_acquisitions = check_budget(max_acquisitions)
        space = leave_out(space, exclude, low_level)
        self.high_level_space = high_level_space
        if high_level_space is not None:
            space = merged_space(space, high_level_space, low_level)
        self.keyed = isinstance(space, spaces.Dict)
        if self.keyed:
            assert isinstance(space, spaces.Dict)
            for key, sub in space.spaces.items():
                if isinstance(sub, (spaces.Dict, spaces.Tuple)):
                    raise ValueError(
                        f"nested observation spaces are not supported: key {key!r} is a {type(sub).__name__} "
                        f"(leave it out with exclude=[{key!r}])"
                    )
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
            image = space.spaces[y_keys[0]] if len(y_keys) == 1 and is_image_space(space.spaces[y_keys[0]]) else None
            self.y_parts = [(k, None if image is not None else self._key_flattener(k, space.spaces[k])) for k in y_keys]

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
            image = space if low_level is None and is_image_space(space) else None
            self.flatten = _flattener(space)
            x_low, x_high, y_low, y_high = low[x_idx], high[x_idx], low[y_idx], high[y_idx]
        else:
            raise TypeError(f"unsupported observation space {space}: use a Box or a flat Dict")
        self.image_y = image is not None
        budget = np.zeros(int(self.max_acquisitions is not None), np.float32)
        parts = {
            "x": spaces.Box(
                np.concatenate([x_low, budget, joint.previous_low]),
                np.concatenate([x_high, budget + 1.0, joint.previous_high]),
                dtype=np.float32,
            ),
            "y": image if image is not None else spaces.Box(y_low, y_high, dtype=np.float32),
        }
        if self.max_acquisitions is not None:
            parts["can_acquire"] = spaces.Box(0.0, 1.0, (1,), dtype=np.float32)
        self.observation_space = spaces.Dict(parts)

    @staticmethod
    def _key_flattener(key: str, space: spaces.Space) -> Callable[[Any], Any] | None:
        try:
            return _flattener(space)
        except TypeError as error:
            raise TypeError(f"the observation's key {key!r}: {error}; leave it out with exclude=[{key!r}]") from None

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
            x = np.concatenate([*x_parts, *tail], axis=-1, dtype=np.float32)
        else:
            flat = np.asarray(obs) if self.flatten is None else self.flatten(obs)
            x = np.concatenate([flat[..., self.x_index], *tail], axis=-1, dtype=np.float32)
        if self.high_level_space is None:
            y = self.high_level(obs)
        else:
            # A lazy environment's y is zeros until it is bought (LazyObservation.acquire).
            y_space = self.observation_space["y"]
            y = np.zeros((*x.shape[:-1], *y_space.shape), y_space.dtype)
        if self.max_acquisitions is None:
            return {"x": x, "y": y}
        return {"x": x, "y": y, "can_acquire": (left > 0).astype(np.float32)}

    def high_level(self, obs: Any, supplied: Mapping[str, Any] | None = None) -> np.ndarray:
        """
        ``y`` of one observation or a batch: for a lazy environment, of the observation with the
        values its ``high_level_observation`` supplied for it.

        :param obs: the environment's observation(s).
        :param supplied: the lazily supplied keys' values (``None``: an eager environment).
        """
        if supplied is not None:
            obs = {**obs, **supplied}
        if self.keyed:
            y_parts = [obs[k] if f is None else f(obs[k]) for k, f in self.y_parts]
            # An image y is kept as it is (copied: the environment may reuse its array).
            return np.array(y_parts[0]) if self.image_y else np.concatenate(y_parts, axis=-1, dtype=np.float32)
        if self.image_y:
            return np.array(obs)
        flat = np.asarray(obs) if self.flatten is None else self.flatten(obs)
        return flat[..., self.y_index].astype(np.float32)

    def check_supplied(self, value: Any, lead: tuple[int, ...], source: str) -> None:
        """
        Refuse what a lazy environment's ``high_level_observation`` returned unless it has the
        keys and shapes of ``high_level_observation_space``.

        :param value: what it returned (a dict, as the protocol asks).
        :param lead: the batch axes expected in front (``()`` for one environment, ``(k,)`` for ``k`` copies).
        :param source: the method, as the error names it.
        :raises ValueError: naming the key, the shape expected and the shape got.
        """
        space = self.high_level_space
        assert isinstance(space, spaces.Dict)
        if not isinstance(value, dict) or value.keys() != space.spaces.keys():
            got = f"the keys {sorted(value)}" if isinstance(value, dict) else f"a {type(value).__name__}"
            raise ValueError(
                f"{source} returned {got}, where high_level_observation_space asks for the keys {list(space.spaces)}"
            )
        for key, sub in space.spaces.items():
            shape, expected = np.shape(value[key]), (*lead, *sub.shape)
            if shape != expected:
                copies = f" ({lead[0]} copies asked for, then {sub})" if lead else f" ({sub})"
                raise ValueError(f"{source} returned {key!r} of shape {shape}, where shape {expected} is expected{copies}")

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


class LazyObservation(dict):  # type: ignore[type-arg]
    """
    The ``{"x", "y", ...}`` observation of an environment that supplies ``y`` lazily (see
    :class:`ObservationSplit`): ``y`` is zeros until :meth:`acquire` fills it for the copies that
    acquire, asking the environment for those copies only. A deep copy (SB3's ``predict`` makes
    one) or a pickle is a plain dict of the values as they are.

    :param parts: the observation's arrays.
    :param supply: ``supply(rows)`` gives ``y`` of the rows ``rows`` of the observation, ``(len(rows), y_dim)``.
    """

    def __init__(self, parts: dict[str, np.ndarray], supply: Callable[[np.ndarray], np.ndarray]) -> None:
        super().__init__(parts)
        self._supply = supply

    def acquire(self, sigma: Any) -> np.ndarray:
        """
        Fill ``y`` where ``sigma`` is 1 and return it batch first, ``(n, y_dim)``, zeros where
        ``sigma`` is 0.

        :param sigma: the acquisition choices of the step, ``(n,)`` (one value for one environment).
        """
        y = self["y"].reshape(-1, self["y"].shape[-1])  # a view: the observation's y is filled too
        sigma = np.asarray(sigma).reshape(-1)
        if sigma.shape != (len(y),):
            raise ValueError(f"acquire takes one sigma per environment ({len(y)}), got {sigma.shape}")
        rows = np.flatnonzero(sigma == 1)
        if rows.size:
            y[rows] = self._supply(rows)
        return y

    def __deepcopy__(self, memo: dict[int, Any]) -> dict[str, Any]:
        return {key: copy.deepcopy(value, memo) for key, value in self.items()}

    def __reduce__(self) -> tuple[Any, ...]:
        return dict, (dict(self),)


class HighLevelSupply:
    """
    The purchases of a lazy ``y`` step by step, one home for :class:`AcquisitionWrapper` and
    :class:`~sb3_bonn.common.vec_env.AcquisitionVecEnv`: each observation handed out gets a
    ``supply`` that asks the environment for the rows that acquire, once each, on that step only,
    checks what it returns and cuts ``y`` from it; :meth:`check_step` refuses an action that did
    not pay for a ``y`` supplied.

    :param split: the split, built with the environment's ``high_level_observation_space``.
    :param fetch: ``fetch(rows)`` calls the environment's ``high_level_observation`` for those copies.
    :param source: the method's name, for the errors.
    :param n: the copies (1 for one environment).
    :param batched: whether observations carry a batch axis (a ``VecEnv``'s) or not (one environment's).
    """

    def __init__(
        self, split: ObservationSplit, fetch: Callable[[np.ndarray], Any], source: str, n: int, batched: bool
    ) -> None:
        self.split, self.fetch, self.source, self.batched = split, fetch, source, batched
        self._step = 0
        self._obs: Any = None
        self._bought = np.zeros(n, dtype=bool)

    def observation(self, obs: Any, parts: dict[str, np.ndarray]) -> LazyObservation:
        """
        A new step's observation: ``parts`` (``ObservationSplit`` of ``obs``, ``y`` zeros) that can buy ``y``.

        :param obs: the environment's observation(s), the lazily supplied keys left out.
        :param parts: its split.
        """
        self._step += 1
        self._obs = obs
        self._bought[:] = False
        step = self._step
        return LazyObservation(parts, lambda rows: self._supply(step, rows))

    def _supply(self, step: int, rows: np.ndarray) -> np.ndarray:
        if step != self._step:
            raise RuntimeError("y was asked for on an observation of an earlier step: acquire on the latest one")
        if self._bought[rows].any():
            raise RuntimeError(f"y of this step was acquired already for copies {rows[self._bought[rows]].tolist()}")
        value = self.fetch(rows)
        self.split.check_supplied(value, (len(rows),) if self.batched else (), self.source)
        obs = {key: part[rows] for key, part in self._obs.items()} if self.batched else self._obs
        self._bought[rows] = True
        y = self.split.high_level(obs, value)
        return y if self.batched else y[None]

    def check_step(self, sigma: Any) -> None:
        """
        Refuse a step whose action does not pay for a ``y`` supplied on it (``sigma = 0`` where
        it was bought): the no-leak guarantee at the environment's side.

        :param sigma: the step's acquisition choices.
        """
        leaked = self._bought & (np.asarray(sigma).reshape(-1) == 0)
        if leaked.any():
            raise ValueError(
                f"y was acquired for copies {np.flatnonzero(leaked).tolist()} whose action has sigma = 0: "
                "an acquired y is paid for"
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


def lazy_high_level(env: gym.Env) -> tuple[spaces.Space, Callable[[], Any], str] | None:
    """
    A single environment's lazy ``y`` (see :class:`ObservationSplit`), through its wrappers: its
    ``high_level_observation_space``, its ``high_level_observation`` and that method's name, or
    ``None`` for an eager environment.

    :param env: the environment.
    :raises TypeError: for an environment that declares the space but has no method.
    """
    if not env.has_wrapper_attr("high_level_observation_space"):
        return None
    space = env.get_wrapper_attr("high_level_observation_space")
    if space is None:
        return None
    name = type(env.unwrapped).__name__
    method = env.get_wrapper_attr("high_level_observation") if env.has_wrapper_attr("high_level_observation") else None
    if not callable(method):
        raise TypeError(f"{name} declares high_level_observation_space but has no high_level_observation() method")
    return space, method, f"{name}.high_level_observation()"

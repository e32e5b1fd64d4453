"""What every batched environment shares: B copies of a single environment as numpy arrays.

A batched environment is a ``gymnasium.vector.VectorEnv`` that steps its copies in one call,
their state held as arrays, and equals the single environment step for step: copy ``i``
behaves as ``gym.make(id, **kwargs)`` reset with seed ``s_i`` and stepped with the same actions,
reset with ``reset()`` when an episode ends. For that each copy has its own
``np.random.Generator``, seeded as the single environment's ``np_random`` is by
``reset(seed=s_i)``, and draws from it what the single environment draws, in the same order.

Episodes end as under gymnasium's ``SyncVectorEnv(..., autoreset_mode=AutoresetMode.SAME_STEP)``:
on the step an episode ends, the copy's observation is the first of its next episode,
``infos["final_obs"]`` (an object array) holds the last observation of the ended episode and
``infos["final_info"]`` the step's info of the copies that ended (masks ``_final_obs`` and
``_final_info``); the other infos are the step's info of the copies that went on and the reset
info of those that ended, as arrays with a ``_key`` mask each (``VectorEnv._add_info``'s layout).
The registered time limit is applied as ``TimeLimit`` applies it: truncated after exactly
``max_episode_steps`` steps.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from sb3_bonn_envs.noise import check_epsilon, noisy_actions

Observation = np.ndarray | dict[str, np.ndarray]
Info = dict[str, np.ndarray]


def add_infos(infos: dict[str, Any], values: Info, rows: np.ndarray, num_envs: int) -> dict[str, Any]:
    """
    ``VectorEnv._add_info`` for several copies at once: ``values[key][j]`` is the info of copy
    ``rows[j]``; each key becomes an array over the copies (zeros, or ``None`` for objects,
    where a copy has none) beside its mask ``_key``.

    :param infos: the infos built so far, updated in place.
    :param values: ``(len(rows), ...)`` arrays of the dtypes ``_add_info`` would give.
    :param rows: the copies the values are of.
    :param num_envs: the number of copies.
    :return: ``infos``.
    """
    if len(rows) == 0:  # no copy has these infos: no key, as no _add_info call would make one
        return infos
    for key, value in values.items():
        if key not in infos:
            shape = (num_envs, *value.shape[1:])
            infos[key] = np.full(shape, None, dtype=object) if value.dtype == object else np.zeros(shape, value.dtype)
            infos[f"_{key}"] = np.zeros(num_envs, dtype=bool)
        infos[key][rows] = value
        infos[f"_{key}"][rows] = True
    return infos


def object_array(items: list[Any]) -> np.ndarray:
    """
    A one-dimensional object array of ``items``, which numpy would otherwise stack.

    :param items: the elements.
    """
    array = np.empty(len(items), dtype=object)
    array[:] = items
    return array


class BatchedEnv(VectorEnv, ABC):
    """
    The shared part of the batched environments: seeding, the action check, the action noise,
    the time limit and the SAME_STEP autoreset with its infos. A subclass holds the copies'
    state as arrays and says how they reset (drawing from ``self._rngs[i]`` for copy ``i``), how
    they move, what they observe and what their infos are.

    :param num_envs: the number of copies (>= 1).
    :param single_observation_space: the single environment's observation space.
    :param single_action_space: the single environment's ``Discrete`` action space.
    :param epsilon: probability that an action is replaced by a uniformly random one
        (:func:`sb3_bonn_envs.noise.noisy_action`).
    :param max_episode_steps: the time limit (``None``: none but the environment's own).
    :param render_mode: only ``None``: the copies are not drawn.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        single_observation_space: spaces.Space,
        single_action_space: spaces.Discrete,
        epsilon: float = 0.0,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs is the number of copies and must be an integer >= 1, got {num_envs!r}")
        if max_episode_steps is not None and (int(max_episode_steps) != max_episode_steps or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps must be an integer >= 1 or None, got {max_episode_steps!r}")
        if not isinstance(single_action_space, spaces.Discrete):
            raise TypeError(f"a batched environment takes Discrete actions, got {single_action_space}")
        if render_mode is not None:
            raise ValueError(f"a batched environment is not rendered: render_mode must be None, got {render_mode!r}")
        self.num_envs = int(num_envs)
        self.epsilon = check_epsilon(epsilon)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.render_mode = None
        self.metadata = dict(self.metadata)
        self.single_observation_space = single_observation_space
        self.single_action_space = single_action_space
        self.observation_space = batch_space(single_observation_space, self.num_envs)
        self.action_space = batch_space(single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._seeds: list[int | None] = [None] * self.num_envs
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._started = False

    # ---------------------------------------------------------------- what a subclass says
    @abstractmethod
    def _reset_copies(self, rows: np.ndarray, options: dict[str, Any] | None) -> None:
        """Start a new episode in the copies ``rows``, copy ``i`` drawing from ``self._rngs[i]``."""

    @abstractmethod
    def _advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Carry out ``actions`` (indices, noise applied) in every copy: rewards, terminated, truncated."""

    @abstractmethod
    def _observe(self, rows: np.ndarray | slice) -> Observation:
        """The observations of the copies ``rows``, as the single environment's batched."""

    @abstractmethod
    def _infos(self, rows: np.ndarray | slice, replaced: np.ndarray | None) -> Info:
        """The infos of the copies ``rows``: after a step (``replaced`` given) or a reset (``None``)."""

    # ---------------------------------------------------------------- the shared machinery
    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:  # type: ignore[override]
        """The copies' generators, as ``SyncVectorEnv.np_random`` gives its environments'."""
        return tuple(self._rng(i) for i in range(self.num_envs))

    @property
    def np_random_seed(self) -> tuple[int | None, ...]:  # type: ignore[override]
        """The seeds the copies' generators were made from, as ``SyncVectorEnv.np_random_seed``."""
        for i in range(self.num_envs):
            self._rng(i)
        return tuple(self._seeds)

    def _rng(self, i: int) -> np.random.Generator:
        # Made on first use from fresh entropy, as gymnasium.Env.np_random is.
        if self._rngs[i] is None:
            self._rngs[i], self._seeds[i] = seeding.np_random()
        return self._rngs[i]  # type: ignore[return-value]

    def _seed_list(self, seed: int | list[int | None] | None) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            if seed < 0:
                raise ValueError(f"a seed must be an integer >= 0, got {seed}")
            return [int(seed) + i for i in range(self.num_envs)]  # as SyncVectorEnv and make_vec_env seed copies
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"a list of seeds needs one per copy ({self.num_envs}), got {len(seeds)}")
        bad = [s for s in seeds if s is not None and (isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0)]
        if bad:
            raise ValueError(f"seeds must be integers >= 0 or None, got {bad[:5]}")
        return [None if s is None else int(s) for s in seeds]

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        """
        Reset the copies: ``seed`` ``None`` (each copy's generator goes on, or is made from fresh
        entropy), an int ``s`` (seeds ``s, s + 1, ...``) or a list of one seed (or ``None``) per
        copy. ``options["reset_mask"]`` (a ``(num_envs,)`` bool array) resets only those copies,
        as in ``SyncVectorEnv``; the other options go to every copy's reset.

        :param seed: the seeds.
        :param options: the reset options.
        """
        seeds = self._seed_list(seed)
        options = dict(options) if options is not None else None
        mask = np.ones(self.num_envs, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = options.pop("reset_mask")
            if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (self.num_envs,)):
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({self.num_envs},), got {mask!r}")
            if not mask.any():
                raise ValueError("options['reset_mask'] resets no copy: at least one value must be True")
            if not self._started:
                raise RuntimeError("reset every copy once (without reset_mask) before resetting some of them")
        self._started = True
        rows = np.flatnonzero(mask)
        for i in rows:
            if seeds[i] is not None:
                self._rngs[i], self._seeds[i] = seeding.np_random(seeds[i])
            self._rng(i)
        self._reset_copies(rows, options)
        self._elapsed[rows] = 0
        return self._observe(slice(None)), add_infos({}, self._infos(rows, None), rows, self.num_envs)

    def _check_actions(self, actions: Any) -> np.ndarray:
        array = np.asarray(actions)
        if array.shape != (self.num_envs,):
            raise ValueError(f"actions must be an array of shape ({self.num_envs},), one per copy, got shape {array.shape}")
        if array.dtype.kind not in "iu":
            raise TypeError(f"actions must be integers, got dtype {array.dtype}")
        n, start = int(self.single_action_space.n), int(self.single_action_space.start)
        outside = (array < start) | (array >= start + n)
        if outside.any():
            raise ValueError(
                f"actions must be in [{start}, {start + n}) ({self.single_action_space}), "
                f"got {array[outside][:5].tolist()} at copies {np.flatnonzero(outside)[:5].tolist()}"
            )
        return array.astype(np.int64) - start

    def step(self, actions: Any) -> tuple[Observation, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """
        Step every copy; the copies whose episode ends are reset in the same step.

        :param actions: ``(num_envs,)`` integer actions.
        """
        chosen = self._check_actions(actions)
        if not self._started:
            raise RuntimeError("call reset() before step()")
        carried_out, replaced = noisy_actions(self._rngs, chosen, int(self.single_action_space.n), self.epsilon)
        rewards, terminated, truncated = self._advance(carried_out)
        self._elapsed += 1
        if self.max_episode_steps is not None:
            truncated = truncated | (self._elapsed >= self.max_episode_steps)
        done = terminated | truncated
        step_infos = self._infos(slice(None), replaced)
        if not done.any():
            infos = add_infos({}, step_infos, np.arange(self.num_envs), self.num_envs)
            return self._observe(slice(None)), rewards, terminated, truncated, infos
        ended, going_on = np.flatnonzero(done), np.flatnonzero(~done)
        last = self._observe(ended)
        if isinstance(last, dict):
            final = [{key: value[j] for key, value in last.items()} for j in range(len(ended))]
        else:
            final = list(last)
        final_obs = np.full(self.num_envs, None, dtype=object)
        final_obs[ended] = object_array(final)
        infos: dict[str, Any] = {"final_obs": final_obs, "_final_obs": done.copy()}
        infos["final_info"] = add_infos({}, {k: v[ended] for k, v in step_infos.items()}, ended, self.num_envs)
        infos["_final_info"] = done.copy()
        self._reset_copies(ended, None)
        self._elapsed[ended] = 0
        add_infos(infos, {k: v[going_on] for k, v in step_infos.items()}, going_on, self.num_envs)
        add_infos(infos, self._infos(ended, None), ended, self.num_envs)
        return self._observe(slice(None)), rewards, terminated, truncated, infos

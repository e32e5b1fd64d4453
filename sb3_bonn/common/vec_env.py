"""Many environments as arrays: gymnasium's batched environments behind SB3's ``VecEnv``, and
BONN's acquisition step at the ``VecEnv`` level.

A batched environment (a ``gymnasium.vector.VectorEnv`` that steps all its copies in one numpy
call, such as ``sb3_bonn_envs``' rooms, maze and CartPole) costs a few microseconds a step for
all its copies, where SB3's ``DummyVecEnv`` calls each copy and its wrappers in turn (about 25 us
per copy and step here). SB3 takes no gymnasium ``VectorEnv``: :class:`GymnasiumVecEnv` is the
adapter, and :class:`AcquisitionVecEnv` does for a whole ``VecEnv`` what
:class:`~sb3_bonn.AcquisitionWrapper` does for one environment. :func:`vectorize` turns any
environment source (an id, an :class:`EnvMaker`, a function, an environment or a ``VecEnv``) into the
monitored ``VecEnv`` the algorithms train on, batched where it can be.
"""

from __future__ import annotations

import importlib
import inspect
import time
from collections.abc import Callable, Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import load_env_creator
from gymnasium.vector import AutoresetMode, VectorEnv
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.env_util import is_wrapped, make_vec_env
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.type_aliases import GymEnv
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper, VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from sb3_bonn.common.acquisition import HighLevelSupply, JointAction, LowLevel, ObservationSplit, as_low_level, check_cost
from sb3_bonn.common.wrappers import ActionNoiseWrapper
from sb3_bonn_envs import make_batched
from sb3_bonn_envs.noise import check_epsilon


class GymnasiumVecEnv(VecEnv):
    """
    A gymnasium ``VectorEnv`` as an SB3 ``VecEnv``: SB3's step semantics (an ended episode's copy
    returns the first observation of the next one, the last in ``info["terminal_observation"]``,
    ``info["TimeLimit.truncated"]`` for a time limit), a list of info dicts, and its copies seeded
    ``seed, seed + 1, ...`` at the next reset as ``make_vec_env`` seeds its copies.

    The vector environment must reset its copies in the step that ends their episode
    (``AutoresetMode.SAME_STEP``): with gymnasium's default ``NEXT_STEP`` the step after an end
    is a reset with no reward, which SB3 would count as a step of the next episode.

    :param vector_env: the batched environment.
    :raises ValueError: for another autoreset mode.
    """

    def __init__(self, vector_env: VectorEnv) -> None:
        mode = vector_env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"{type(vector_env).__name__} resets its environments in autoreset mode {mode}: SB3's VecEnv "
                "semantics need AutoresetMode.SAME_STEP (e.g. vector_kwargs={'autoreset_mode': AutoresetMode.SAME_STEP})"
            )
        self.vector_env = vector_env
        self.render_mode = vector_env.render_mode
        super().__init__(vector_env.num_envs, vector_env.single_observation_space, vector_env.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> VecEnvObs:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        options = self._options[0] if self._options and self._options[0] else None
        obs, infos = self.vector_env.reset(seed=seeds, options=options)
        self._check_obs(obs, "reset")
        self.reset_infos = self._unbatch(infos)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, terminated, truncated, infos = self.vector_env.step(self._actions)
        self._check_obs(obs, "step")
        dones = np.logical_or(terminated, truncated)
        # One dict per copy with the time limit's flag, made in one pass: a step's per-copy work
        # in Python is most of what this adapter costs.
        cuts = (np.asarray(truncated) & ~np.asarray(terminated)).tolist()
        step_infos = self._unbatch(infos, [{"TimeLimit.truncated": cut} for cut in cuts])
        if dones.any():
            finals = self._unbatch(infos["final_info"]) if "final_info" in infos else None
            for i in np.flatnonzero(dones).tolist():
                # The top-level info of a copy that reset is its reset info; SB3 gives the step's.
                cut = step_infos[i].pop("TimeLimit.truncated")
                self.reset_infos[i] = step_infos[i]
                if finals is not None:
                    step_infos[i] = finals[i]
                step_infos[i]["terminal_observation"] = infos["final_obs"][i]
                step_infos[i]["TimeLimit.truncated"] = cut
        return obs, np.asarray(rewards, dtype=np.float32), dones, step_infos

    def _check_obs(self, obs: Any, where: str) -> None:
        """Refuse observations that are not arrays of the declared shape (cheap: one comparison per key)."""
        space = self.observation_space
        parts = (
            [(k, obs.get(k) if isinstance(obs, dict) else None, s) for k, s in space.spaces.items()]
            if isinstance(space, spaces.Dict)
            else [("", obs, space)]
        )
        for key, value, sub in parts:
            expected = (self.num_envs, *sub.shape)
            if not isinstance(value, np.ndarray) or value.shape != expected:
                got = type(value).__name__ if not isinstance(value, np.ndarray) else f"an array of shape {value.shape}"
                name = f"observation[{key!r}]" if key else "observation"
                raise ValueError(
                    f"{type(self.vector_env).__name__}.{where} returned {got} as its {name}, "
                    f"where {self.observation_space} asks for arrays of shape {expected}"
                )

    def _unbatch(self, infos: dict[str, Any], out: list[dict[str, Any]] | None = None) -> list[dict[str, Any]]:
        """
        Gymnasium's dict of batched infos (``_key`` masks say which copies have a key) as one dict per copy.

        :param infos: the batched infos.
        :param out: the per-copy dicts to add the keys to (default: new empty ones).
        """
        if out is None:
            out = [{} for _ in range(self.num_envs)]
        for key, value in infos.items():
            if key.startswith("_") or key in ("final_obs", "final_info"):
                continue
            mask = infos.get(f"_{key}")
            if isinstance(value, dict):
                for i, sub in enumerate(self._unbatch(value)):
                    if mask is None or mask[i]:
                        out[i][key] = sub
                continue
            for i in range(self.num_envs) if mask is None else np.flatnonzero(mask):
                out[i][key] = value[i]
        return out

    def close(self) -> None:
        self.vector_env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The batched environment's attribute, once per copy asked for (its copies have no objects of their own).

        :param attr_name: the attribute.
        :param indices: the copies asked for.
        """
        return [getattr(self.vector_env, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.vector_env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        result = getattr(self.vector_env, method_name)(*method_args, **method_kwargs)
        return [result] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """A batched environment's copies are not gymnasium environments: none is wrapped.

        :param wrapper_class: a gymnasium wrapper.
        :param indices: the copies asked for.
        """
        return [False] * len(self._get_indices(indices))

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs


class BatchedVecMonitor(VecMonitor):
    """
    SB3's ``VecMonitor`` (the same episode statistics, ``info["episode"]`` and monitor file),
    its step's loop over the copies whose episode ended rather than over every copy: with a
    hundred batched copies, of which one ends now and then, that loop was a tenth of the
    environments' step.

    :param venv: the environments.
    :param filename: ``VecMonitor``'s monitor file.
    :param info_keywords: ``VecMonitor``'s extra keys of ``info`` to record.
    """

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        self.episode_returns += rewards
        self.episode_lengths += 1
        new_infos = list(infos)
        for i in np.flatnonzero(dones).tolist():
            info = infos[i].copy()
            elapsed = round(time.time() - self.t_start, 6)
            episode_info = {"r": self.episode_returns[i], "l": self.episode_lengths[i], "t": elapsed}
            for key in self.info_keywords:
                episode_info[key] = info[key]
            info["episode"] = episode_info
            self.episode_count += 1
            self.episode_returns[i] = 0
            self.episode_lengths[i] = 0
            if self.results_writer:
                self.results_writer.write_row(episode_info)
            new_infos[i] = info
        return obs, rewards, dones, new_infos


def vec_high_level(venv: VecEnv) -> tuple[spaces.Space, Callable[[np.ndarray], Any], str] | None:
    """
    The lazy ``y`` of a ``VecEnv``'s environments (see :class:`~sb3_bonn.common.acquisition.ObservationSplit`):
    their high-level observation space, a function that supplies it for some copies (``rows``)
    and the method's name; ``None`` for eager environments. A batched environment behind
    :class:`GymnasiumVecEnv` is asked once for all the rows (``high_level_observation(rows)``);
    the environments of another ``VecEnv`` one by one (``env_method``).

    :param venv: the environments.
    :raises TypeError: for environments that declare the space but have no method.
    """
    base = venv
    while isinstance(base, VecEnvWrapper):
        base = base.venv
    if isinstance(base, GymnasiumVecEnv):
        vector = base.vector_env
        space = getattr(vector, "single_high_level_observation_space", None)
        name = f"{type(vector).__name__}.high_level_observation(rows)"
        if space is None:
            return None
        method = getattr(vector, "high_level_observation", None)
        if not callable(method):
            raise TypeError(
                f"{type(vector).__name__} declares single_high_level_observation_space but has no "
                "high_level_observation(rows) method"
            )
        return space, method, name
    if not venv.has_attr("high_level_observation_space"):
        return None
    space = venv.get_attr("high_level_observation_space", indices=[0])[0]
    if space is None:
        return None
    spec = venv.get_attr("spec", indices=[0])[0]
    name = f"{'the environment' if spec is None else spec.id}'s high_level_observation()"
    if not venv.has_attr("high_level_observation"):
        raise TypeError("the environments declare high_level_observation_space but have no high_level_observation() method")

    def fetch(rows: np.ndarray) -> Any:
        values = venv.env_method("high_level_observation", indices=rows.tolist())
        if not all(isinstance(v, dict) and v.keys() == values[0].keys() for v in values):
            return values[0]  # not a dict of the same keys from each: the check names what came
        return {key: np.stack([v[key] for v in values]) for key in values[0]}

    return space, fetch, name


class AcquisitionVecEnv(VecEnvWrapper):
    """
    :class:`~sb3_bonn.AcquisitionWrapper` for a whole ``VecEnv``, in one call per step (Section 4
    of the paper): observations ``{"x", "y"}`` cut as the wrapper cuts them, ``x`` ending with the
    previous action (zeros at an episode's start), the joint action ``(sigma, a)`` in
    ``MultiDiscrete([2, n])`` or, for a ``Box`` action space, the ``Box`` of
    :class:`~sb3_bonn.common.acquisition.JointAction`, the reward ``r - acquisition_cost * sigma`` and
    ``info["task_reward"]``, ``info["acquired"]``. The environments' own ``Monitor`` or a
    ``VecMonitor`` under it records the task's reward.

    Environments that supply ``y`` lazily (:func:`vec_high_level`) are asked for it only for the
    copies that acquire, when the policy calls ``obs.acquire(sigma)`` on the
    :class:`~sb3_bonn.common.acquisition.LazyObservation` handed out; nothing may stand between
    this wrapper and the policy that rebuilds the observation (it must be the outermost ``VecEnv``).

    :param venv: the environments, with a ``Discrete`` or a bounded one-axis ``Box`` action space.
    :param acquisition_cost: lambda, the price of one acquisition.
    :param low_level: what goes to ``x``; ``None`` is the blind setting.
    :param max_acquisitions: a hard budget of acquisitions per episode, as the wrapper's.
    :param exclude: keys of a ``Dict`` observation that neither part takes, as the wrapper's (a
        key that SB3's ``VecEnv`` cannot hold, such as text, must be left out by the wrapper on
        each environment instead).
    """

    def __init__(
        self,
        venv: VecEnv,
        acquisition_cost: float,
        low_level: LowLevel = None,
        max_acquisitions: int | None = None,
        exclude: Sequence[str] | None = None,
    ) -> None:
        self.joint = JointAction(venv.action_space, "AcquisitionVecEnv")
        self.acquisition_cost = check_cost(acquisition_cost)
        self.low_level = as_low_level(low_level)
        lazy = vec_high_level(venv)
        self.split = ObservationSplit(
            venv.observation_space, self.low_level, self.joint, max_acquisitions, exclude=exclude,
            high_level_space=None if lazy is None else lazy[0],
        )  # fmt: skip
        self.exclude = None if exclude is None else list(exclude)
        self._supply = None if lazy is None else HighLevelSupply(self.split, *lazy[1:], venv.num_envs, batched=True)
        self.max_acquisitions = self.split.max_acquisitions
        super().__init__(venv, self.split.observation_space, self.joint.space)
        self._prev_action = self.joint.blank(self.num_envs)
        self._taken = self.joint.blank(self.num_envs)  # the previous-action part of x after this step
        self._sigma = np.zeros(self.num_envs, dtype=np.int64)
        self._used = np.zeros(self.num_envs, dtype=np.int64)
        # The last step's task rewards (also each info's "task_reward"), for the collection to read at once.
        self.task_rewards = np.zeros(self.num_envs, dtype=np.float64)

    def reset(self) -> VecEnvObs:
        obs = self.venv.reset()
        self.reset_infos = self.venv.reset_infos
        self._prev_action[:] = 0.0
        self._used[:] = 0
        return self._observation(obs)

    def _observation(self, obs: VecEnvObs) -> VecEnvObs:
        """The split of the environments' observations, which can buy ``y`` if they supply it lazily."""
        parts = self.split(obs, self._prev_action, self._used)
        return parts if self._supply is None else self._supply.observation(obs, parts)

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        if actions.shape[:1] != (self.num_envs,):
            raise ValueError(f"the actions must be one (sigma, a) per environment, {self.num_envs}; got shape {actions.shape}")
        sigma, env_actions, self._taken = self.joint.split(actions)
        self.split.check_acquisitions(sigma, self._used)
        if self._supply is not None:
            self._supply.check_step(sigma)
        self._sigma = sigma
        self._used = self._used + self._sigma
        self.venv.step_async(env_actions)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        self.reset_infos = self.venv.reset_infos
        taken = self._taken
        ended = [i for i in np.flatnonzero(dones) if infos[i].get("terminal_observation") is not None]
        if ended:
            # The last observation of an episode followed this step's action, as the wrapper's would;
            # the episodes that ended are split in one call.
            last = [infos[i]["terminal_observation"] for i in ended]
            stacked = {k: np.stack([o[k] for o in last]) for k in last[0]} if isinstance(last[0], dict) else np.stack(last)
            split = self.split(stacked, taken[ended], self._used[ended])
            for row, i in enumerate(ended):
                infos[i]["terminal_observation"] = {k: v[row] for k, v in split.items()}
        for info, reward, sigma in zip(infos, rewards.tolist(), self._sigma.tolist(), strict=True):
            info["task_reward"] = reward
            info["acquired"] = sigma
        self.task_rewards = np.asarray(rewards, dtype=np.float64)
        # taken and _used are this step's own arrays (JointAction.split's, step_async's sum).
        if dones.any():
            taken[dones] = 0.0
            self._used[dones] = 0
        self._prev_action = taken
        budgeted = (self.task_rewards - self.acquisition_cost * self._sigma).astype(np.float32)
        return self._observation(obs), budgeted, dones, infos


class EnvMaker:
    """
    An environment id with the paper's epsilon action noise (Section 5.2): through the
    environment's own ``epsilon`` keyword where it has one (the rooms, the maze), otherwise
    through :class:`~sb3_bonn.ActionNoiseWrapper` (CartPole, LunarLander). Called, it makes one
    environment; :meth:`batched` makes the batched version where one exists.

    :param env_id: a registered id, or ``module:id`` as ``gymnasium.make`` takes it: the module is
        imported first, so that an environment it registers can be trained from the command line.
    :param epsilon: the probability that an action is replaced by a random one.
    :param env_kwargs: further keywords of the environment (``{"lazy": True}`` for the lazy maze).
    :raises gymnasium.error.Error: for an id that is not registered.
    """

    def __init__(self, env_id: str, epsilon: float = 0.0, env_kwargs: dict[str, Any] | None = None) -> None:
        module, _, name = env_id.rpartition(":")
        if module:
            importlib.import_module(module)
        spec = gym.spec(name)  # an unknown id fails here, before any work
        self.env_id = env_id
        self.epsilon = check_epsilon(epsilon)
        self.env_kwargs = dict(env_kwargs or {})
        creator = load_env_creator(spec.entry_point) if isinstance(spec.entry_point, str) else spec.entry_point
        self.own_noise = "epsilon" in inspect.signature(creator).parameters

    def __call__(self) -> gym.Env:
        if self.epsilon == 0.0:
            return gym.make(self.env_id, **self.env_kwargs)
        if self.own_noise:
            return gym.make(self.env_id, epsilon=self.epsilon, **self.env_kwargs)
        return ActionNoiseWrapper(gym.make(self.env_id, **self.env_kwargs), self.epsilon)

    def batched(self, num_envs: int) -> VectorEnv | None:
        """
        ``num_envs`` copies as one batched environment (``sb3_bonn_envs.make_batched``), or
        ``None`` where the environment has none (LunarLander: its Box2D physics steps one world
        at a time).

        :param num_envs: copies.
        """
        return make_batched(self.env_id, num_envs, epsilon=self.epsilon, **self.env_kwargs)

    def __repr__(self) -> str:
        kwargs = f", env_kwargs={self.env_kwargs}" if self.env_kwargs else ""
        return f"EnvMaker({self.env_id!r}, epsilon={self.epsilon}{kwargs})"


EnvSource = GymEnv | str | EnvMaker | Callable[[], gym.Env]


class _StepInfos(list):  # type: ignore[type-arg]
    """
    A ``DummyVecEnv``'s per-step info dicts, whose deep copy is a copy of each dict.

    ``DummyVecEnv.step_wait`` returns ``deepcopy(self.buf_infos)``: on these small environments
    that deep copy took a third of the training time. Each step puts a new dict from the
    environment in the list, so copying the dicts keeps what the deep copy is for (the caller's
    infos are not changed by later steps) unless an environment mutates the values it returned.
    """

    def __deepcopy__(self, memo: dict[int, Any]) -> list[dict[str, Any]]:
        return [dict(info) for info in self]


def check_held(space: spaces.Space) -> None:
    """
    Refuse an observation space that SB3's ``VecEnv`` buffers cannot hold: a key without a
    fixed shape (text, graphs, sequences), named with the way to leave it out.

    :param space: an environment's observation space.
    :raises TypeError: naming the first such key.
    """
    for key, sub in space.spaces.items() if isinstance(space, spaces.Dict) else [("", space)]:
        if sub.shape is None:
            name = f"the observation's key {key!r}" if key else "the observation"
            how = f"AcquisitionWrapper(env, cost, exclude=[{key!r}])" if key else "a wrapper that makes it an array"
            raise TypeError(
                f"SB3's VecEnvs cannot hold {name}, a {type(sub).__name__}: leave it out on each environment with "
                f"{how} (for example make_vec_env(..., wrapper_class=AcquisitionWrapper, wrapper_kwargs=...))"
            )


class _Held(gym.Wrapper[Any, Any, Any, Any]):
    """A paused copy of :class:`EpisodeVecEnv`: its steps change nothing and return the observation it was paused at."""

    def __init__(self, env: gym.Env, obs: Any) -> None:
        super().__init__(env)
        self.held_obs = obs

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        return self.held_obs, 0.0, False, False, {}


class EpisodeVecEnv(DummyVecEnv):
    """
    SB3's ``DummyVecEnv`` for a collection of whole episodes: each step's infos are copies of the
    dicts (:class:`_StepInfos`), integer actions reach the environments as Python ints (a
    ``Discrete`` space checks those at a fraction of a numpy scalar's cost), and copies can be
    paused until the next reset (:meth:`pause`).

    :param env_fns: functions that make the environments.
    :raises TypeError: for an observation that a ``VecEnv`` cannot hold (:func:`check_held`).
    """

    def __init__(self, env_fns: list[Callable[[], gym.Env]]) -> None:
        try:
            super().__init__(env_fns)
        except TypeError:
            # SB3's buffers fail on a space without a shape; the environments are made by then.
            if getattr(self, "envs", None):
                check_held(self.envs[0].observation_space)
            raise
        self.buf_infos = _StepInfos(self.buf_infos)

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        self.actions = actions.tolist() if actions.ndim == 1 and actions.dtype.kind in "iu" else actions

    def pause(self, indices: Sequence[int]) -> int:
        """
        Stop stepping these copies until the next :meth:`reset`: a collection that needs no more
        episodes from a copy does not pay for its steps. A paused copy's step returns the
        observation it was paused at, a reward of 0, no end and no info, without calling the
        environment.

        :param indices: the copies.
        :return: the copies still stepped.
        """
        for i in indices:
            if not isinstance(self.envs[i], _Held):
                obs = {k: self.buf_obs[k][i].copy() for k in self.keys}
                self.envs[i] = _Held(self.envs[i], obs[None] if self.keys == [None] else obs)
        return sum(not isinstance(env, _Held) for env in self.envs)

    def resume(self) -> None:
        """Step every copy again (a paused copy goes on from the observation it was paused at)."""
        self.envs = [env.env if isinstance(env, _Held) else env for env in self.envs]

    def reset(self) -> VecEnvObs:
        self.resume()
        return super().reset()


def pausable(env: VecEnv) -> EpisodeVecEnv | None:
    """
    The :class:`EpisodeVecEnv` whose copies a collection may pause: ``env`` itself, or the one
    right under an :class:`AcquisitionVecEnv`. ``None`` for any other stack, whose wrappers
    (observation normalisers, frame stacks) would read a paused copy's held observations as new.

    :param env: the training environment.
    """
    inner = env.venv if isinstance(env, AcquisitionVecEnv) else env
    return inner if isinstance(inner, EpisodeVecEnv) else None


def env_copies(env: EnvSource, n_envs: int) -> int:
    """
    How many environments :func:`vectorize` makes of ``env``.

    :param env: the environment source.
    :param n_envs: copies of an id or of a function.
    """
    return env.num_envs if isinstance(env, VecEnv) else 1 if isinstance(env, gym.Env) else n_envs


def vectorize(
    env: EnvSource,
    n_envs: int = 1,
    seed: int | None = None,
    verbose: int = 0,
    batched: bool = True,
) -> VecEnv:
    """
    An id, an :class:`~sb3_bonn.common.vec_env.EnvMaker` or a function making an environment
    (``n_envs`` copies), a plain environment (one), or a ``VecEnv`` (as it is), as a monitored
    ``VecEnv``.

    An id or an ``EnvMaker`` whose environment has a batched form (``sb3_bonn_envs.make_batched``:
    CartPole, the rooms, the maze) becomes that batched environment behind
    :class:`~sb3_bonn.common.vec_env.GymnasiumVecEnv` and :class:`BatchedVecMonitor` (SB3's ``VecMonitor``), its copies seeded
    ``seed, seed + 1, ...`` as ``make_vec_env`` seeds its copies, so that copy ``i`` lives the
    episodes the ``DummyVecEnv`` of single environments would. Otherwise the ``Monitor`` sits on
    each copy, as ``make_vec_env`` puts it. Either way SB3's episode statistics
    (``rollout/ep_rew_mean``, ``evaluate_policy``, ``EvalCallback``) are the task's reward, not
    BONN's budgeted one, which is added above them.

    :param env: the environment source.
    :param n_envs: copies of an id or of a function.
    :param seed: the environments' seed (a ``VecEnv`` is seeded too).
    :param verbose: SB3's verbosity, for the wrapping of a plain environment.
    :param batched: use the batched form where there is one (``False``: one environment object per copy).
    """
    maker = EnvMaker(env) if isinstance(env, str) else env if isinstance(env, EnvMaker) else None
    vector = maker.batched(n_envs) if maker is not None and batched else None
    if vector is not None:
        vec_env: VecEnv = BatchedVecMonitor(GymnasiumVecEnv(vector))
    elif isinstance(env, str) or (callable(env) and not isinstance(env, (gym.Env, VecEnv))):
        # make_vec_env asks an id for rgb_array rendering by default; training never renders, and
        # an unrendered LunarLander keeps every engine particle alive, slowing its physics ~10x.
        env_kwargs = {"render_mode": None} if isinstance(env, str) else None
        return make_vec_env(env, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs, vec_env_cls=EpisodeVecEnv)
    elif isinstance(env, VecEnv):
        vec_env = env
    else:
        check_held(env.observation_space)
        vec_env = BaseAlgorithm._wrap_env(env if is_wrapped(env, Monitor) else Monitor(env), verbose)
    if seed is not None:
        vec_env.seed(seed)
    return vec_env

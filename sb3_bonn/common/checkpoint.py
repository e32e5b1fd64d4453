"""
Checkpoints of a training run between two updates, from which the run goes on exactly as if it
had never stopped.

An :class:`~sb3_bonn.common.episodic.EpisodicPolicyGradient` resets every environment at the start
of each collection (whole episodes, Section 3.2), so between two updates nothing of an episode is
in flight: the model (parameters, optimizer, step counter, baseline), the global random states
(torch, numpy, ``random``) and the random generators of the environments and of their spaces are
the whole state of the run. :class:`UpdateCheckpoint` saves them, and :func:`resume` puts them
back, so that a long sweep stopped mid-run loses at most the time since the last checkpoint.
"""

from __future__ import annotations

import io
import pickle
import random
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium.vector import VectorEnv
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper

from sb3_bonn.common.episodic import EpisodicPolicyGradient
from sb3_bonn.common.output import write_bytes
from sb3_bonn.common.vec_env import GymnasiumVecEnv

Slot = tuple[Any, str | int]  # (an object and an attribute name) or (a list and an index)


def _get(slot: Slot) -> Any:
    owner, key = slot
    return owner[key] if isinstance(owner, list) else getattr(owner, key)


def _set(slot: Slot, value: Any) -> None:
    owner, key = slot
    if isinstance(owner, list):
        owner[key] = value
    else:
        setattr(owner, key, value)


def _generator_slots(obj: Any, path: str, slots: dict[str, Slot]) -> None:
    """Every ``np.random.Generator`` slot of an environment's wrappers, the environment and their
    spaces, and of a batched environment (a list of generators, one per copy)."""
    if isinstance(obj, gym.Space):
        slots[f"{path}._np_random"] = (obj, "_np_random")
        subspaces = getattr(obj, "spaces", None)
        items = subspaces.items() if isinstance(subspaces, dict) else enumerate(subspaces or ())
        for name, space in items:
            _generator_slots(space, f"{path}[{name}]", slots)
        return
    for name, value in vars(obj).items():
        if name == "_np_random" or isinstance(value, np.random.Generator):
            slots[f"{path}.{name}"] = (obj, name)
        elif (
            isinstance(value, list)
            and any(isinstance(v, np.random.Generator) for v in value)
            and all(v is None or isinstance(v, np.random.Generator) for v in value)
        ):
            slots.update({f"{path}.{name}[{i}]": (value, i) for i in range(len(value))})
        elif isinstance(value, (gym.Env, gym.Space, VectorEnv)):
            _generator_slots(value, f"{path}.{name}", slots)


def env_generators(venv: VecEnv) -> dict[str, Slot]:
    """
    Where the random generators of the training environments live, by a path that names the
    same slot in another ``VecEnv`` built the same way: a ``DummyVecEnv``'s environments, or the
    batched environment of a :class:`~sb3_bonn.common.vec_env.GymnasiumVecEnv`, under any
    ``VecEnvWrapper``.

    :param venv: the training environments.
    :raises TypeError: for a ``VecEnv`` whose environments live in other processes.
    """
    while isinstance(venv, VecEnvWrapper):
        venv = venv.venv
    slots: dict[str, Slot] = {}
    if isinstance(venv, GymnasiumVecEnv):
        _generator_slots(venv.vector_env, "vector_env", slots)
        return slots
    if not isinstance(venv, DummyVecEnv):
        raise TypeError(
            f"only a DummyVecEnv's or a batched environment's generators can be checkpointed, not a {type(venv).__name__}'s"
        )
    for i, env in enumerate(venv.envs):
        _generator_slots(env, f"envs[{i}]", slots)
    return slots


def random_states(model: BaseAlgorithm) -> dict[str, Any]:
    """
    The random states of a run: torch's, numpy's, ``random``'s and every generator of the
    training environments (``None`` where a space has not drawn yet).

    :param model: the model being trained.
    """
    assert model.env is not None
    generators = {
        path: _get(slot).bit_generator.state if _get(slot) is not None else None
        for path, slot in env_generators(model.env).items()
    }
    return {"torch": th.get_rng_state(), "numpy": np.random.get_state(), "random": random.getstate(), "envs": generators}


def set_random_states(model: BaseAlgorithm, states: dict[str, Any]) -> None:
    """
    Put back the states of :func:`random_states` into a model built the same way.

    :param model: the model, with its training environments.
    :param states: what :func:`random_states` returned.
    :raises ValueError: if the environments do not have the same generators.
    """
    assert model.env is not None
    slots = env_generators(model.env)
    if set(slots) != set(states["envs"]):
        raise ValueError(f"the environments' generators {sorted(slots)} are not the checkpoint's {sorted(states['envs'])}")
    th.set_rng_state(states["torch"])
    np.random.set_state(states["numpy"])
    random.setstate(states["random"])
    for path, state in states["envs"].items():
        if state is None:
            _set(slots[path], None)
        else:
            generator = np.random.Generator(getattr(np.random, state["bit_generator"])())
            generator.bit_generator.state = state
            _set(slots[path], generator)


def save_checkpoint(model: BaseAlgorithm, path: Path, elapsed: float) -> None:
    """
    Write the run's whole state to ``path``, atomically: a stop while writing leaves the last
    checkpoint whole.

    :param model: the model, between two updates.
    :param path: the checkpoint file.
    :param elapsed: the run's training wall time so far (earlier parts included).
    """
    buffer = io.BytesIO()
    model.save(buffer)
    payload = {"model": buffer.getvalue(), "random": random_states(model), "elapsed": elapsed}
    write_bytes(path, pickle.dumps(payload))


def resume(model: BaseAlgorithm, path: Path) -> tuple[BaseAlgorithm, float]:
    """
    The model of a checkpoint, on the environments of ``model`` (built the same way, unused), and
    the run's wall time so far. Its random states are put back when training starts
    (:class:`UpdateCheckpoint`): SB3's ``load`` and the set-up of ``learn`` seed and reset the
    environments first, and that must not count.

    :param model: a freshly built model of the same run: its environments and class are reused.
    :param path: the checkpoint file.
    """
    with path.open("rb") as f:
        payload = pickle.load(f)
    resumed = type(model).load(io.BytesIO(payload["model"]), env=model.env, device=model.device)
    resumed._resume_random_states = payload["random"]  # type: ignore[attr-defined]
    return resumed, payload["elapsed"]


class UpdateCheckpoint(BaseCallback):
    """
    Save the run (:func:`save_checkpoint`) at the start of a collection, after the previous
    update, once ``every`` seconds have passed since the last save; and, on a resumed model, put
    its random states back when training starts.

    :param path: the checkpoint file.
    :param every: seconds of wall time between two checkpoints.
    :param elapsed: the run's training wall time before this ``learn`` (a resumed run's).
    """

    def __init__(self, path: str | Path, every: float = 600.0, elapsed: float = 0.0) -> None:
        super().__init__()
        if every <= 0:
            raise ValueError(f"every must be > 0 seconds, got {every}")
        self.path, self.every, self.elapsed = Path(path), every, elapsed
        self.start = self.last = time.perf_counter()

    def _on_training_start(self) -> None:
        # Only a collection that starts from reset environments can be taken up at its start.
        if not isinstance(self.model, EpisodicPolicyGradient):
            raise TypeError(f"a {type(self.model).__name__} keeps episodes across updates: it cannot be checkpointed")
        states = self.model.__dict__.pop("_resume_random_states", None)
        if states is not None:
            set_random_states(self.model, states)
        self.start = self.last = time.perf_counter()

    def _on_rollout_start(self) -> None:
        now = time.perf_counter()
        if now - self.last >= self.every:
            save_checkpoint(self.model, self.path, self.elapsed + now - self.start)
            self.last = time.perf_counter()

    def _on_step(self) -> bool:
        return True


def learn_resumable(
    model: EpisodicPolicyGradient,
    total_timesteps: int,
    path: str | Path,
    every: float = 600.0,
    callback: BaseCallback | None = None,
    tb_log_name: str = "",
) -> tuple[EpisodicPolicyGradient, float]:
    """
    Train ``model`` until ``total_timesteps`` steps in all, saving the run to ``path`` every
    ``every`` seconds (:class:`UpdateCheckpoint`); if ``path`` holds a checkpoint, the run goes on
    from it (:func:`resume`) and ends as the unbroken run would have.

    :param model: a freshly built model of the run.
    :param total_timesteps: the run's training steps, from its start.
    :param path: the checkpoint file.
    :param every: seconds of wall time between two checkpoints.
    :param callback: a further callback of ``learn``.
    :param tb_log_name: the TensorBoard run's name (a resumed run goes on in the same folder).
    :return: the trained model and the training wall time of the run's earlier parts.
    """
    path = Path(path)
    before = 0.0
    if path.exists():
        resumed, before = resume(model, path)
        assert isinstance(resumed, EpisodicPolicyGradient)
        model = resumed
    checkpoint = UpdateCheckpoint(path, every, before)
    model.learn(
        total_timesteps - model.num_timesteps,
        callback=CallbackList([checkpoint, callback]) if callback is not None else checkpoint,
        tb_log_name=tb_log_name,
        reset_num_timesteps=model.num_timesteps == 0,
    )
    return model, before

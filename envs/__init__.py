"""The paper's environments, installed as ``sb3_bonn_envs`` and registered with gymnasium on import.

Each has a single form (a ``gymnasium.Env``) and a batched one (a ``gymnasium.vector.VectorEnv``
of numpy arrays that equals its single copies step for step, :mod:`sb3_bonn_envs.vector`), in
one module. The batched form of a registered id is its ``vector_entry_point``
(``gym.make_vec("Rooms3x3-v0", num_envs=64, vectorization_mode="vector_entry_point")``);
:data:`BATCHED` and :func:`make_batched` cover gymnasium's CartPole-v0 and CartPole-v1 too.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import register, registry
from gymnasium.vector import VectorEnv

from sb3_bonn_envs.cartpole import CartPoleVectorEnv
from sb3_bonn_envs.limits import full_knowledge_return, maze_request_limit, room_tour_return
from sb3_bonn_envs.maze import OracleMazeEnv, OracleMazeVectorEnv
from sb3_bonn_envs.noise import noisy_action, noisy_actions
from sb3_bonn_envs.rooms import HORIZON, RoomsEnv, RoomsVectorEnv, rooms_per_side
from sb3_bonn_envs.vector import BatchedEnv

# id, entry point, vector entry point, default kwargs, time limit (None: the environment keeps its own).
CONFIGURATIONS = [
    ("Rooms-v0", "sb3_bonn_envs.rooms:RoomsEnv", "sb3_bonn_envs.rooms:RoomsVectorEnv", {}, HORIZON),
    ("Rooms2x2-v0", "sb3_bonn_envs.rooms:RoomsEnv", "sb3_bonn_envs.rooms:RoomsVectorEnv", {"k": 2}, HORIZON),
    ("Rooms3x3-v0", "sb3_bonn_envs.rooms:RoomsEnv", "sb3_bonn_envs.rooms:RoomsVectorEnv", {"k": 3}, HORIZON),
    ("OracleMaze-v0", "sb3_bonn_envs.maze:OracleMazeEnv", "sb3_bonn_envs.maze:OracleMazeVectorEnv", {}, None),
]

for env_id, entry_point, vector_entry_point, kwargs, max_episode_steps in CONFIGURATIONS:
    if env_id not in registry:
        register(
            id=env_id,
            entry_point=entry_point,
            vector_entry_point=vector_entry_point,
            kwargs=kwargs,
            max_episode_steps=max_episode_steps,
        )

# The batched form of each id that has one, called as a vector entry point is (num_envs, the
# id's kwargs and its max_episode_steps). CartPole's is ours, not gymnasium's vector entry point:
# gymnasium's shares one generator over the copies and resets on the next step.
BATCHED: dict[str, Callable[..., VectorEnv]] = {
    "CartPole-v0": CartPoleVectorEnv,
    "CartPole-v1": CartPoleVectorEnv,
    **{env_id: gym.envs.registration.load_env_creator(vector) for env_id, _, vector, _, _ in CONFIGURATIONS},
}


def make_batched(env_id: str, num_envs: int, **kwargs: Any) -> VectorEnv | None:
    """
    The batched form of a registered environment, as ``gym.make_vec(env_id, num_envs,
    vectorization_mode="vector_entry_point", **kwargs)`` builds one (the id's kwargs updated
    by ``kwargs``, its time limit unless ``max_episode_steps`` is given), or ``None`` for an id
    without one (LunarLander-v3: its Box2D physics are not batched).

    :param env_id: a registered id.
    :param num_envs: the number of copies.
    :param kwargs: the environment's keywords (``epsilon``, ``k``, ``max_episode_steps``, ...).
    """
    if env_id not in BATCHED:
        return None
    spec = copy.deepcopy(gym.spec(env_id))
    kwargs = {**spec.kwargs, **kwargs}
    if spec.max_episode_steps is not None:
        kwargs.setdefault("max_episode_steps", spec.max_episode_steps)
    env = BATCHED[env_id](num_envs=num_envs, **kwargs)
    spec.kwargs = {**kwargs, "num_envs": num_envs}
    env.unwrapped.spec = spec
    return env


__all__ = [
    "BATCHED",
    "CONFIGURATIONS",
    "BatchedEnv",
    "CartPoleVectorEnv",
    "OracleMazeEnv",
    "OracleMazeVectorEnv",
    "RoomsEnv",
    "RoomsVectorEnv",
    "full_knowledge_return",
    "make_batched",
    "maze_request_limit",
    "noisy_action",
    "noisy_actions",
    "room_tour_return",
    "rooms_per_side",
]

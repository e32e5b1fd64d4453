"""The paper's environments, installed as ``sb3_bonn_envs`` and registered with gymnasium on import."""

from gymnasium.envs.registration import register, registry

from sb3_bonn_envs.limits import full_knowledge_return, maze_request_limit, room_tour_return
from sb3_bonn_envs.maze import OracleMazeEnv
from sb3_bonn_envs.noise import noisy_action
from sb3_bonn_envs.rooms import HORIZON, RoomsEnv, rooms_per_side

# id, entry point, default kwargs, time limit (None: the environment keeps its own).
CONFIGURATIONS = [
    ("Rooms-v0", "sb3_bonn_envs.rooms:RoomsEnv", {}, HORIZON),
    ("Rooms2x2-v0", "sb3_bonn_envs.rooms:RoomsEnv", {"k": 2}, HORIZON),
    ("Rooms3x3-v0", "sb3_bonn_envs.rooms:RoomsEnv", {"k": 3}, HORIZON),
    ("OracleMaze-v0", "sb3_bonn_envs.maze:OracleMazeEnv", {}, None),
]

for env_id, entry_point, kwargs, max_episode_steps in CONFIGURATIONS:
    if env_id not in registry:
        register(id=env_id, entry_point=entry_point, kwargs=kwargs, max_episode_steps=max_episode_steps)

__all__ = [
    "CONFIGURATIONS",
    "OracleMazeEnv",
    "RoomsEnv",
    "full_knowledge_return",
    "maze_request_limit",
    "noisy_action",
    "room_tour_return",
    "rooms_per_side",
]

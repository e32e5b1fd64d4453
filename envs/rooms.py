"""The k x k rooms of the paper (Section 5.2)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_bonn_envs.noise import check_epsilon, noisy_action
from sb3_bonn_envs.rendering import text_to_rgb

ROOM = 5  # cells per side of a room
DOOR = ROOM // 2  # doors sit at the midpoint of a wall
MOVES = np.array([(-1, 0), (1, 0), (0, -1), (0, 1)])  # up, down, left, right
GOAL_REWARD = 20.0
STEP_REWARD = -1.0


class RoomsEnv(gym.Env[dict[str, np.ndarray], np.int64]):
    """
    ## Description
    ``k x k`` rooms of ``5 x 5`` cells with a door at the midpoint of every internal wall
    (Section 5.2 of the paper; the geometry of the authors' code). The agent starts in the
    upper-left cell of the upper-left room; the goal is drawn uniformly over every other cell
    of every room at each episode, so each episode is a new task. The agent sees only the room
    it is in, never which room that is.

    ## Action Space
    ``Discrete(4)``: up, down, left, right. Moving into a wall leaves the agent in place; moving
    through a door puts it on the facing edge cell of the next room. With probability
    ``epsilon`` the chosen action is replaced by a uniformly random one
    (``info["action_replaced"]``).

    ## Observation Space
    ``Dict``: ``"position"``, ``MultiBinary(25)``, the one-hot of the agent's cell in its room;
    ``"doors"``, ``MultiBinary(4)``, which walls of the room (up, down, left, right) have a
    door; ``"goal"``, ``MultiBinary(25)``, the one-hot of the goal's cell, all zeros unless the
    goal is in the agent's room. ``info`` carries the global ``cell``, the ``room`` and the
    ``goal`` cell, for plots only.

    ## Rewards
    -1 per step, and +20 instead on the step that reaches the goal.

    ## Termination
    Terminated on reaching the goal; truncated after 300 steps (the registered time limit).

    ## Registered Configurations
    ``Rooms-v0`` (kwargs ``k``, default 3, and ``epsilon``, default 0), ``Rooms2x2-v0``
    (``k=2``), ``Rooms3x3-v0`` (``k=3``). The paper's two settings are the blind one
    (``AcquisitionWrapper(env, cost)``) and x = position
    (``AcquisitionWrapper(env, cost, low_level=["position"])``).

    :param k: rooms per side (>= 1).
    :param epsilon: probability that an action is replaced by a random one.
    :param render_mode: ``"rgb_array"`` or ``"ansi"``.
    """

    metadata = {"render_modes": ["rgb_array", "ansi"], "render_fps": 8}

    def __init__(self, k: int = 3, epsilon: float = 0.0, render_mode: str | None = None) -> None:
        if int(k) != k or k < 1:
            raise ValueError(f"k is the number of rooms per side and must be an integer >= 1, got {k}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.k = int(k)
        self.epsilon = check_epsilon(epsilon)
        self.render_mode = render_mode
        self.size = self.k * ROOM
        self.action_space = spaces.Discrete(4)
        self.observation_space = spaces.Dict(
            {
                "position": spaces.MultiBinary(ROOM * ROOM),
                "doors": spaces.MultiBinary(4),
                "goal": spaces.MultiBinary(ROOM * ROOM),
            }
        )
        self.cell = np.zeros(2, dtype=np.int64)
        self.goal = np.zeros(2, dtype=np.int64)

    # ---------------------------------------------------------------- geometry (also used by the limits)
    def doors_of(self, room: tuple[int, int]) -> np.ndarray:
        """Which walls of ``room`` (up, down, left, right) have a door."""
        i, j = room
        return np.array([i > 0, i < self.k - 1, j > 0, j < self.k - 1], dtype=np.int8)

    def move(self, cell: np.ndarray, action: int) -> np.ndarray:
        """The cell reached from ``cell`` (global coordinates) by ``action``, walls and doors applied."""
        target = cell + MOVES[action]
        if not (0 <= target[0] < self.size and 0 <= target[1] < self.size):
            return cell
        if tuple(target // ROOM) != tuple(cell // ROOM):
            # Leaving the room: only through the door, at the midpoint of the wall.
            local = cell % ROOM
            through_door = local[1] == DOOR if MOVES[action][0] != 0 else local[0] == DOOR
            if not through_door:
                return cell
        return target

    def _obs(self) -> dict[str, np.ndarray]:
        room = self.cell // ROOM
        position = np.zeros(ROOM * ROOM, dtype=np.int8)
        r, c = self.cell % ROOM
        position[r * ROOM + c] = 1
        goal = np.zeros(ROOM * ROOM, dtype=np.int8)
        if tuple(self.goal // ROOM) == tuple(room):
            gr, gc = self.goal % ROOM
            goal[gr * ROOM + gc] = 1
        return {"position": position, "doors": self.doors_of((int(room[0]), int(room[1]))), "goal": goal}

    def _info(self, replaced: bool = False) -> dict[str, Any]:
        return {
            "cell": tuple(int(v) for v in self.cell),
            "room": tuple(int(v) for v in self.cell // ROOM),
            "goal": tuple(int(v) for v in self.goal),
            "action_replaced": replaced,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        self.cell = np.zeros(2, dtype=np.int64)
        index = int(self.np_random.integers(1, self.size * self.size))  # any cell but the start
        self.goal = np.array(divmod(index, self.size), dtype=np.int64)
        return self._obs(), self._info()

    def step(self, action: np.int64 | int) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r} for {self.action_space}")
        carried_out, replaced = noisy_action(self.np_random, int(action), 4, self.epsilon)
        self.cell = self.move(self.cell, carried_out)
        reached = bool(np.array_equal(self.cell, self.goal))
        return self._obs(), GOAL_REWARD if reached else STEP_REWARD, reached, False, self._info(replaced)

    def render(self) -> str | np.ndarray | None:
        if self.render_mode == "ansi":
            return render_text(self)
        if self.render_mode == "rgb_array":
            return text_to_rgb(render_text(self))
        return None


def render_text(env: RoomsEnv) -> str:
    """The map as text: ``A`` agent, ``G`` goal, ``#`` walls, doors as gaps."""
    n = env.size
    grid = [["#"] * (n + env.k + 1) for _ in range(n + env.k + 1)]
    for row in range(n):
        for col in range(n):
            grid[row + row // ROOM + 1][col + col // ROOM + 1] = "."
    for i in range(env.k):
        for j in range(env.k):
            top, left = i * (ROOM + 1), j * (ROOM + 1)
            if i > 0:
                grid[top][left + 1 + DOOR] = "."
            if j > 0:
                grid[top + 1 + DOOR][left] = "."
    for (row, col), mark in ((env.goal, "G"), (env.cell, "A")):
        grid[row + row // ROOM + 1][col + col // ROOM + 1] = mark
    return "\n".join("".join(line) for line in grid) + "\n"

"""The k x k rooms of the paper (Section 5.2)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_bonn_envs.noise import check_epsilon, noisy_action
from sb3_bonn_envs.rendering import RENDER_MODES, check_render_mode, text_to_rgb

ROOM = 5  # cells per side of a room
DOOR = ROOM // 2  # doors sit at the midpoint of a wall
HORIZON = 300  # the registered time limit (the authors' code)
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

    metadata = {"render_modes": RENDER_MODES, "render_fps": 8}

    def __init__(self, k: int = 3, epsilon: float = 0.0, render_mode: str | None = None) -> None:
        if int(k) != k or k < 1:
            raise ValueError(f"k is the number of rooms per side and must be an integer >= 1, got {k}")
        self.k = int(k)
        self.epsilon = check_epsilon(epsilon)
        self.render_mode = check_render_mode(render_mode)
        self.size = self.k * ROOM
        self.action_space = spaces.Discrete(4)
        self.observation_space = spaces.Dict(
            {
                "position": spaces.MultiBinary(ROOM * ROOM),
                "doors": spaces.MultiBinary(4),
                "goal": spaces.MultiBinary(ROOM * ROOM),
            }
        )
        self.cell: tuple[int, int] = (0, 0)
        self.goal: tuple[int, int] = (0, 1)
        # Tables of the geometry, so that a step is a few look-ups.
        cells = [(r, c) for r in range(self.size) for c in range(self.size)]
        self._next = {cell: [self.move(cell, a) for a in range(4)] for cell in cells}
        self._one_hot = np.eye(ROOM * ROOM, dtype=np.int8)
        self._doors = {(i, j): self.doors_of((i, j)) for i in range(self.k) for j in range(self.k)}

    # ---------------------------------------------------------------- geometry (also used by the limits)
    def doors_of(self, room: tuple[int, int]) -> np.ndarray:
        """
        Which walls of ``room`` (up, down, left, right) have a door.

        :param room: the room (row, column).
        """
        i, j = room
        return np.array([i > 0, i < self.k - 1, j > 0, j < self.k - 1], dtype=np.int8)

    def move(self, cell: tuple[int, int], action: int) -> tuple[int, int]:
        """
        The cell reached from ``cell`` (global row, column) by ``action``, walls and doors applied.

        :param cell: the agent's cell.
        :param action: 0-3: up, down, left, right.
        """
        dr, dc = MOVES[action]
        target = (cell[0] + int(dr), cell[1] + int(dc))
        if not (0 <= target[0] < self.size and 0 <= target[1] < self.size):
            return cell
        if (target[0] // ROOM, target[1] // ROOM) != (cell[0] // ROOM, cell[1] // ROOM):
            # Leaving the room: only through the door, at the midpoint of the wall.
            through_door = cell[1] % ROOM == DOOR if dr != 0 else cell[0] % ROOM == DOOR
            if not through_door:
                return cell
        return target

    @staticmethod
    def room_of(cell: tuple[int, int]) -> tuple[int, int]:
        """
        The room (row, column) holding ``cell``.

        :param cell: a cell (global row, column).
        """
        return cell[0] // ROOM, cell[1] // ROOM

    @staticmethod
    def local_index(cell: tuple[int, int]) -> int:
        """
        The index of ``cell`` inside its room, row by row (the position one-hot).

        :param cell: a cell (global row, column).
        """
        return (cell[0] % ROOM) * ROOM + cell[1] % ROOM

    def _obs(self) -> dict[str, np.ndarray]:
        room = self.room_of(self.cell)
        goal_seen = self.room_of(self.goal) == room
        return {
            "position": self._one_hot[self.local_index(self.cell)].copy(),
            "doors": self._doors[room].copy(),
            "goal": self._one_hot[self.local_index(self.goal)].copy() if goal_seen else np.zeros(ROOM * ROOM, np.int8),
        }

    def _info(self, replaced: bool = False) -> dict[str, Any]:
        return {"cell": self.cell, "room": self.room_of(self.cell), "goal": self.goal, "action_replaced": replaced}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        self.cell = (0, 0)
        index = int(self.np_random.integers(1, self.size * self.size))  # any cell but the start
        self.goal = divmod(index, self.size)
        return self._obs(), self._info()

    def step(self, action: np.int64 | int) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if not (0 <= action < 4 and action == int(action)):
            raise ValueError(f"invalid action {action!r} for {self.action_space}")
        carried_out, replaced = noisy_action(self.np_random, int(action), 4, self.epsilon)
        self.cell = self._next[self.cell][carried_out]
        reached = self.cell == self.goal
        return self._obs(), GOAL_REWARD if reached else STEP_REWARD, reached, False, self._info(replaced)

    def render(self) -> str | np.ndarray | None:
        if self.render_mode == "ansi":
            return render_text(self)
        if self.render_mode == "rgb_array":
            return text_to_rgb(render_text(self))
        return None


def rooms_per_side(env_id: str) -> int:
    """
    ``k`` of a registered rooms environment (``k x k`` rooms), as the environment itself is built.

    :param env_id: a registered id.
    :raises ValueError: if the id is not a rooms environment.
    """
    env = gym.make(env_id)
    try:
        if not isinstance(env.unwrapped, RoomsEnv):
            raise ValueError(f"{env_id} is not a rooms environment (k x k rooms): it has no rooms per side")
        return env.unwrapped.k
    finally:
        env.close()


def map_cell(cell: tuple[int, int]) -> tuple[int, int]:
    """
    Where a cell ``(row, col)`` of the rooms is on the text map, which has walls between rooms.

    :param cell: a cell (global row, column).
    """
    return cell[0] + cell[0] // ROOM + 1, cell[1] + cell[1] // ROOM + 1


def render_text(env: RoomsEnv) -> str:
    """
    The map as text: ``A`` agent, ``G`` goal, ``#`` walls, doors as gaps.

    :param env: the rooms environment, after a reset.
    """
    n = env.size
    grid = [["#"] * (n + env.k + 1) for _ in range(n + env.k + 1)]
    for row in range(n):
        for col in range(n):
            r, c = map_cell((row, col))
            grid[r][c] = "."
    for i in range(env.k):
        for j in range(env.k):
            top, left = i * (ROOM + 1), j * (ROOM + 1)
            if i > 0:
                grid[top][left + 1 + DOOR] = "."
            if j > 0:
                grid[top + 1 + DOOR][left] = "."
    for cell, mark in ((env.goal, "G"), (env.cell, "A")):  # the agent is drawn over the goal
        r, c = map_cell(cell)
        grid[r][c] = mark
    return "\n".join("".join(line) for line in grid) + "\n"

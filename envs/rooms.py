"""The k x k rooms of the paper (Section 5.2): the single environment and its batched copies."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_bonn_envs.noise import check_epsilon, noisy_action
from sb3_bonn_envs.rendering import RENDER_MODES, check_render_mode, text_to_rgb
from sb3_bonn_envs.vector import BatchedEnv, Info, object_array

ROOM = 5  # cells per side of a room
DOOR = ROOM // 2  # doors sit at the midpoint of a wall
HORIZON = 300  # the registered time limit (the authors' code)
MOVES = np.array([(-1, 0), (1, 0), (0, -1), (0, 1)])  # up, down, left, right
GOAL_REWARD = 20.0
STEP_REWARD = -1.0
NO_GOAL = ROOM * ROOM  # the goal one-hot's index of "no goal in sight"
START = (0, 0)  # the upper-left cell of the upper-left room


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
        # Tables of the geometry over the cells numbered row by row, so that a step is a few
        # look-ups; the batched rooms index them with arrays.
        cells = [divmod(i, self.size) for i in range(self.size * self.size)]
        self.next_cells = np.array([[self.cell_index(self.move(cell, a)) for a in range(4)] for cell in cells])
        self._next = {cell: [cells[i] for i in self.next_cells[n]] for n, cell in enumerate(cells)}
        self._one_hot = np.eye(ROOM * ROOM + 1, ROOM * ROOM, dtype=np.int8)  # and a row of zeros, NO_GOAL
        self._local = np.array([self.local_index(cell) for cell in cells])
        rooms = [self.room_of(cell) for cell in cells]
        self._room = np.array([i * self.k + j for i, j in rooms])
        self._room_doors = np.array([self.doors_of(divmod(r, self.k)) for r in range(self.k * self.k)])
        self.cell_tuples = object_array(cells)  # the info's cell (and goal) of each cell
        self.room_tuples = object_array(rooms)  # the info's room of each cell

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

    def cell_index(self, cell: tuple[int, int]) -> int:
        """
        The number of ``cell`` over the whole map, row by row (the index of :attr:`next_cells`).

        :param cell: a cell (global row, column).
        """
        return cell[0] * self.size + cell[1]

    def draw_goal(self, rng: np.random.Generator) -> int:
        """
        An episode's goal, uniform over every cell but the start, as a cell number.

        :param rng: the episode's generator.
        """
        return int(rng.integers(1, self.size * self.size))  # the start is cell 0

    def observe(self, cells: np.ndarray | int, goals: np.ndarray | int) -> dict[str, np.ndarray]:
        """
        The observations of agents on ``cells`` with their goals on ``goals`` (cell numbers,
        :meth:`cell_index`): ``(len(cells), ...)`` arrays for arrays of cells; for one cell,
        views of the tables (copy them before handing them out).

        :param cells: the agents' cells.
        :param goals: their goals' cells.
        """
        room, goal = self._room[cells], self._local[goals]
        hidden = self._room[goals] != room  # the goal shows only in the agent's room
        return {
            "position": self._one_hot[self._local[cells]],
            "doors": self._room_doors[room],
            "goal": self._one_hot[goal + hidden * (NO_GOAL - goal)],
        }

    @staticmethod
    def local_index(cell: tuple[int, int]) -> int:
        """
        The index of ``cell`` inside its room, row by row (the position one-hot).

        :param cell: a cell (global row, column).
        """
        return (cell[0] % ROOM) * ROOM + cell[1] % ROOM

    def _obs(self) -> dict[str, np.ndarray]:
        views = self.observe(self.cell_index(self.cell), self.cell_index(self.goal))
        return {key: value.copy() for key, value in views.items()}

    def _info(self, replaced: bool = False) -> dict[str, Any]:
        return {"cell": self.cell, "room": self.room_of(self.cell), "goal": self.goal, "action_replaced": replaced}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        self.cell = START
        self.goal = divmod(self.draw_goal(self.np_random), self.size)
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


class RoomsVectorEnv(BatchedEnv):
    """
    ## Description
    ``num_envs`` copies of :class:`RoomsEnv` (``gym.make("Rooms3x3-v0")`` and its kin, time
    limit included) stepped as numpy arrays in one call: moves, walls, doors and goals are
    look-ups in the single environment's tables, so a step costs a few numpy calls whatever the
    number of copies. Copy ``i`` equals the single environment reset with seed ``s_i`` and
    stepped with the same actions, step for step (observations, rewards, terminations,
    truncations, infos), including the episodes after an automatic reset; only the goal draws
    at a reset and the noise draws (``epsilon > 0``) loop over the copies, each drawing from its
    own generator as the single environment does. Episodes end as in gymnasium's
    ``SyncVectorEnv`` with ``autoreset_mode=AutoresetMode.SAME_STEP``
    (:mod:`sb3_bonn_envs.vector`).

    ## Action Space
    ``MultiDiscrete([4] * num_envs)``: one action of :class:`RoomsEnv` per copy.

    ## Observation Space
    The ``Dict`` of :class:`RoomsEnv` with ``(num_envs, ...)`` arrays; the infos ``cell``,
    ``room``, ``goal`` (object arrays of tuples) and ``action_replaced``, as ``SyncVectorEnv``
    batches the single infos.

    ## Rewards
    As :class:`RoomsEnv`: -1 per step, +20 instead on the step that reaches the goal.

    ## Termination
    As :class:`RoomsEnv`; truncated after ``max_episode_steps`` steps (300, the registered limit).

    ## Registered Configurations
    The ``vector_entry_point`` of ``Rooms-v0``, ``Rooms2x2-v0`` and ``Rooms3x3-v0``:
    ``gym.make_vec("Rooms3x3-v0", num_envs=64, vectorization_mode="vector_entry_point")``, or
    ``sb3_bonn_envs.make_batched("Rooms3x3-v0", 64)``.

    :param num_envs: the number of copies.
    :param k: rooms per side (>= 1).
    :param epsilon: probability that an action is replaced by a random one.
    :param max_episode_steps: the time limit (``None``: none).
    :param render_mode: only ``None``.
    """

    def __init__(
        self,
        num_envs: int = 1,
        k: int = 3,
        epsilon: float = 0.0,
        max_episode_steps: int | None = HORIZON,
        render_mode: str | None = None,
    ) -> None:
        self.rooms = RoomsEnv(k=k, epsilon=epsilon)  # the geometry and its tables
        super().__init__(
            num_envs, self.rooms.observation_space, self.rooms.action_space, epsilon, max_episode_steps, render_mode
        )
        self.cells = np.full(self.num_envs, self.rooms.cell_index(START))
        self.goals = np.zeros(self.num_envs, dtype=np.int64)

    def _reset_copies(self, rows: np.ndarray, options: dict[str, Any] | None) -> None:
        self.cells[rows] = self.rooms.cell_index(START)
        for i in rows:
            self.goals[i] = self.rooms.draw_goal(self._rngs[i])

    def _advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        self.cells = self.rooms.next_cells[self.cells, actions]
        reached = self.cells == self.goals
        return np.where(reached, GOAL_REWARD, STEP_REWARD), reached, np.zeros(self.num_envs, dtype=bool)

    def _observe(self, rows: np.ndarray | slice) -> dict[str, np.ndarray]:
        return self.rooms.observe(self.cells[rows], self.goals[rows])

    def _infos(self, rows: np.ndarray | slice, replaced: np.ndarray | None) -> Info:
        cells = self.cells[rows]
        return {
            "cell": self.rooms.cell_tuples[cells],
            "room": self.rooms.room_tuples[cells],
            "goal": self.rooms.cell_tuples[self.goals[rows]],
            "action_replaced": np.zeros(len(cells), dtype=bool) if replaced is None else replaced[rows],
        }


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

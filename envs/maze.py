"""The oracle maze of the paper's "instructions as options" experiment (Section 5.5), single and batched."""

from __future__ import annotations

from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_bonn_envs.noise import check_epsilon, noisy_action
from sb3_bonn_envs.rendering import RENDER_MODES, check_render_mode, text_to_rgb
from sb3_bonn_envs.rooms import GOAL_REWARD, MOVES, STEP_REWARD
from sb3_bonn_envs.vector import BatchedEnv, Info, object_array

NEIGHBOURHOOD = np.array([(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)])  # the 9 cells, row by row


def generate_maze(size: int, rng: np.random.Generator) -> np.ndarray:
    """
    A random perfect maze (connected, no loops) of ``size x size`` rooms by randomised Kruskal
    on a ``(2 size + 1)`` square grid where ``True`` is a wall: rooms at odd coordinates, the
    cells between two rooms open when a passage joins them.

    Kruskal rather than a depth-first backtracker: the paper's maze has crossroads, and a
    backtracker's long corridors leave few (9% of the rooms at size 5, against 22% here), so few
    that even an agent that asks only when it must would make 40% of its requests away from them
    (:func:`sb3_bonn_envs.limits.maze_request_limit`).

    :param size: rooms per side.
    :param rng: the generator that draws the passages.
    """
    n = 2 * size + 1
    walls = np.ones((n, n), dtype=bool)
    walls[1::2, 1::2] = False  # the rooms
    parent = list(range(size * size))  # Python lists: a reset of the batched maze waits on these loops

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]  # path halving
            i = parent[i]
        return i

    edges = [(r, c, r + dr, c + dc) for r in range(size) for c in range(size) for dr, dc in ((0, 1), (1, 0))]
    edges = [(r, c, nr, nc) for r, c, nr, nc in edges if nr < size and nc < size]
    for index in rng.permutation(len(edges)):
        r, c, nr, nc = edges[index]
        a, b = root(r * size + c), root(nr * size + nc)
        if a != b:  # joining two trees never closes a loop
            parent[a] = b
            walls[r + nr + 1, c + nc + 1] = False  # the cell between the two rooms
    return walls


def bfs_distances(walls: np.ndarray, source: tuple[int, int]) -> np.ndarray:
    """
    Breadth-first distances from ``source`` to every free cell (-1 for walls and unreachable cells).

    :param walls: the map, ``True`` on walls.
    :param source: the cell the distances are from.
    """
    # Over flat Python lists, several times faster than numpy's element access; the map's border
    # is wall, so no move leaves it.
    width = walls.shape[1]
    free = (~walls).ravel().tolist()
    offsets = [int(dr) * width + int(dc) for dr, dc in MOVES]
    dist = [-1] * len(free)
    start = source[0] * width + source[1]
    dist[start] = 0
    queue = deque([start])
    while queue:
        i = queue.popleft()
        for offset in offsets:
            j = i + offset
            if free[j] and dist[j] < 0:
                dist[j] = dist[i] + 1
                queue.append(j)
    return np.array(dist, dtype=np.int64).reshape(walls.shape)


def around(grids: np.ndarray, rows: np.ndarray, cols: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """
    ``grids[b, rows[b] + dr, cols[b] + dc]`` for every ``(dr, dc)`` of ``offsets``: what a batch
    of agents reads around it in its own map.

    :param grids: ``(B, n, n)`` maps (walls or distances).
    :param rows: ``(B,)`` the agents' rows.
    :param cols: ``(B,)`` the agents' columns.
    :param offsets: ``(k, 2)`` the cells read, relative to the agent's.
    :return: ``(B, k)`` values.
    """
    count, height, width = grids.shape
    at = (np.arange(count) * (height * width) + rows * width + cols)[:, None] + (offsets[:, 0] * width + offsets[:, 1])
    return grids.reshape(-1).take(at)  # one flat gather: several times faster than indexing by three arrays


def open_moves(walls: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """
    Which of the four moves (up, down, left, right) lead to a free cell, for a batch of agents.

    :param walls: ``(B, n, n)`` maps, ``True`` on walls.
    :param rows: ``(B,)`` the agents' rows.
    :param cols: ``(B,)`` the agents' columns.
    :return: ``(B, 4)`` booleans.
    """
    return ~around(walls, rows, cols, MOVES)


def next_actions(distances: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """
    The first action of a shortest path from each cell, read from the distances to the goal:
    the neighbour nearest the goal, walls left out, the lowest action on a tie.

    :param distances: ``(B, n, n)`` distances to each goal (:func:`bfs_distances` from it).
    :param rows: ``(B,)`` the rows the paths start from.
    :param cols: ``(B,)`` their columns.
    :return: ``(B,)`` actions.
    """
    near = around(distances, rows, cols, MOVES)
    return np.where(near >= 0, near, np.iinfo(near.dtype).max).argmin(axis=1)  # argmin: the first of the ties


def next_action(distances: np.ndarray, cell: tuple[int, int]) -> int:
    """
    The first action of a shortest path from ``cell``, read from the distances to the goal
    (:func:`next_actions` for one cell).

    :param distances: distances to the goal (:func:`bfs_distances` from it).
    :param cell: the cell the path starts from.
    """
    return int(next_actions(distances[None], np.array([cell[0]]), np.array([cell[1]]))[0])


def planner_asked(cells: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """
    Whether an observation asks the planner: everywhere but at the goal.

    :param cells: ``(B, 2)`` the agents' cells.
    :param goals: ``(B, 2)`` their goals.
    """
    return (cells != goals).any(axis=1)


def surroundings(walls: np.ndarray, cells: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """
    The cheap part of a batch of observations: the wall and goal bits of the 9 cells around each agent.

    :param walls: ``(B, n, n)`` maps, ``True`` on walls.
    :param cells: ``(B, 2)`` the agents' cells.
    :param goals: ``(B, 2)`` their goals.
    :return: ``(B, 18)`` int8: 9 bits "wall", then 9 bits "goal".
    """
    wall = around(walls, cells[:, 0], cells[:, 1], NEIGHBOURHOOD)
    to_goal = goals - cells
    goal = (NEIGHBOURHOOD[:, 0] == to_goal[:, :1]) & (NEIGHBOURHOOD[:, 1] == to_goal[:, 1:])
    return np.concatenate([wall, goal], axis=1).astype(np.int8)


def instructions(distances: np.ndarray, cells: np.ndarray, goals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    The planner's instructions to a batch of agents: the one-hot of the next action of a shortest
    path (read from the distances to each goal), none at the goal.

    :param distances: ``(B, n, n)`` distances to each goal.
    :param cells: ``(B, 2)`` the agents' cells.
    :param goals: ``(B, 2)`` their goals.
    :return: ``(B, 4)`` int8 one-hots, and ``(B,)`` whether the planner was asked.
    """
    asked = planner_asked(cells, goals)
    instruction = (next_actions(distances, cells[:, 0], cells[:, 1])[:, None] == np.arange(4)) & asked[:, None]
    return instruction.astype(np.int8), asked


def observe(
    walls: np.ndarray, distances: np.ndarray, cells: np.ndarray, goals: np.ndarray
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """
    The observations of a batch of agents (:class:`OracleMazeEnv`'s ``Dict``): the wall and
    goal bits of the 9 cells around each, and the planner's instruction, none at the goal.

    :param walls: ``(B, n, n)`` maps, ``True`` on walls.
    :param distances: ``(B, n, n)`` distances to each goal.
    :param cells: ``(B, 2)`` the agents' cells.
    :param goals: ``(B, 2)`` their goals.
    :return: the observations, ``(B, ...)`` arrays, and ``(B,)`` whether the planner was asked.
    """
    instruction, asked = instructions(distances, cells, goals)
    return {"surroundings": surroundings(walls, cells, goals), "instruction": instruction}, asked


def new_episode(size: int, rng: np.random.Generator) -> tuple[np.ndarray, tuple[int, int], tuple[int, int]]:
    """
    An episode's maze, start and goal (two different rooms). The planner's breadth-first search
    from the goal (:func:`bfs_distances`) is left to the caller: the lazy maze runs it only when
    an instruction is first asked for.

    :param size: rooms per side.
    :param rng: the episode's generator.
    :return: the walls, the start and the goal.
    """
    walls = generate_maze(size, rng)
    rooms = rng.choice(size * size, size=2, replace=False)
    start, goal = ((2 * int(i // size) + 1, 2 * int(i % size) + 1) for i in rooms)
    return walls, start, goal


def plan(walls: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> int:
    """
    The path planner: the first action of a shortest path from ``start`` to ``goal``, by BFS over the map.

    :param walls: the map, ``True`` on walls.
    :param start: the agent's cell.
    :param goal: the goal's cell.
    """
    return next_action(bfs_distances(walls, goal), start)


CELL_KINDS = ("junction", "corridor", "bend", "dead end")
JUNCTION = 3  # open neighbours from which a cell is a junction


def cell_kind(walls: np.ndarray, cell: tuple[int, int]) -> str:
    """
    What a free cell is to an agent that walks it: a ``"junction"`` (3 or more open neighbours,
    where a way must be chosen), a ``"corridor"`` (two opposite ones), a ``"bend"`` (two at a
    right angle) or a ``"dead end"`` (one).

    :param walls: the map, ``True`` on walls.
    :param cell: a free cell.
    """
    ways = set(np.flatnonzero(open_moves(walls[None], np.array([cell[0]]), np.array([cell[1]]))[0]).tolist())
    if len(ways) >= JUNCTION:
        return "junction"
    if len(ways) == 1:
        return "dead end"
    return "corridor" if ways in ({0, 1}, {2, 3}) else "bend"  # up/down or left/right


class OracleMazeEnv(gym.Env[dict[str, np.ndarray], np.int64]):
    """
    ## Description
    A new random perfect maze at every episode, so that no map can be memorised, with a random
    start and a random goal (Section 5.5 of the paper). The agent sees the cells around it; a
    path planner with the whole map can tell it the next action of a shortest path to the goal,
    and that instruction is the costly high-level observation: use it with
    ``AcquisitionWrapper(env, cost, low_level=["surroundings"])``.

    With ``lazy=True`` (not in the paper) the instruction is computed only when it is bought: the
    observation holds ``"surroundings"`` alone, and the acquisition step
    (:class:`~sb3_bonn.AcquisitionWrapper`, ``AcquisitionVecEnv``) calls
    :meth:`high_level_observation` on the steps that acquire, which runs the planner then (its
    breadth-first search at the episode's first call, its reading at every call). The episodes
    are the same as the eager maze's, draw for draw; only ``info["planner_calls"]`` differs,
    equal to the acquisitions. Lazy is a keyword, off by default, so that ``OracleMaze-v0`` keeps
    its observation for the agents that see everything (R-PG, SB3's PPO) and the results made
    with it; ``gym.make("OracleMaze-v0", lazy=True)`` and the batched form's ``lazy=True`` turn it on.

    ## Action Space
    ``Discrete(4)``: up, down, left, right; a move into a wall leaves the agent in place. With
    probability ``epsilon`` the action is replaced by a uniformly random one.

    ## Observation Space
    ``Dict``: ``"surroundings"``, ``MultiBinary(18)``: for the 9 cells around and under the
    agent (row by row), 9 bits "wall", then 9 bits "goal"; ``"instruction"``,
    ``MultiBinary(4)``, the one-hot of the planner's next action. The planner searches the
    whole map breadth-first from the goal once per episode and reads the next action off those
    distances at every step; ``info["planner_calls"]`` counts the instructions it gave in the
    episode (lazy: the ones bought), and ``info["cell"]``, ``info["goal"]`` and ``info["junction"]``
    (3 or more open neighbours) are there for the analysis.

    ## Rewards
    -1 per step, and +20 instead on the step that reaches the goal.

    ## Termination
    Terminated on reaching the goal; truncated after ``max_steps`` steps, by default 4 times
    the number of free cells, which scales with the maze.

    ## Registered Configurations
    ``OracleMaze-v0`` (kwargs ``size``, rooms per side, default 5; ``epsilon``, default 0;
    ``max_steps``; ``lazy``, default ``False``).

    :param size: rooms per side of the maze (>= 2).
    :param epsilon: probability that an action is replaced by a random one.
    :param max_steps: the time limit (default: 4 x the number of free cells).
    :param render_mode: ``"rgb_array"`` or ``"ansi"``.
    :param lazy: supply the instruction through :meth:`high_level_observation` only (the lazy
        ``y`` protocol of :class:`~sb3_bonn.common.acquisition.ObservationSplit`).
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": 8}

    def __init__(
        self,
        size: int = 5,
        epsilon: float = 0.0,
        max_steps: int | None = None,
        render_mode: str | None = None,
        lazy: bool = False,
    ) -> None:
        if int(size) != size or size < 2:
            raise ValueError(f"the maze is too small: size must be an integer >= 2 (rooms per side), got {size}")
        self.size = int(size)
        self.epsilon = check_epsilon(epsilon)
        n_free = self.size * self.size + (self.size * self.size - 1)  # rooms and the passages of a spanning tree
        self.max_steps = int(max_steps) if max_steps is not None else 4 * n_free
        if self.max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}")
        self.render_mode = check_render_mode(render_mode)
        self.action_space = spaces.Discrete(4)
        self.lazy = bool(lazy)
        cheap = {"surroundings": spaces.MultiBinary(18)}
        costly = {"instruction": spaces.MultiBinary(4)}
        self.observation_space = spaces.Dict(cheap if self.lazy else {**cheap, **costly})
        # The lazy y protocol: what high_level_observation supplies (None: the observation holds it).
        self.high_level_observation_space = spaces.Dict(costly) if self.lazy else None
        self.walls = generate_maze(self.size, np.random.default_rng(0))
        self.cell = (1, 1)
        self.goal = (1, 1)
        self.distances: np.ndarray | None = bfs_distances(self.walls, self.goal)
        self.steps = 0
        self.planner_calls = 0

    def is_junction(self, cell: tuple[int, int]) -> bool:
        """
        A free cell with 3 or more open neighbours.

        :param cell: a free cell of this maze.
        """
        return cell_kind(self.walls, cell) == "junction"

    def _obs(self) -> dict[str, np.ndarray]:
        cells, goals = np.array([self.cell]), np.array([self.goal])
        if self.lazy:
            return {"surroundings": surroundings(self.walls[None], cells, goals)[0]}
        assert self.distances is not None
        batch, asked = observe(self.walls[None], self.distances[None], cells, goals)
        self.planner_calls += int(asked[0])
        return {key: value[0] for key, value in batch.items()}

    def high_level_observation(self) -> dict[str, np.ndarray]:
        """
        The planner's instruction at the current cell, ``{"instruction": one-hot}`` (zeros at the
        goal), computed now: the lazy maze's ``y``, which the acquisition step asks for only on
        the steps that acquire. Counted in ``info["planner_calls"]``.

        :raises RuntimeError: for the eager maze, whose observation holds the instruction already.
        """
        if not self.lazy:
            raise RuntimeError("the maze is eager (lazy=False): its observation holds the instruction already")
        if self.distances is None:
            self.distances = bfs_distances(self.walls, self.goal)  # the episode's search, at its first call
        instruction, asked = instructions(self.distances[None], np.array([self.cell]), np.array([self.goal]))
        self.planner_calls += int(asked[0])
        return {"instruction": instruction[0]}

    def _info(self, replaced: bool = False) -> dict[str, Any]:
        return {
            "cell": self.cell,
            "goal": self.goal,
            "junction": self.is_junction(self.cell),
            "planner_calls": self.planner_calls,
            "action_replaced": replaced,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        self.walls, self.cell, self.goal = new_episode(self.size, self.np_random)
        self.distances = None if self.lazy else bfs_distances(self.walls, self.goal)
        self.steps = 0
        self.planner_calls = 0
        return self._obs(), self._info()

    def step(self, action: np.int64 | int) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r} for {self.action_space}")
        carried_out, replaced = noisy_action(self.np_random, int(action), 4, self.epsilon)
        dr, dc = MOVES[carried_out]
        target = (self.cell[0] + int(dr), self.cell[1] + int(dc))
        if not self.walls[target]:
            self.cell = target
        self.steps += 1
        reached = self.cell == self.goal
        truncated = self.steps >= self.max_steps and not reached
        return self._obs(), GOAL_REWARD if reached else STEP_REWARD, reached, truncated, self._info(replaced)

    def render(self) -> str | np.ndarray | None:
        if self.render_mode is None:
            return None
        marks = np.where(self.walls, "#", ".").astype("<U1")
        marks[self.goal] = "G"
        marks[self.cell] = "A"
        text = "\n".join("".join(row) for row in marks) + "\n"
        return text if self.render_mode == "ansi" else text_to_rgb(text)


class OracleMazeVectorEnv(BatchedEnv):
    """
    ## Description
    ``num_envs`` copies of :class:`OracleMazeEnv` (``gym.make("OracleMaze-v0")``) stepped as
    numpy arrays in one call: the maps, the distances to the goals, the cells and the goals are
    ``(num_envs, ...)`` arrays, and a step moves every agent, reads the walls and goals around
    it and the planner's instruction (the neighbour nearest the goal in the episode's
    breadth-first distances, :func:`next_actions`) with a few numpy calls whatever the number of
    copies. Copy ``i`` equals the single environment reset with seed ``s_i`` and stepped with
    the same actions, step for step (observations, rewards, terminations, truncations, infos),
    including the episodes after an automatic reset. Only the resets (a new maze, start and goal
    drawn from the copy's own generator, and one breadth-first search) and the noise draws
    (``epsilon > 0``) loop over the copies that need them. Episodes end as in gymnasium's
    ``SyncVectorEnv`` with ``autoreset_mode=AutoresetMode.SAME_STEP`` (:mod:`sb3_bonn_envs.vector`).

    ## Action Space
    ``MultiDiscrete([4] * num_envs)``: one action of :class:`OracleMazeEnv` per copy.

    ## Observation Space
    The ``Dict`` of :class:`OracleMazeEnv` with ``(num_envs, ...)`` arrays; the infos ``cell``
    and ``goal`` (object arrays of tuples), ``junction``, ``planner_calls`` and
    ``action_replaced``, as ``SyncVectorEnv`` batches the single infos.

    ## Rewards
    As :class:`OracleMazeEnv`: -1 per step, +20 instead on the step that reaches the goal.

    ## Termination
    As :class:`OracleMazeEnv`: terminated at the goal, truncated after ``max_steps`` steps (the
    environment's own limit), and after ``max_episode_steps`` if one is given (as ``gym.make``'s
    ``TimeLimit`` would add).

    ## Registered Configurations
    The ``vector_entry_point`` of ``OracleMaze-v0``:
    ``gym.make_vec("OracleMaze-v0", num_envs=64, vectorization_mode="vector_entry_point")``, or
    ``sb3_bonn_envs.make_batched("OracleMaze-v0", 64)``; ``lazy=True`` for the lazy form.

    With ``lazy=True``, as :class:`OracleMazeEnv`'s: the observation holds ``"surroundings"``
    alone, ``single_high_level_observation_space`` is ``Dict(instruction)``, and
    :meth:`high_level_observation` gives the instructions of the copies asked for, running the
    planner for those copies only.

    :param num_envs: the number of copies.
    :param size: rooms per side of the maze (>= 2).
    :param epsilon: probability that an action is replaced by a random one.
    :param max_steps: the environment's time limit (default: 4 x the number of free cells).
    :param max_episode_steps: a further time limit, as ``TimeLimit`` (``None``: none).
    :param render_mode: only ``None``.
    :param lazy: supply the instructions through :meth:`high_level_observation` only.
    """

    def __init__(
        self,
        num_envs: int = 1,
        size: int = 5,
        epsilon: float = 0.0,
        max_steps: int | None = None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        lazy: bool = False,
    ) -> None:
        self.maze = OracleMazeEnv(size=size, epsilon=epsilon, max_steps=max_steps, lazy=lazy)  # the settings, checked
        self.lazy = self.maze.lazy
        self.single_high_level_observation_space = self.maze.high_level_observation_space
        super().__init__(
            num_envs, self.maze.observation_space, self.maze.action_space, epsilon, max_episode_steps, render_mode
        )
        n = 2 * self.maze.size + 1
        self.walls = np.ones((self.num_envs, n, n), dtype=bool)
        self.distances = np.full((self.num_envs, n, n), -1, dtype=np.int64)
        self.cells = np.ones((self.num_envs, 2), dtype=np.int64)
        self.goals = np.ones((self.num_envs, 2), dtype=np.int64)
        self.steps = np.zeros(self.num_envs, dtype=np.int64)
        self.planner_calls = np.zeros(self.num_envs, dtype=np.int64)
        self._planned = np.zeros(self.num_envs, dtype=bool)  # whether the episode's search has run (lazy)
        self._cell_tuples = object_array([divmod(i, n) for i in range(n * n)])  # the infos' cells

    def _reset_copies(self, rows: np.ndarray, options: dict[str, Any] | None) -> None:
        for i in rows:
            self.walls[i], self.cells[i], self.goals[i] = new_episode(self.maze.size, self._rngs[i])
            if not self.lazy:
                self.distances[i] = bfs_distances(self.walls[i], tuple(self.goals[i]))
        self._planned[rows] = not self.lazy
        self.steps[rows] = 0
        self.planner_calls[rows] = 0
        self._count_planner_calls(rows)

    def _count_planner_calls(self, rows: np.ndarray | slice) -> None:
        # The single environment counts the calls as it makes its observations; the lazy one as
        # its instructions are asked for.
        if not self.lazy:
            self.planner_calls[rows] += planner_asked(self.cells[rows], self.goals[rows])

    def high_level_observation(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        """
        The planner's instructions to the copies ``rows``, computed now (:meth:`OracleMazeEnv.high_level_observation`
        for each): the lazy maze's ``y``, asked for by the acquisition step for the copies that acquire.

        :param rows: the copies, distinct indices.
        :return: ``{"instruction": (len(rows), 4) one-hots}``.
        :raises RuntimeError: for the eager maze.
        """
        if not self.lazy:
            raise RuntimeError("the maze is eager (lazy=False): its observation holds the instructions already")
        rows = np.asarray(rows, dtype=np.int64)
        for i in rows[~self._planned[rows]]:
            self.distances[i] = bfs_distances(self.walls[i], tuple(self.goals[i]))  # the episode's search, at its first call
        self._planned[rows] = True
        instruction, asked = instructions(self.distances[rows], self.cells[rows], self.goals[rows])
        self.planner_calls[rows] += asked
        return {"instruction": instruction}

    def _advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        target = self.cells + MOVES[actions]
        free = ~self.walls[np.arange(self.num_envs), target[:, 0], target[:, 1]]
        self.cells = np.where(free[:, None], target, self.cells)
        self.steps += 1
        reached = (self.cells == self.goals).all(axis=1)
        truncated = (self.steps >= self.maze.max_steps) & ~reached
        self._count_planner_calls(slice(None))
        return np.where(reached, GOAL_REWARD, STEP_REWARD), reached, truncated

    def _observe(self, rows: np.ndarray | slice) -> dict[str, np.ndarray]:
        if self.lazy:
            return {"surroundings": surroundings(self.walls[rows], self.cells[rows], self.goals[rows])}
        return observe(self.walls[rows], self.distances[rows], self.cells[rows], self.goals[rows])[0]

    def _infos(self, rows: np.ndarray | slice, replaced: np.ndarray | None) -> Info:
        cells, goals, n = self.cells[rows], self.goals[rows], self.walls.shape[1]
        return {
            "cell": self._cell_tuples[cells[:, 0] * n + cells[:, 1]],
            "goal": self._cell_tuples[goals[:, 0] * n + goals[:, 1]],
            "junction": open_moves(self.walls[rows], cells[:, 0], cells[:, 1]).sum(axis=1) >= JUNCTION,
            "planner_calls": self.planner_calls[rows].copy(),
            "action_replaced": np.zeros(len(cells), dtype=bool) if replaced is None else replaced[rows],
        }

"""The oracle maze of the paper's "instructions as options" experiment (Section 5.5)."""

from __future__ import annotations

from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_bonn_envs.noise import check_epsilon, noisy_action
from sb3_bonn_envs.rendering import RENDER_MODES, check_render_mode, text_to_rgb
from sb3_bonn_envs.rooms import GOAL_REWARD, MOVES, STEP_REWARD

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
    parent = np.arange(size * size)

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]  # path halving
            i = int(parent[i])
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
    dist = np.full(walls.shape, -1, dtype=np.int64)
    dist[source] = 0
    queue = deque([source])
    while queue:
        r, c = queue.popleft()
        for dr, dc in MOVES:
            nr, nc = r + dr, c + dc
            if not walls[nr, nc] and dist[nr, nc] < 0:
                dist[nr, nc] = dist[r, c] + 1
                queue.append((nr, nc))
    return dist


def next_action(distances: np.ndarray, cell: tuple[int, int]) -> int:
    """
    The first action of a shortest path from ``cell``, read from the distances to the goal.

    :param distances: distances to the goal (:func:`bfs_distances` from it).
    :param cell: the cell the path starts from.
    """
    r, c = cell
    options = [(distances[r + dr, c + dc], a) for a, (dr, dc) in enumerate(MOVES) if distances[r + dr, c + dc] >= 0]
    return min(options)[1]


def plan(walls: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> int:
    """
    The path planner: the first action of a shortest path from ``start`` to ``goal``, by BFS over the map.

    :param walls: the map, ``True`` on walls.
    :param start: the agent's cell.
    :param goal: the goal's cell.
    """
    return next_action(bfs_distances(walls, goal), start)


CELL_KINDS = ("junction", "corridor", "bend", "dead end")


def cell_kind(walls: np.ndarray, cell: tuple[int, int]) -> str:
    """
    What a free cell is to an agent that walks it: a ``"junction"`` (3 or more open neighbours,
    where a way must be chosen), a ``"corridor"`` (two opposite ones), a ``"bend"`` (two at a
    right angle) or a ``"dead end"`` (one).

    :param walls: the map, ``True`` on walls.
    :param cell: a free cell.
    """
    r, c = cell
    open_moves = [a for a, (dr, dc) in enumerate(MOVES) if not walls[r + dr, c + dc]]
    if len(open_moves) >= 3:
        return "junction"
    if len(open_moves) == 1:
        return "dead end"
    return "corridor" if set(open_moves) in ({0, 1}, {2, 3}) else "bend"  # up/down or left/right


class OracleMazeEnv(gym.Env[dict[str, np.ndarray], np.int64]):
    """
    ## Description
    A new random perfect maze at every episode, so that no map can be memorised, with a random
    start and a random goal (Section 5.5 of the paper). The agent sees the cells around it; a
    path planner with the whole map can tell it the next action of a shortest path to the goal,
    and that instruction is the costly high-level observation: use it with
    ``AcquisitionWrapper(env, cost, low_level=["surroundings"])``.

    ## Action Space
    ``Discrete(4)``: up, down, left, right; a move into a wall leaves the agent in place. With
    probability ``epsilon`` the action is replaced by a uniformly random one.

    ## Observation Space
    ``Dict``: ``"surroundings"``, ``MultiBinary(18)``: for the 9 cells around and under the
    agent (row by row), 9 bits "wall", then 9 bits "goal"; ``"instruction"``,
    ``MultiBinary(4)``, the one-hot of the planner's next action. The planner searches the
    whole map breadth-first from the goal once per episode and reads the next action off those
    distances at every step; ``info["planner_calls"]`` counts the instructions it gave in the
    episode, and ``info["cell"]``, ``info["goal"]`` and ``info["junction"]``
    (3 or more open neighbours) are there for the analysis.

    ## Rewards
    -1 per step, and +20 instead on the step that reaches the goal.

    ## Termination
    Terminated on reaching the goal; truncated after ``max_steps`` steps, by default 4 times
    the number of free cells, which scales with the maze.

    ## Registered Configurations
    ``OracleMaze-v0`` (kwargs ``size``, rooms per side, default 5; ``epsilon``, default 0;
    ``max_steps``).

    :param size: rooms per side of the maze (>= 2).
    :param epsilon: probability that an action is replaced by a random one.
    :param max_steps: the time limit (default: 4 x the number of free cells).
    :param render_mode: ``"rgb_array"`` or ``"ansi"``.
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": 8}

    def __init__(
        self, size: int = 5, epsilon: float = 0.0, max_steps: int | None = None, render_mode: str | None = None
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
        self.observation_space = spaces.Dict({"surroundings": spaces.MultiBinary(18), "instruction": spaces.MultiBinary(4)})
        self.walls = generate_maze(self.size, np.random.default_rng(0))
        self.cell = (1, 1)
        self.goal = (1, 1)
        self.distances = bfs_distances(self.walls, self.goal)
        self.steps = 0
        self.planner_calls = 0

    def is_junction(self, cell: tuple[int, int]) -> bool:
        """
        A free cell with 3 or more open neighbours.

        :param cell: a free cell of this maze.
        """
        return cell_kind(self.walls, cell) == "junction"

    def _obs(self) -> dict[str, np.ndarray]:
        r, c = self.cell
        around = NEIGHBOURHOOD + np.array([r, c])
        wall = self.walls[around[:, 0], around[:, 1]]
        goal = np.array([(rr, cc) == self.goal for rr, cc in around])
        instruction = np.zeros(4, dtype=np.int8)
        if self.cell != self.goal:
            instruction[next_action(self.distances, self.cell)] = 1
            self.planner_calls += 1
        return {"surroundings": np.concatenate([wall, goal]).astype(np.int8), "instruction": instruction}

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
        self.walls = generate_maze(self.size, self.np_random)
        rooms = self.np_random.choice(self.size * self.size, size=2, replace=False)
        self.cell, self.goal = ((2 * int(i // self.size) + 1, 2 * int(i % self.size) + 1) for i in rooms)
        self.distances = bfs_distances(self.walls, self.goal)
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

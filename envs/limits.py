"""Exact limits of the environments: what the best possible agents would score or need.

Two agents bound what can be learned in the k x k rooms (Section 5.2): one that knows the map
and the goal (the paper's R-PG sees only the current room, so this is an upper bound for every
agent here), and one that sees only its current room at epsilon = 0, the best an R-PG or a BONN
agent can do. In the oracle maze (Section 5.5), the agent that asks for an instruction only
where it cannot do without one bounds how few requests can be made, and where.
"""

from __future__ import annotations

import heapq
from functools import cache

import numpy as np

from sb3_bonn_envs.maze import OracleMazeEnv, cell_kind, next_action
from sb3_bonn_envs.rooms import DOOR, GOAL_REWARD, HORIZON, ROOM, STEP_REWARD, RoomsEnv


def full_knowledge_return(k: int, epsilon: float = 0.0, horizon: int = HORIZON) -> float:
    """
    The expected return of an agent that knows the map and the goal and sees where it is,
    averaged over the goals (uniform, as the environment draws them), by finite-horizon value
    iteration over the known map with the time limit as horizon. At ``epsilon = 0`` this is the
    mean over goals of ``21 - shortest path length``.

    :param k: rooms per side.
    :param epsilon: probability that an action is replaced by a uniformly random one.
    :param horizon: the time limit.
    :return: the expected undiscounted return from the start.
    """
    env = RoomsEnv(k=k, epsilon=epsilon)
    n = env.size
    cells = [(r, c) for r in range(n) for c in range(n)]
    nxt = np.array([[r * n + c for r, c in (env.move(cell, a) for a in range(4))] for cell in cells])  # (S, 4)
    goals = np.arange(1, n * n)  # every cell but the start
    n_goals, n_states = len(goals), n * n
    is_goal = np.zeros((n_goals, n_states), dtype=bool)
    is_goal[np.arange(n_goals), goals] = True
    reward = np.where(is_goal, GOAL_REWARD, STEP_REWARD)
    value = np.zeros((n_goals, n_states))
    for _ in range(horizon):
        # Reaching the goal ends the episode: no value after it.
        landing = reward + np.where(is_goal, 0.0, value)  # (G, S): what landing on each state is worth
        intended = landing[:, nxt]  # (G, S, 4)
        q = (1 - epsilon) * intended + epsilon * intended.mean(axis=2, keepdims=True)
        value = q.max(axis=2)
    return float(value[:, 0].mean())


def room_tour_return(k: int) -> float:
    """
    The best expected return, at ``epsilon = 0``, of an agent that sees only its current room
    (and remembers its own moves). On entering a room it sees whether the goal is there, so
    the best policy is a fixed tour of the rooms that walks to the goal once it is in sight; the
    tours, including those that pass again through rooms already seen, are searched
    exhaustively by dynamic programming over the set of rooms seen.

    :param k: rooms per side.
    :return: the expected undiscounted return from the start, averaged over the goals.
    """
    door_cell = {"up": (0, DOOR), "down": (ROOM - 1, DOOR), "left": (DOOR, 0), "right": (DOOR, ROOM - 1)}
    step = {"up": (-1, 0), "down": (1, 0), "left": (0, -1), "right": (0, 1)}
    facing = {"up": "down", "down": "up", "left": "right", "right": "left"}
    rooms = [(i, j) for i in range(k) for j in range(k)]
    index = {room: b for b, room in enumerate(rooms)}
    local_cells = [(r, c) for r in range(ROOM) for c in range(ROOM)]
    n_goals = k * k * ROOM * ROOM - 1

    def manhattan(a: tuple[int, int], b: tuple[int, int]) -> int:
        return abs(a[0] - b[0]) + abs(a[1] - b[1])

    def exits(room: tuple[int, int]) -> list[tuple[str, tuple[int, int]]]:
        out = []
        for name, (di, dj) in step.items():
            other = (room[0] + di, room[1] + dj)
            if other in index:
                out.append((name, other))
        return out

    def found_cost(entry: tuple[int, int]) -> int:
        """Steps from entering a room at ``entry`` to each of its 25 goal cells, summed."""
        return sum(manhattan(entry, g) for g in local_cells)

    @cache
    def cost_to_go(seen: int, room: tuple[int, int], cell: tuple[int, int]) -> float:
        """Steps still to come, summed over the goals in the rooms not seen yet."""
        unseen = [r for r in rooms if not seen >> index[r] & 1]
        if not unseen:
            return 0.0
        weight = ROOM * ROOM * len(unseen)  # every step is paid by every goal not found yet
        # Shortest walks through the rooms already seen, to each door that opens on a new room.
        best = float("inf")
        dist = {(room, cell): 0}
        queue = [(0, room, cell)]
        while queue:
            d, here, at = heapq.heappop(queue)
            if d > dist.get((here, at), float("inf")):
                continue
            for name, other in exits(here):
                walk = d + manhattan(at, door_cell[name]) + 1
                entry = door_cell[facing[name]]
                if seen >> index[other] & 1:
                    if walk < dist.get((other, entry), float("inf")):
                        dist[(other, entry)] = walk
                        heapq.heappush(queue, (walk, other, entry))
                else:
                    total = weight * walk + found_cost(entry) + cost_to_go(seen | 1 << index[other], other, entry)
                    best = min(best, total)
        return best

    start = (0, 0)
    first_room = sum(manhattan(start, g) for g in local_cells)  # the goal is never on the start cell
    mean_steps = (first_room + cost_to_go(1 << index[(0, 0)], (0, 0), start)) / n_goals
    # Reaching the goal in n steps returns -(n - 1) + 20.
    return float(GOAL_REWARD + STEP_REWARD * (mean_steps - 1))


def maze_request_limit(size: int = 5, episodes: int = 2000, seed: int = 0) -> dict[str, float]:
    """
    The requests of an agent with perfect memory that asks the planner only where it must, on
    the mazes, starts and goals of ``OracleMazeEnv(size)`` at epsilon = 0: at the start unless it
    is a dead end (one way out), and at every junction (3 or more open neighbours) it passes on
    the shortest path; corridors and bends it follows from its surroundings and its last move.

    :param size: rooms per side.
    :param episodes: episodes drawn, with seeds ``seed, seed + 1, ...``.
    :param seed: the first seed.
    :return: ``requests_per_step`` and ``share_at_junctions`` over all the episodes.
    """
    env = OracleMazeEnv(size=size)
    requests, at_junctions, steps = 0, 0, 0
    for episode in range(episodes):
        env.reset(seed=seed + episode)
        start = cell_kind(env.walls, env.cell)
        if start != "dead end":
            requests += 1
            at_junctions += start == "junction"
        terminated = False
        while not terminated:
            _, _, terminated, _, info = env.step(next_action(env.distances, env.cell))
            steps += 1
            if not terminated and info["junction"]:
                requests += 1
                at_junctions += 1
    return {"requests_per_step": requests / steps, "share_at_junctions": at_junctions / requests}

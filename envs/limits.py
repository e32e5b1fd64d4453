"""Exact limits of the environments: what the best possible agents would score or need.

Two agents bound what can be learned in the k x k rooms (Section 5.2): one that knows the map
and the goal (the paper's R-PG sees only the current room, so this is an upper bound for every
agent here), and one that sees only its current room, the best an R-PG or a BONN agent can do,
with or without action noise. In the oracle maze (Section 5.5), the agent that asks for an
instruction only where it cannot do without one bounds how few requests can be made, and where.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from sb3_bonn_envs.maze import OracleMazeEnv, cell_kind, next_action
from sb3_bonn_envs.rooms import GOAL_REWARD, HORIZON, ROOM, STEP_REWARD, RoomsEnv


def _best_noisy_action(landing: np.ndarray, nxt: np.ndarray, epsilon: float) -> np.ndarray:
    """
    One step of value iteration under the action noise: the best action's expected worth, when
    with probability ``epsilon`` a uniformly random action is carried out instead.

    :param landing: ``(..., cells)``: what landing on each cell is worth, its reward included.
    :param nxt: ``(cells, 4)``: the cell each action leads to (``RoomsEnv.next_cells``).
    :param epsilon: the action noise.
    :return: ``(..., cells)``: the value of each cell one step further from the time limit.
    """
    intended = landing[..., nxt]  # (..., cells, 4)
    return ((1 - epsilon) * intended + epsilon * intended.mean(axis=-1, keepdims=True)).max(axis=-1)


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
    nxt = env.next_cells
    is_goal = np.eye(len(nxt), dtype=bool)  # (goal, cell)
    value = np.zeros(is_goal.shape)
    for _ in range(horizon):
        # Reaching the goal ends the episode: no value after it.
        value = _best_noisy_action(np.where(is_goal, GOAL_REWARD, STEP_REWARD + value), nxt, epsilon)
    return float(value[1:, 0].mean())  # every goal but the start cell


@cache  # the report asks for it once per row
def room_tour_return(k: int, epsilon: float = 0.0, horizon: int = HORIZON) -> float:
    """
    The best expected return of an agent that sees only its current room and remembers what it
    saw, averaged over the goals: the best an R-PG or a BONN agent can do.

    Such an agent always knows its cell on the map (it sees its place in the room, and a pass
    through a door, even one the noise made, shows as a jump to the facing edge), and all it
    knows of the goal is which rooms it has seen without it, the goal being uniform over the
    cells of the others. The value is found exactly by finite-horizon value iteration over
    (cell, rooms seen); on entering an unseen room the goal is there with probability one over
    the number of unseen rooms, and from then on the agent knows the goal (the values of
    :func:`full_knowledge_return`). At ``epsilon = 0`` this is the best fixed tour of the rooms
    that walks to the goal once it is in sight.

    :param k: rooms per side.
    :param epsilon: probability that an action is replaced by a uniformly random one.
    :param horizon: the time limit.
    :return: the expected undiscounted return from the start, averaged over the goals.
    """
    env = RoomsEnv(k=k, epsilon=epsilon)
    nxt = env.next_cells
    n_cells, n_rooms = len(nxt), k * k
    room = np.array([(r // ROOM) * k + c // ROOM for r in range(env.size) for c in range(env.size)])
    sets = np.arange(1 << n_rooms)  # the rooms seen, as bits
    seen = (sets[:, None] >> room[None, :]) & 1 == 1  # (sets, cells): the cell's room is seen
    entered = sets[:, None] | (1 << room)[None, :]  # the rooms seen after landing on the cell
    unseen = n_rooms - np.array([bin(z).count("1") for z in sets])
    goal_here = 1.0 / np.maximum(unseen, 1)[:, None]  # P(goal in the room just entered)
    same_room = room[:, None] == room[None, :]  # (goal, cell)
    is_goal = np.eye(n_cells, dtype=bool)
    known = np.zeros((n_cells, n_cells))  # (goal, cell): the goal in sight
    search = np.zeros((len(sets), n_cells))  # (rooms seen, cell): the goal not found yet
    cells = np.arange(n_cells)
    for _ in range(horizon):
        landing_known = np.where(is_goal, GOAL_REWARD, STEP_REWARD + known)
        # Entering a room shows its goal, uniform over its cells, if it is there.
        found = (landing_known * same_room).sum(axis=0) / (ROOM * ROOM)
        new_room = goal_here * found + (1 - goal_here) * (STEP_REWARD + search[entered, cells])
        landing_search = np.where(seen, STEP_REWARD + search, new_room)
        known = _best_noisy_action(landing_known, nxt, epsilon)
        search = _best_noisy_action(landing_search, nxt, epsilon)
    # The start room is seen from the start: the goal is on one of its other cells, or further.
    first_room = [g for g in range(1, n_cells) if room[g] == room[0]]
    further = n_cells - ROOM * ROOM
    return float((known[first_room, 0].sum() + further * search[1 << room[0], 0]) / (n_cells - 1))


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

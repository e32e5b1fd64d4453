import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import DummyVecEnv

import sb3_bonn  # noqa: F401  (registers the environments)
from sb3_bonn import AcquisitionWrapper, ActionNoiseWrapper
from sb3_bonn.common.vec_env import AcquisitionVecEnv
from sb3_bonn.zoo import make_env_source
from sb3_bonn_envs import (
    CONFIGURATIONS,
    OracleMazeEnv,
    RoomsEnv,
    full_knowledge_return,
    maze_request_limit,
    room_tour_return,
    rooms_per_side,
)
from sb3_bonn_envs.maze import OracleMazeVectorEnv, bfs_distances, cell_kind, generate_maze, new_episode, plan, surroundings
from sb3_bonn_envs.rooms import DOOR, MOVES, ROOM

IDS = [c[0] for c in CONFIGURATIONS]
UP, DOWN, LEFT, RIGHT = range(4)


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_raw_and_wrapped(env_id: str) -> None:
    gym_check_env(gym.make(env_id).unwrapped, skip_render_check=True)
    sb3_check_env(gym.make(env_id), warn=False)
    low_level = ["surroundings"] if env_id.startswith("OracleMaze") else ["position"]
    for split in (None, low_level):
        sb3_check_env(AcquisitionWrapper(gym.make(env_id), 0.5, split), warn=False)


@pytest.mark.parametrize("env_id", IDS)
def test_seeded_episodes_are_identical(env_id: str) -> None:
    def episode(seed: int) -> list:
        env = gym.make(env_id, epsilon=0.3)
        obs, info = env.reset(seed=seed)
        actions = np.random.default_rng(0).integers(4, size=60)
        trace = [(obs, info["cell"], info["goal"])]
        for a in actions:
            obs, reward, terminated, truncated, info = env.step(a)
            trace.append((obs, info["cell"], reward, terminated))
            if terminated or truncated:
                break
        return trace

    def same(a, b) -> bool:
        if isinstance(a, dict):
            return all(np.array_equal(a[k], b[k]) for k in a)
        if isinstance(a, tuple):
            return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
        return a == b

    assert all(same(x, y) for x, y in zip(episode(3), episode(3), strict=True))
    assert not all(same(x, y) for x, y in zip(episode(3), episode(4), strict=False))


def test_rooms_doors_land_on_the_facing_cell() -> None:
    env = RoomsEnv(k=3)
    for i in range(3):
        for j in range(3):
            top, left = i * ROOM, j * ROOM
            if j < 2:  # right door, then back
                at = (top + DOOR, left + ROOM - 1)
                assert env.move(at, RIGHT) == (top + DOOR, left + ROOM)
                assert env.move(env.move(at, RIGHT), LEFT) == at
            if i < 2:  # down door
                at = (top + ROOM - 1, left + DOOR)
                assert env.move(at, DOWN) == (top + ROOM, left + DOOR)
            # Anywhere else along a wall the move is blocked.
            if j < 2:
                blocked = (top + DOOR - 1, left + ROOM - 1)
                assert env.move(blocked, RIGHT) == blocked
    # The outer walls have no door.
    assert env.move((0, 0), UP) == (0, 0)
    assert env.move((DOOR, 0), LEFT) == (DOOR, 0)


def test_rooms_every_cell_is_reachable() -> None:
    env = RoomsEnv(k=3)
    seen, frontier = {(0, 0)}, [(0, 0)]
    while frontier:
        cell = frontier.pop()
        for a in range(4):
            nxt = env.move(cell, a)
            if nxt not in seen:
                seen.add(nxt)
                frontier.append(nxt)
    assert len(seen) == 15 * 15


def test_rooms_observation_rewards_and_termination() -> None:
    env = RoomsEnv(k=2)
    for seed in range(30):
        obs, info = env.reset(seed=seed)
        assert info["cell"] == (0, 0)
        assert info["goal"] != (0, 0)
        assert obs["position"][0] == 1
        assert obs["position"].sum() == 1
        np.testing.assert_array_equal(obs["doors"], [0, 1, 0, 1])  # upper-left room: doors down and right
        same_room = (info["goal"][0] // ROOM, info["goal"][1] // ROOM) == (0, 0)
        assert obs["goal"].sum() == int(same_room)
        if same_room:
            gr, gc = info["goal"][0] % ROOM, info["goal"][1] % ROOM
            assert obs["goal"][gr * ROOM + gc] == 1
    # Walk to a known goal: -1 per step, +20 on arrival, which terminates.
    env.reset(seed=0)
    env.goal = (0, 2)
    _, r1, t1, _, _ = env.step(RIGHT)
    _, r2, t2, _, info = env.step(RIGHT)
    assert (r1, t1, r2, t2) == (-1.0, False, 20.0, True)
    # Goal bits appear when entering the goal's room, and only then.
    env.reset(seed=0)
    env.goal = (DOOR, ROOM + 3)
    env.cell = (DOOR, ROOM - 1)
    assert env._obs()["goal"].sum() == 0
    obs, *_ = env.step(RIGHT)
    assert obs["goal"][DOOR * ROOM + 0] == 0
    assert obs["goal"][DOOR * ROOM + 3] == 1
    np.testing.assert_array_equal(obs["doors"], [0, 1, 1, 0])
    assert gym.make("Rooms3x3-v0").spec.max_episode_steps == 300


def test_rooms_render() -> None:
    env = RoomsEnv(k=2, render_mode="ansi")
    env.reset(seed=0)
    env.cell, env.goal = (1, 7), (8, 3)  # row 1 of the upper-right room; row 3 of the lower-left
    # Drawn by hand: 2 x 2 rooms of 5 x 5 cells, walls between them, a door at each wall's midpoint.
    assert env.render() == (
        "#############\n"
        "#.....#.....#\n"
        "#.....#..A..#\n"
        "#...........#\n"
        "#.....#.....#\n"
        "#.....#.....#\n"
        "###.#####.###\n"
        "#.....#.....#\n"
        "#.....#.....#\n"
        "#...........#\n"
        "#...G.#.....#\n"
        "#.....#.....#\n"
        "#############\n"
    )
    env.goal = env.cell
    assert env.render().count("G") == 0  # the agent is drawn over the goal
    image = RoomsEnv(k=2, render_mode="rgb_array")
    image.reset(seed=0)
    assert image.render().shape[2] == 3


def test_rooms_infos_goals_and_bad_actions() -> None:
    env = RoomsEnv(k=2)
    obs, info = env.reset(seed=0)
    assert info == {"cell": (0, 0), "room": (0, 0), "goal": env.goal, "action_replaced": False}
    assert all(obs[key].dtype == env.observation_space[key].dtype for key in obs)  # int8, as SB3's buffers hold them
    env.cell = (DOOR, ROOM - 1)
    _, _, _, _, info = env.step(RIGHT)
    assert (info["cell"], info["room"]) == ((DOOR, ROOM), (0, 1))
    for bad in (4, -1, 1.5):
        with pytest.raises(ValueError, match=f"invalid action {bad}"):
            env.step(bad)
    # The goal is uniform over every cell but the start (cell 0): each of the 24 others is drawn.
    one = RoomsEnv(k=1)
    rng = np.random.default_rng(0)
    assert {one.draw_goal(rng) for _ in range(2000)} == set(range(1, ROOM * ROOM))


def test_maze_is_perfect_and_the_instruction_is_a_shortest_path() -> None:
    rng = np.random.default_rng(0)
    for size in (2, 4, 7):
        walls = generate_maze(size, rng)
        free = np.argwhere(~walls)
        assert len(free) == 2 * size * size - 1  # a spanning tree: n rooms and n - 1 passages
        edges = sum(not walls[r + dr, c + dc] for r, c in free for dr, dc in MOVES) // 2
        assert edges == len(free) - 1  # connected with n - 1 edges: no loop
        assert (bfs_distances(walls, tuple(free[0]))[~walls] >= 0).all()
    env = OracleMazeEnv(size=6)
    for seed in range(10):
        obs, info = env.reset(seed=seed)
        distance = bfs_distances(env.walls, env.goal)[env.cell]
        steps, done = 0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(int(np.argmax(obs["instruction"])))
            steps, done = steps + 1, terminated or truncated
        assert terminated
        assert steps == distance
        assert reward == 20.0
        assert info["planner_calls"] == distance  # one plan per step before the goal
    with pytest.raises(ValueError, match="too small"):
        OracleMazeEnv(size=1)


def test_maze_surroundings() -> None:
    env = OracleMazeEnv(size=3)
    obs, info = env.reset(seed=1)
    r, c = info["cell"]
    np.testing.assert_array_equal(obs["surroundings"][:9], env.walls[r - 1 : r + 2, c - 1 : c + 2].ravel())
    assert obs["surroundings"][4] == 0  # the agent stands on a free cell
    assert obs["instruction"].sum() == 1
    assert plan(env.walls, env.cell, env.goal) == int(np.argmax(obs["instruction"]))


class Recorder(gym.Env):
    """Four actions, and a record of the ones the environment is given."""

    observation_space = gym.spaces.Box(0.0, 1.0, (1,), dtype=np.float32)
    action_space = gym.spaces.Discrete(4)

    def __init__(self) -> None:
        self.received: list[int] = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action):
        self.received.append(int(action))
        return np.zeros(1, dtype=np.float32), 0.0, False, False, {}


def test_action_noise_reaches_the_environment() -> None:
    # A replaced action is drawn from all 4, so the environment gets another one 3/4 of the times.
    n, epsilon = 4000, 0.25
    env = ActionNoiseWrapper(Recorder(), epsilon)
    env.reset(seed=0)
    chosen = [i % 4 for i in range(n)]
    replaced = [env.step(a)[4]["action_replaced"] for a in chosen]
    received = env.unwrapped.received
    assert all(r == a for r, a, rep in zip(received, chosen, replaced, strict=True) if not rep)
    other = np.mean([r != a for r, a in zip(received, chosen, strict=True)])
    assert abs(other - 0.75 * epsilon) < 4 * np.sqrt(0.75 * epsilon * (1 - 0.75 * epsilon) / n)


class Shifted(Recorder):
    """:class:`Recorder` with three actions numbered from -1 (``Discrete(3, start=-1)``)."""

    action_space = gym.spaces.Discrete(3, start=-1)


def test_action_noise_keeps_a_discrete_space_that_starts_elsewhere() -> None:
    quiet, loud = ActionNoiseWrapper(Shifted(), 0.0), ActionNoiseWrapper(Shifted(), 1.0)
    quiet.reset(seed=0)
    loud.reset(seed=0)
    for action in (-1, 0, 1, 1, -1):
        quiet.step(action)
        loud.step(0)
    assert quiet.unwrapped.received == [-1, 0, 1, 1, -1]
    for _ in range(100):
        loud.step(0)
    assert set(loud.unwrapped.received) == {-1, 0, 1}  # drawn from the whole space, not from 0..2


def test_a_joint_action_reaches_a_space_that_starts_elsewhere_from_its_start() -> None:
    # The joint action's a counts from 0, as MultiDiscrete([2, 3]) does; the environment gets a + start,
    # and the next x the one-hot of a.
    single = AcquisitionWrapper(Shifted(), 0.5)
    batched = AcquisitionVecEnv(DummyVecEnv([Shifted, Shifted]), 0.5)
    assert single.action_space == batched.action_space == gym.spaces.MultiDiscrete([2, 3])
    single.reset(seed=0)
    batched.reset()
    for a in (0, 2, 1):
        x = single.step(np.array([0, a]))[0]["x"]
        np.testing.assert_array_equal(x[-3:], np.eye(3)[a])
        np.testing.assert_array_equal(batched.step(np.array([[0, a], [1, 2 - a]]))[0]["x"][:, -3:], np.eye(3)[[a, 2 - a]])
    assert single.unwrapped.received == [-1, 1, 0]
    assert [env.unwrapped.received for env in batched.envs] == [[-1, 1, 0], [1, -1, 0]]


@pytest.mark.parametrize("epsilon", [0.1, 0.25])
def test_action_noise_rate(epsilon: float) -> None:
    n = 4000
    for env in (ActionNoiseWrapper(gym.make("CartPole-v0"), epsilon), RoomsEnv(k=2, epsilon=epsilon)):
        env.reset(seed=0)
        replaced = 0
        for _ in range(n):
            _, _, terminated, truncated, info = env.step(0)
            replaced += info["action_replaced"]
            if terminated or truncated:
                env.reset()
        tolerance = 4 * np.sqrt(epsilon * (1 - epsilon) / n)
        assert abs(replaced / n - epsilon) < tolerance


def test_noise_reaches_every_environment_through_the_cli_source() -> None:
    rooms = make_env_source("Rooms2x2-v0", 0.25)()
    assert rooms.unwrapped.epsilon == 0.25
    cartpole = make_env_source("CartPole-v0", 0.25)()
    assert isinstance(cartpole, ActionNoiseWrapper)
    assert not isinstance(make_env_source("CartPole-v0", 0.0)(), ActionNoiseWrapper)
    # ...and their batched forms take it too.
    assert make_env_source("Rooms2x2-v0", 0.25).batched(2).epsilon == 0.25
    assert make_env_source("CartPole-v0", 0.25).batched(2).epsilon == 0.25


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: RoomsEnv(k=0), "k is the number"),
        (lambda: RoomsEnv(k=2, epsilon=1.5), "epsilon"),
        (lambda: OracleMazeEnv(size=3, epsilon=-0.1), "epsilon"),
        (lambda: ActionNoiseWrapper(gym.make("CartPole-v0"), 2.0), "epsilon"),
        (lambda: gym.make("Rooms-v0", k=0), "k is the number"),
    ],
)
def test_bad_input(build, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        build()


def test_limits() -> None:
    # k = 1: one room, start in a corner; the mean over the 24 goals of 21 - Manhattan distance.
    distances = [r + c for r in range(ROOM) for c in range(ROOM) if (r, c) != (0, 0)]
    assert full_knowledge_return(1) == pytest.approx(21 - np.mean(distances))
    assert room_tour_return(1) == pytest.approx(21 - np.mean(distances))
    # With noise the known-map agent does worse, and seeing one room is worse than the map.
    assert full_knowledge_return(2, epsilon=0.25) < full_knowledge_return(2)
    for k in (2, 3):
        assert room_tour_return(k) < full_knowledge_return(k)
        assert room_tour_return(k, epsilon=0.25) < min(room_tour_return(k), full_knowledge_return(k, epsilon=0.25))
    # One room: seeing it is knowing the map, with noise too.
    assert room_tour_return(1, epsilon=0.25) == pytest.approx(full_knowledge_return(1, epsilon=0.25))
    # At epsilon 0 the value iteration finds what an exhaustive search over the tours of the rooms
    # found (8.4747 = 21 - 1240/99 on 2 x 2 rooms; -4.1786 = 21 - 5640/224 on 3 x 3).
    assert room_tour_return(2) == pytest.approx(21 - 1240 / 99, abs=1e-9)
    assert room_tour_return(3) == pytest.approx(21 - 5640 / 224, abs=1e-9)
    assert room_tour_return(3, epsilon=0.25) == pytest.approx(-13.36, abs=0.01)


def test_maze_request_limit() -> None:
    # 2 x 2 rooms have no junction: the minimal asker asks at most once, at a start with two ways out.
    small = maze_request_limit(size=2, episodes=50)
    assert small["share_at_junctions"] == 0.0
    assert 0.0 < small["requests_per_step"] <= 1 / 2  # one request, then at least 2 steps to the next room
    # The default maze leaves room for the maze's targets (benchmarks/README.md): <= 30% of steps, >= 70% at junctions.
    limit = maze_request_limit(size=5, episodes=300)
    assert limit["requests_per_step"] < 0.3
    assert limit["share_at_junctions"] > 0.7


def test_rooms_per_side_reads_the_registered_k_and_refuses_other_environments() -> None:
    assert [rooms_per_side(i) for i in ("Rooms2x2-v0", "Rooms3x3-v0", "Rooms-v0")] == [2, 3, 3]
    for env_id in ("OracleMaze-v0", "CartPole-v1"):
        with pytest.raises(ValueError, match="not a rooms environment"):
            rooms_per_side(env_id)


# ---------------------------------------------------------------- literal, hand-drawn facts
# The 2 x 2 rooms, rows and columns 0-9: the walls between the rooms run between rows 4 | 5 and
# columns 4 | 5, with one door in each, at the wall's midpoint (row or column 2 or 7).
ROOMS_2X2_DOORS = {  # the only moves across an internal wall, both ways
    ((2, 4), RIGHT): (2, 5),
    ((2, 5), LEFT): (2, 4),
    ((7, 4), RIGHT): (7, 5),
    ((7, 5), LEFT): (7, 4),
    ((4, 2), DOWN): (5, 2),
    ((5, 2), UP): (4, 2),
    ((4, 7), DOWN): (5, 7),
    ((5, 7), UP): (4, 7),
}


def test_rooms_walls_and_doors_by_cell_coordinates() -> None:
    env = RoomsEnv(k=2)
    # The vertical wall between columns 4 and 5: blocked on every row but the doors' 2 and 7.
    for row in range(10):
        for cell, action, other in (((row, 4), RIGHT, (row, 5)), ((row, 5), LEFT, (row, 4))):
            expected = other if row in (2, 7) else cell
            assert env.move(cell, action) == expected, (cell, action)
    # The horizontal wall between rows 4 and 5: blocked on every column but 2 and 7.
    for col in range(10):
        for cell, action, other in (((4, col), DOWN, (5, col)), ((5, col), UP, (4, col))):
            expected = other if col in (2, 7) else cell
            assert env.move(cell, action) == expected, (cell, action)
    # Inside a room every move is free, at the outer walls every move out is blocked.
    assert [env.move((1, 1), a) for a in range(4)] == [(0, 1), (2, 1), (1, 0), (1, 2)]
    assert [env.move((6, 8), a) for a in range(4)] == [(5, 8), (7, 8), (6, 7), (6, 9)]
    assert env.move((0, 3), UP) == (0, 3)
    assert env.move((9, 9), DOWN) == (9, 9)
    assert env.move((3, 0), LEFT) == (3, 0)
    assert env.move((8, 9), RIGHT) == (8, 9)
    # Every move from every cell, against the list of doors: 400 literal facts.
    crossings = 0
    for r in range(10):
        for c in range(10):
            for a, (dr, dc) in enumerate([(-1, 0), (1, 0), (0, -1), (0, 1)]):
                target = (r + dr, c + dc)
                outside = not (0 <= target[0] < 10 and 0 <= target[1] < 10)
                crosses = not outside and ((target[0] >= 5) != (r >= 5) or (target[1] >= 5) != (c >= 5))
                if outside:
                    expected = (r, c)
                elif crosses:
                    expected = ROOMS_2X2_DOORS.get(((r, c), a), (r, c))
                    crossings += ((r, c), a) in ROOMS_2X2_DOORS
                else:
                    expected = target
                assert env.move((r, c), a) == expected, ((r, c), a)
                # ...and the step takes the same way.
                env.reset(seed=0)
                env.cell, env.goal = (r, c), (0, 0) if (r, c) != (0, 0) else (9, 9)
                env.step(a)
                assert env.cell == expected
    assert crossings == 8


def test_rooms_doors_observation_by_room() -> None:
    # 3 x 3 rooms: (up, down, left, right) doors of each room, drawn by hand.
    env = RoomsEnv(k=3)
    doors = {(0, 0): [0, 1, 0, 1], (0, 1): [0, 1, 1, 1], (0, 2): [0, 1, 1, 0],
             (1, 0): [1, 1, 0, 1], (1, 1): [1, 1, 1, 1], (1, 2): [1, 1, 1, 0],
             (2, 0): [1, 0, 0, 1], (2, 1): [1, 0, 1, 1], (2, 2): [1, 0, 1, 0]}  # fmt: skip
    for (i, j), expected in doors.items():
        env.reset(seed=0)
        env.cell = (5 * i + 1, 5 * j + 3)
        np.testing.assert_array_equal(env._obs()["doors"], expected)
        assert env._obs()["position"].tolist() == [int(k == 8) for k in range(25)]  # row 1, column 3 of the room


def test_rooms_time_limit_at_exactly_300_steps() -> None:
    env = gym.make("Rooms2x2-v0")
    env.reset(seed=0)
    env.unwrapped.goal = (9, 9)
    for step in range(1, 301):
        _, reward, terminated, truncated, _ = env.step(UP)  # into the outer wall: never the goal
        assert (reward, terminated) == (-1.0, False)
        assert truncated == (step == 300), step


# A maze of 3 x 3 rooms drawn by hand (a perfect maze: 9 rooms, 8 passages, 17 free cells),
# with junctions at (3, 1) (3 ways) and (3, 3) (4 ways).
HAND_MAZE = """
#######
#.#...#
#.#.###
#.....#
#.#.#.#
#.#.#.#
#######
"""
HAND_WALLS = np.array([[ch == "#" for ch in line] for line in HAND_MAZE.strip().splitlines()])
# The distance of each free cell to the goal (1, 5), counted by hand along the corridors.
HAND_DISTANCES = {
    (1, 5): 0, (1, 4): 1, (1, 3): 2, (2, 3): 3, (3, 3): 4, (3, 2): 5, (3, 4): 5, (4, 3): 5,
    (3, 1): 6, (3, 5): 6, (5, 3): 6, (2, 1): 7, (4, 1): 7, (4, 5): 7, (1, 1): 8, (5, 1): 8, (5, 5): 8,
}  # fmt: skip


def hand_maze_env(
    monkeypatch: pytest.MonkeyPatch, start: tuple[int, int], epsilon: float = 0.0, render_mode: str | None = None
) -> OracleMazeEnv:
    """The oracle maze on the hand-drawn map, reset to an episode from ``start`` to the goal (1, 5)."""
    import sb3_bonn_envs.maze as maze

    monkeypatch.setattr(maze, "generate_maze", lambda size, rng: HAND_WALLS.copy())
    env = OracleMazeEnv(size=3, epsilon=epsilon, render_mode=render_mode)
    for seed in range(5000):  # the episode whose start and goal the generator drew are these
        _, info = env.reset(seed=seed)
        if (info["cell"], info["goal"]) == (start, (1, 5)):
            return env
    raise AssertionError("no seed gives this start and goal")


def test_the_hand_drawn_maze_is_what_the_environment_reads(monkeypatch: pytest.MonkeyPatch) -> None:
    env = hand_maze_env(monkeypatch, (5, 1))
    assert int((~env.walls).sum()) == 17 == len(HAND_DISTANCES)
    assert {tuple(c) for c in np.argwhere(~env.walls)} == set(HAND_DISTANCES)
    assert [env.is_junction(c) for c in ((3, 1), (3, 3), (3, 5), (2, 3), (5, 1))] == [True, True, False, False, False]
    # The distances the planner reads its instructions from are the hand-counted ones, -1 on the walls.
    assert {c: int(env.distances[c]) for c in HAND_DISTANCES} == HAND_DISTANCES
    assert (env.distances[env.walls] == -1).all()
    # The surroundings of the start (5, 1): walls all around but above.
    obs = env._obs()
    assert obs["surroundings"][:9].tolist() == [1, 0, 1, 1, 0, 1, 1, 1, 1]
    assert obs["surroundings"][9:].tolist() == [0] * 9  # the goal is far
    # Next to the goal: from (2, 3) the goal (1, 4) is up and to the right, the third of the nine cells.
    near = surroundings(HAND_WALLS[None], np.array([[2, 3]]), np.array([[1, 4]]))[0]
    assert near[:9].tolist() == [1, 0, 0, 1, 0, 1, 0, 0, 0]  # rows 1-3, columns 2-4 of the map
    assert near[9:].tolist() == [0, 0, 1, 0, 0, 0, 0, 0, 0]
    # What each cell is to a walker, by hand: corridors up-down and left-right, a bend, dead ends.
    kinds = {(3, 1): "junction", (4, 1): "corridor", (3, 2): "corridor", (1, 3): "bend", (5, 1): "dead end"}
    assert {c: cell_kind(HAND_WALLS, c) for c in kinds} == kinds


def test_the_hand_drawn_maze_rendered(monkeypatch: pytest.MonkeyPatch) -> None:
    env = hand_maze_env(monkeypatch, (5, 1), render_mode="ansi")
    assert env.render() == "#######\n#.#..G#\n#.#.###\n#.....#\n#.#.#.#\n#A#.#.#\n#######\n"
    assert OracleMazeEnv(size=3).render() is None
    assert OracleMazeEnv(size=3, render_mode="rgb_array").render().shape[2] == 3


def test_maze_episodes_settings_and_defaults() -> None:
    # Start and goal are two different rooms (odd coordinates), drawn without replacement.
    rng = np.random.default_rng(0)
    for _ in range(200):
        walls, start, goal = new_episode(2, rng)
        assert start != goal
        assert all(v % 2 == 1 for v in (*start, *goal))
        assert not walls[start]
        assert not walls[goal]
    assert OracleMazeEnv(size=3, max_steps=7).max_steps == 7
    assert OracleMazeEnv(size=3, max_steps=1).max_steps == 1
    with pytest.raises(ValueError, match="max_steps must be >= 1"):
        OracleMazeEnv(size=3, max_steps=0)
    batched = OracleMazeVectorEnv(2, size=3, max_steps=7, max_episode_steps=9)
    assert (batched.maze.max_steps, batched.max_episode_steps) == (7, 9)
    default = OracleMazeVectorEnv()
    assert (default.num_envs, default.maze.size, default.epsilon, default.lazy) == (1, 5, 0.0, False)


def test_the_instruction_follows_the_known_shortest_path(monkeypatch: pytest.MonkeyPatch) -> None:
    # From (5, 1) to (1, 5): up 2, right 2 through the junction (3, 3), up 2, right 2.
    env = hand_maze_env(monkeypatch, (5, 1))
    path = [UP, UP, RIGHT, RIGHT, UP, UP, RIGHT, RIGHT]
    obs = env._obs()
    for step, expected in enumerate(path, start=1):
        assert int(np.argmax(obs["instruction"])) == expected
        obs, reward, terminated, truncated, info = env.step(expected)
        assert terminated == (step == len(path))
    assert (reward, truncated, info["cell"]) == (20.0, False, (1, 5))
    assert obs["instruction"].sum() == 0  # no instruction at the goal


def test_the_instruction_under_noise_leads_one_step_closer(monkeypatch: pytest.MonkeyPatch) -> None:
    # Pushed about by the action noise, the agent is always told the move that brings it one cell
    # closer to the goal by the hand-counted distances, and the instructions bring it there.
    env = hand_maze_env(monkeypatch, (5, 5), epsilon=0.5)
    obs, cell, replaced, steps = env._obs(), (5, 5), 0, 0
    terminated = False
    while not terminated:
        action = int(np.argmax(obs["instruction"]))
        dr, dc = MOVES[action]
        assert HAND_DISTANCES[(cell[0] + int(dr), cell[1] + int(dc))] == HAND_DISTANCES[cell] - 1
        obs, _, terminated, truncated, info = env.step(action)
        cell, steps = info["cell"], steps + 1
        replaced += info["action_replaced"]
        assert not truncated
    assert cell == (1, 5)
    assert replaced > 0
    assert steps > HAND_DISTANCES[(5, 5)]


def test_the_maze_time_limit_at_exactly_its_step(monkeypatch: pytest.MonkeyPatch) -> None:
    assert OracleMazeEnv(size=5).max_steps == 196  # 4 x (25 rooms + 24 passages)
    assert OracleMazeEnv(size=3).max_steps == 68
    env = hand_maze_env(monkeypatch, (5, 1))
    env.max_steps = 5
    for step in range(1, 6):
        _, _, terminated, truncated, _ = env.step(DOWN)  # into the wall below the start
        assert not terminated
        assert truncated == (step == 5), step
    # Reaching the goal on the last allowed step terminates, it does not truncate.
    env = hand_maze_env(monkeypatch, (5, 1))
    env.max_steps = 8
    for action in [UP, UP, RIGHT, RIGHT, UP, UP, RIGHT, RIGHT]:
        _, _, terminated, truncated, _ = env.step(action)
    assert (terminated, truncated) == (True, False)

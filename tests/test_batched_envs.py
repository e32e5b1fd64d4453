"""The batched environments against gymnasium's SyncVectorEnv of their single environments."""

import functools
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import sb3_bonn  # noqa: F401  (registers the environments)
from sb3_bonn.zoo import make_env_source
from sb3_bonn_envs import (
    BATCHED,
    CONFIGURATIONS,
    CartPoleVectorEnv,
    OracleMazeVectorEnv,
    RoomsVectorEnv,
    make_batched,
)
from sb3_bonn_envs.maze import bfs_distances, generate_maze, next_action, next_actions
from sb3_bonn_envs.rooms import MOVES, RoomsEnv
from sb3_bonn_envs.vector import add_infos, object_array

ACTION_SEED = 1234  # the generator of the actions both sides are given
# id, copies, steps: enough for several ends of episodes, terminations and time limits alike.
CASES = [("Rooms2x2-v0", 5, 700), ("OracleMaze-v0", 5, 500), ("CartPole-v0", 6, 500), ("CartPole-v1", 4, 1100)]


def sync_env(env_id: str, num_envs: int, epsilon: float) -> gym.vector.VectorEnv:
    """The reference: gymnasium's SyncVectorEnv of the single environment (its noise as training has it), SAME_STEP."""
    source = make_env_source(env_id, epsilon)
    make = functools.partial(gym.make, source) if isinstance(source, str) else source
    return gym.vector.SyncVectorEnv([make] * num_envs, autoreset_mode=AutoresetMode.SAME_STEP)


def assert_same(a: Any, b: Any, where: str = "") -> None:
    """Equal values of the same types, dtypes and shapes, through dicts, tuples and object arrays."""
    assert type(a) is type(b), f"{where}: {type(a)} != {type(b)}"
    if isinstance(a, dict):
        assert a.keys() == b.keys(), f"{where}: keys {sorted(a)} != {sorted(b)}"
        for key in a:
            assert_same(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert (a.dtype, a.shape) == (b.dtype, b.shape), f"{where}: {a.dtype}{a.shape} != {b.dtype}{b.shape}"
        if a.dtype == object:
            for i, (x, y) in enumerate(zip(a, b, strict=True)):
                assert_same(x, y, f"{where}[{i}]")
        else:
            assert np.array_equal(a, b), f"{where}: {a} != {b}"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def actions_for(env_id: str, obs: Any, rng: np.random.Generator) -> np.ndarray:
    """
    Random actions; in half the copies of CartPole the pole balanced, so that episodes reach the
    time limit, and in half the copies of the maze the planner's instruction half of the time, so
    that episodes reach the goal.
    """
    if env_id.startswith("Rooms"):
        return rng.integers(4, size=len(obs["position"]))
    if env_id.startswith("OracleMaze"):
        random = rng.integers(4, size=len(obs["instruction"]))
        guided = (np.arange(len(random)) % 2 == 0) & (rng.random(len(random)) < 0.5)
        return np.where(guided, obs["instruction"].argmax(axis=1), random)
    random = rng.integers(2, size=len(obs))
    balance = (obs[:, 2] + 0.5 * obs[:, 3] + 0.05 * obs[:, 0] + 0.2 * obs[:, 1] > 0).astype(np.int64)
    return np.where(np.arange(len(obs)) % 2 == 0, balance, random)


def run_both(env_id: str, reference: gym.vector.VectorEnv, batched: gym.vector.VectorEnv, steps: int) -> dict[str, int]:
    """Reset both on the same seeds, step both with the same actions, and assert every return the same."""
    seeds = [7 + 3 * i for i in range(reference.num_envs)]
    expected, got = reference.reset(seed=seeds), batched.reset(seed=seeds)
    assert_same(expected, got, "reset")
    rng = np.random.default_rng(ACTION_SEED)
    ends = {"terminated": 0, "truncated": 0, "replaced": 0}
    for t in range(steps):
        actions = actions_for(env_id, expected[0], rng)
        expected, got = reference.step(actions), batched.step(actions)
        assert_same(expected, got, f"step {t}")
        ends["terminated"] += int(expected[2].sum())
        ends["truncated"] += int(expected[3].sum())
        ends["replaced"] += int(expected[4].get("action_replaced", np.zeros(1)).sum())
    return ends


@pytest.mark.parametrize("epsilon", [0.0, 0.25])
@pytest.mark.parametrize(("env_id", "num_envs", "steps"), CASES)
def test_batched_equals_sync_vector_env_step_for_step(env_id: str, num_envs: int, steps: int, epsilon: float) -> None:
    reference, batched = sync_env(env_id, num_envs, epsilon), make_batched(env_id, num_envs, epsilon=epsilon)
    assert batched is not None
    assert batched.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert (batched.single_observation_space, batched.single_action_space) == (
        reference.single_observation_space,
        reference.single_action_space,
    )
    assert (batched.observation_space, batched.action_space) == (reference.observation_space, reference.action_space)
    ends = run_both(env_id, reference, batched, steps)
    # The run crossed what it is meant to check: both ends of an episode, and noise only with epsilon.
    assert ends["terminated"] >= 3, ends
    assert ends["truncated"] >= 2, ends
    assert (ends["replaced"] > 0) == (epsilon > 0), ends


def test_cartpole_sutton_barto_reward() -> None:
    make = functools.partial(gym.make, "CartPole-v0", sutton_barto_reward=True)
    reference = gym.vector.SyncVectorEnv([make] * 4, autoreset_mode=AutoresetMode.SAME_STEP)
    ends = run_both("CartPole-v0", reference, make_batched("CartPole-v0", 4, sutton_barto_reward=True), 450)
    assert ends["terminated"] >= 3, ends
    assert ends["truncated"] >= 2, ends


def test_one_seed_means_consecutive_seeds_and_none_continues() -> None:
    one, listed = RoomsVectorEnv(3, k=2), RoomsVectorEnv(3, k=2)
    assert_same(one.reset(seed=5), listed.reset(seed=[5, 6, 7]))
    assert one.np_random_seed == (5, 6, 7)
    single = gym.make("Rooms2x2-v0")
    single.reset(seed=6)
    obs, info = single.reset()  # no seed: the generator goes on
    batched_obs, batched_info = one.reset()
    assert_same(obs, {key: value[1] for key, value in batched_obs.items()})
    assert info["goal"] == batched_info["goal"][1]


def test_reset_mask_resets_only_those_copies() -> None:
    env = OracleMazeVectorEnv(3)
    obs, _ = env.reset(seed=0)
    obs2, info = env.reset(seed=[None, 11, None], options={"reset_mask": np.array([False, True, False])})
    single = gym.make("OracleMaze-v0")
    first, _ = single.reset(seed=11)
    assert_same(first, {key: value[1] for key, value in obs2.items()})
    for key in obs:
        assert np.array_equal(obs[key][[0, 2]], obs2[key][[0, 2]])
    assert info["_cell"].tolist() == [False, True, False]


def test_infos_are_laid_out_as_add_info_lays_them() -> None:
    # Two copies with an int and a tuple each, one copy with a bool: zeros or None elsewhere, and masks.
    infos = add_infos({}, {"n": np.array([3, 4]), "cell": object_array([(1, 2), (3, 4)])}, np.array([0, 2]), 3)
    add_infos(infos, {"flag": np.array([True])}, np.array([1]), 3)
    env = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v0")] * 3)
    expected: dict = {}
    for i, info in [(0, {"n": 3, "cell": (1, 2)}), (2, {"n": 4, "cell": (3, 4)}), (1, {"flag": True})]:
        expected = env._add_info(expected, info, i)
    assert_same(expected, infos)
    assert add_infos({}, {"n": np.array([], dtype=np.int64)}, np.array([], dtype=np.int64), 3) == {}


@pytest.mark.parametrize(
    ("env", "bad", "error"),
    [
        (RoomsVectorEnv(3), np.array([0, 1]), "shape"),
        (RoomsVectorEnv(3), np.array([0, 1, 4]), r"in \[0, 4\)"),
        (OracleMazeVectorEnv(2), np.array([-1, 0]), r"in \[0, 4\)"),
        (CartPoleVectorEnv(2), np.array([0.0, 1.0]), "integers"),
        (CartPoleVectorEnv(2), np.array([[0, 1]]), "shape"),
        (CartPoleVectorEnv(2), np.array([2, 0]), r"in \[0, 2\)"),
    ],
)
def test_bad_actions_raise_before_anything_moves(env: gym.vector.VectorEnv, bad: np.ndarray, error: str) -> None:
    obs, _ = env.reset(seed=0)
    with pytest.raises((ValueError, TypeError), match=error):
        env.step(bad)
    assert_same(obs, env._observe(slice(None)))


def test_bad_settings_raise() -> None:
    with pytest.raises(ValueError, match="num_envs"):
        RoomsVectorEnv(0)
    with pytest.raises(ValueError, match="epsilon"):
        CartPoleVectorEnv(2, epsilon=1.5)
    for batched in (OracleMazeVectorEnv, RoomsVectorEnv, CartPoleVectorEnv):
        with pytest.raises(ValueError, match="render_mode"):
            batched(2, render_mode="rgb_array")
    with pytest.raises(ValueError, match="one per copy"):
        RoomsVectorEnv(2).reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="seeds must be"):
        RoomsVectorEnv(2).reset(seed=[1, -2])
    with pytest.raises(RuntimeError, match="reset"):
        RoomsVectorEnv(2).step(np.array([0, 0]))


@pytest.mark.parametrize("env_id", [c[0] for c in CONFIGURATIONS])
def test_make_vec_with_the_vector_entry_point_gives_ours(env_id: str) -> None:
    env = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point", epsilon=0.1)
    expected = OracleMazeVectorEnv if env_id.startswith("OracleMaze") else RoomsVectorEnv
    assert type(env) is expected
    assert (env.num_envs, env.epsilon) == (4, 0.1)
    assert env.max_episode_steps == gym.spec(env_id).max_episode_steps
    if expected is RoomsVectorEnv:
        assert env.rooms.k == gym.make(env_id).unwrapped.k


def test_the_batched_rooms_defaults_are_the_single_rooms() -> None:
    env, single = RoomsVectorEnv(), RoomsEnv()
    assert (env.num_envs, env.rooms.k, env.epsilon, env.max_episode_steps) == (1, single.k, single.epsilon, 300)
    assert env.render_mode is None


def test_make_batched_covers_cartpole_and_not_lunar_lander() -> None:
    assert set(BATCHED) == {"CartPole-v0", "CartPole-v1", *(c[0] for c in CONFIGURATIONS)}
    v0, v1 = make_batched("CartPole-v0", 8), make_batched("CartPole-v1", 8)
    assert isinstance(v0, CartPoleVectorEnv)
    assert (v0.max_episode_steps, v1.max_episode_steps) == (200, 500)
    assert make_batched("CartPole-v0", 8, max_episode_steps=50).max_episode_steps == 50
    assert v0.spec.id == "CartPole-v0"
    assert make_batched("LunarLander-v3", 8) is None


def test_next_actions_take_the_nearest_neighbour_lowest_action_on_a_tie() -> None:
    # A hand-made distance map: from (2, 2), up and right are both 1 away from the goal, left is a wall.
    distances = np.full((1, 5, 5), -1)
    distances[0, 1, 2], distances[0, 3, 2], distances[0, 2, 3] = 1, 2, 1
    assert next_actions(distances, np.array([2]), np.array([2])).tolist() == [0]  # up (0) before right (3)
    distances[0, 1, 2] = 3
    assert next_actions(distances, np.array([2]), np.array([2])).tolist() == [3]
    # On a real maze each action read leads one step nearer the goal, from every free cell.
    walls = generate_maze(4, np.random.default_rng(3))
    free = np.array([cell for cell in np.argwhere(~walls) if tuple(cell) != (1, 1)])
    dist = bfs_distances(walls, (1, 1))
    actions = next_actions(np.repeat(dist[None], len(free), axis=0), free[:, 0], free[:, 1])
    after = free + MOVES[actions]
    assert np.array_equal(dist[after[:, 0], after[:, 1]], dist[free[:, 0], free[:, 1]] - 1)
    assert [next_action(dist, tuple(cell)) for cell in free] == actions.tolist()

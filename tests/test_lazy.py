"""Lazy y: an environment that computes y only on the steps that acquire (the lazy oracle maze)."""

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

import sb3_bonn_envs.maze as maze_module
from sb3_bonn import BONN, RPG, AcquisitionWrapper, evaluate
from sb3_bonn.common.acquisition import LazyObservation
from sb3_bonn.common.vec_env import AcquisitionVecEnv, EnvMaker, GymnasiumVecEnv
from sb3_bonn_envs import OracleMazeEnv, OracleMazeVectorEnv, make_batched

SMALL = {"size": 3}  # 17 free cells, episodes of at most 68 steps
FAST = {"n_envs": 4, "n_episodes": 4, "learning_rate": 0.01, "seed": 3}


def maker(lazy: bool) -> EnvMaker:
    return EnvMaker("OracleMaze-v0", env_kwargs={**SMALL, "lazy": lazy})


class PlannerCalls:
    """Counts the planner's readings (``instructions``) by the rows they are made for."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.rows = 0
        self.calls = 0
        original = maze_module.instructions

        def counted(distances: np.ndarray, cells: np.ndarray, goals: np.ndarray) -> Any:
            self.rows += len(cells)
            self.calls += 1
            return original(distances, cells, goals)

        monkeypatch.setattr(maze_module, "instructions", counted)


class AcquisitionsMatchPlannerCalls(BaseCallback):
    """At every training step: the planner ran for the copies whose sigma is 1 and no other; at
    every episode's end, ``info["planner_calls"]`` is the episode's acquisitions."""

    def __init__(self, planner: PlannerCalls) -> None:
        super().__init__()
        self.planner = planner
        self.seen = 0
        self.acquisitions = 0
        self.episodes = 0
        self.running: np.ndarray | None = None

    def _on_step(self) -> bool:
        sigma = self.locals["actions"][:, 0]
        self.acquisitions += int(sigma.sum())
        assert self.planner.rows - self.seen == sigma.sum()
        self.seen = self.planner.rows
        if self.running is None:
            self.running = np.zeros(len(sigma), dtype=np.int64)
        self.running += sigma
        for i in np.flatnonzero(self.locals["dones"]):
            assert self.locals["infos"][i]["planner_calls"] == self.running[i]
            self.running[i] = 0
            self.episodes += 1
        return True

    def _on_rollout_start(self) -> None:
        self.running = None  # every collection starts its episodes afresh


@pytest.mark.parametrize("batched", [True, False], ids=["batched", "single"])
def test_the_planner_runs_on_exactly_the_acquisition_steps_in_training(batched: bool, monkeypatch) -> None:
    planner = PlannerCalls(monkeypatch)
    model = BONN("BonnPolicy", maker(lazy=True), acquisition_cost=0.1, low_level=["surroundings"], batched=batched, **FAST)
    check = AcquisitionsMatchPlannerCalls(planner)
    model.learn(300, callback=check)
    assert check.episodes >= 4
    assert 0 < check.acquisitions < model.num_timesteps  # the gate both acquires and does not
    assert planner.rows == check.acquisitions
    # The batched maze asks the planner once per step for all the copies that acquire.
    assert planner.calls <= (model.num_timesteps // FAST["n_envs"] if batched else check.acquisitions)


def test_the_eager_maze_asks_the_planner_at_every_step(monkeypatch) -> None:
    planner = PlannerCalls(monkeypatch)
    model = BONN("BonnPolicy", maker(lazy=False), acquisition_cost=0.1, low_level=["surroundings"], **FAST)
    model.learn(100)
    # Every observation but the ones at a goal, resets included.
    assert planner.rows > model.num_timesteps * 0.9


def test_no_y_reaches_the_batch_on_a_step_that_does_not_acquire() -> None:
    model = BONN("BonnPolicy", maker(lazy=True), acquisition_cost=0.1, low_level=["surroundings"], **FAST)
    model.learn(100)
    batch = model.rollout_buffer.get()
    y, mask = batch.observations["y"].numpy(), batch.mask.numpy()
    sigma = batch.actions[..., 0].numpy()
    assert (y[mask & (sigma == 0)] == 0).all()
    # Where it acquired, the instruction is a one-hot (the goal ends the episode before it is asked there).
    np.testing.assert_array_equal(y[mask & (sigma == 1)].sum(axis=-1), 1.0)


@pytest.mark.parametrize("low_level", [["surroundings"], None], ids=["surroundings", "blind"])
@pytest.mark.parametrize(("batched", "fast"), [(True, True), (False, False)], ids=["batched-fast", "single-reference"])
def test_lazy_and_eager_train_the_same_model(low_level: list | None, batched: bool, fast: bool) -> None:
    models = []
    for lazy in (False, True):
        model = BONN("BonnPolicy", maker(lazy), acquisition_cost=0.1, low_level=low_level, batched=batched,
                     policy_kwargs={"fast": fast}, **FAST)  # fmt: skip
        models.append(model.learn(300))
    eager, lazy = models
    assert eager.observation_space == lazy.observation_space
    assert eager.num_timesteps == lazy.num_timesteps
    for p_eager, p_lazy in zip(eager.policy.parameters(), lazy.policy.parameters(), strict=True):
        th.testing.assert_close(p_eager, p_lazy, rtol=0, atol=0)
    np.testing.assert_array_equal(eager.rollout_buffer.get().actions, lazy.rollout_buffer.get().actions)


def test_evaluate_asks_the_planner_for_the_acquisitions_only_and_matches_eager(monkeypatch) -> None:
    model = BONN("BonnPolicy", maker(lazy=True), acquisition_cost=0.1, low_level=["surroundings"], **FAST)
    planner = PlannerCalls(monkeypatch)
    lazy = evaluate(model, maker(lazy=True), n_eval_episodes=6, n_envs=1, seed=5)
    # One copy: every step it takes belongs to a counted episode.
    assert planner.rows == round(lazy["acquisitions_mean"] * 6) > 0
    eager = evaluate(model, maker(lazy=False), n_eval_episodes=6, n_envs=1, seed=5)
    assert lazy == eager


def test_predict_buys_y_in_a_loop_over_one_wrapped_environment() -> None:
    model = BONN("BonnPolicy", maker(lazy=True), acquisition_cost=0.1, low_level=["surroundings"], **FAST)
    runs = {}
    for lazy in (False, True):
        env = AcquisitionWrapper(gym.make("OracleMaze-v0", lazy=lazy, **SMALL), 0.1, low_level=["surroundings"])
        obs, _ = env.reset(seed=11)
        assert isinstance(obs, LazyObservation) == lazy
        th.manual_seed(0)
        state, start, actions, calls = None, np.ones(1, dtype=bool), [], []
        for _ in range(60):
            action, state = model.predict(obs, state, start)
            obs, _, terminated, truncated, info = env.step(action)
            actions.append(action)
            calls.append(info["planner_calls"])
            start[:] = terminated or truncated
            if start[0]:
                break
        runs[lazy] = np.array(actions), np.array(calls)
    np.testing.assert_array_equal(runs[False][0], runs[True][0])
    # The lazy maze's count is the acquisitions so far, the eager one's every step's.
    np.testing.assert_array_equal(runs[True][1], np.cumsum(runs[True][0][:, 0]))
    assert runs[False][1][-1] >= len(runs[False][1])


@pytest.mark.parametrize("seed", [0, 1])
def test_the_lazy_maze_is_the_eager_maze_step_for_step(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 3
    eager, lazy = make_batched("OracleMaze-v0", n, **SMALL), make_batched("OracleMaze-v0", n, lazy=True, **SMALL)
    single = OracleMazeEnv(lazy=True, **SMALL)
    (obs_e, _), (obs_l, _) = eager.reset(seed=seed), lazy.reset(seed=seed)
    obs_s, _ = single.reset(seed=seed)
    assert lazy.single_observation_space == single.observation_space
    check_env(OracleMazeEnv(lazy=True, **SMALL), skip_render_check=True)
    assert single.high_level_observation_space.contains(single.high_level_observation())
    for _ in range(150):
        np.testing.assert_array_equal(obs_e["surroundings"], obs_l["surroundings"])
        np.testing.assert_array_equal(obs_s["surroundings"], obs_l["surroundings"][0])
        asked = np.flatnonzero(rng.random(n) < 0.5)
        np.testing.assert_array_equal(lazy.high_level_observation(asked)["instruction"], obs_e["instruction"][asked])
        if 0 in asked:
            np.testing.assert_array_equal(single.high_level_observation()["instruction"], obs_e["instruction"][0])
        actions = rng.integers(0, 4, n)
        obs_e, rew_e, term_e, trunc_e, _ = eager.step(actions)
        obs_l, rew_l, term_l, trunc_l, _ = lazy.step(actions)
        obs_s, rew_s, term_s, trunc_s, _ = single.step(actions[0])
        if term_s or trunc_s:
            obs_s, _ = single.reset()
        np.testing.assert_array_equal(rew_e, rew_l)
        np.testing.assert_array_equal(term_e | trunc_e, term_l | trunc_l)
        assert (rew_s, term_s) == (rew_l[0], term_l[0])


def test_the_lazy_maze_searches_once_an_episode_at_its_first_request_and_none_at_the_goal(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    searches = []
    original = maze_module.bfs_distances
    monkeypatch.setattr(maze_module, "bfs_distances", lambda walls, goal: searches.append(goal) or original(walls, goal))
    single, batched = OracleMazeEnv(lazy=True, **SMALL), OracleMazeVectorEnv(2, lazy=True, **SMALL)
    searches.clear()  # the constructors' placeholder map
    single.reset(seed=0)
    batched.reset(seed=0)
    assert single.distances is None
    assert searches == []  # no search before y is asked for
    first = single.high_level_observation()["instruction"]
    again = single.high_level_observation()["instruction"]
    np.testing.assert_array_equal(first, again)
    assert first.sum() == 1
    batched.high_level_observation(np.array([1]))
    batched.high_level_observation(np.array([0, 1]))
    assert len(searches) == 3  # one per episode: the single maze's, then copies 1 and 0
    # At the goal the planner has nothing to say and is not counted as asked.
    single.cell = single.goal
    calls = single.planner_calls
    assert single.high_level_observation()["instruction"].tolist() == [0, 0, 0, 0]
    assert single.planner_calls == calls
    batched.cells[0] = batched.goals[0]
    assert batched.high_level_observation(np.array([0, 1]))["instruction"].sum(axis=1).tolist() == [0, 1]


def test_the_eager_maze_refuses_lazy_requests_by_name() -> None:
    eager = OracleMazeEnv(**SMALL)
    eager.reset(seed=0)
    with pytest.raises(RuntimeError, match=r"^the maze is eager \(lazy=False\): its observation holds the instruction"):
        eager.high_level_observation()
    batched = OracleMazeVectorEnv(2, **SMALL)
    batched.reset(seed=0)
    with pytest.raises(RuntimeError, match=r"^the maze is eager \(lazy=False\): its observation holds the instructions"):
        batched.high_level_observation(np.array([0]))
    with pytest.raises(ValueError, match="invalid action 4"):
        eager.step(4)


# ----------------------------------------------------------------------------- bad input
class WrongShapeMaze(OracleMazeEnv):
    def high_level_observation(self) -> dict[str, np.ndarray]:
        return {"instruction": np.zeros(5, dtype=np.int8)}


class WrongShapeMazes(OracleMazeVectorEnv):
    def high_level_observation(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        return {"instruction": np.zeros((len(rows), 5), dtype=np.int8)}


def test_a_wrong_shape_from_the_lazy_method_is_named_at_its_first_call() -> None:
    env = AcquisitionWrapper(WrongShapeMaze(lazy=True, **SMALL), 0.1, low_level=["surroundings"])
    obs, _ = env.reset(seed=0)
    obs.acquire(np.zeros(1))  # nothing asked for, nothing called
    with pytest.raises(
        ValueError,
        match=r"WrongShapeMaze.high_level_observation\(\) returned 'instruction' of shape \(5,\), where shape \(4,\)",
    ):
        obs.acquire(np.ones(1))
    venv = AcquisitionVecEnv(GymnasiumVecEnv(WrongShapeMazes(3, lazy=True, **SMALL)), 0.1, ["surroundings"])
    with pytest.raises(
        ValueError, match=r"returned 'instruction' of shape \(2, 5\), where shape \(2, 4\) is expected \(2 copies"
    ):
        venv.reset().acquire(np.array([1, 0, 1]))
    model = BONN("BonnPolicy", GymnasiumVecEnv(WrongShapeMazes(2, lazy=True, **SMALL)), acquisition_cost=0.1,
                 low_level=["surroundings"], n_episodes=2, seed=0)  # fmt: skip
    with pytest.raises(ValueError, match=r"shape \(\d, 5\), where shape \(\d, 4\)"):
        model.learn(50)


def test_bad_lazy_environments_are_refused_before_any_work() -> None:
    lazy_maze = gym.make("OracleMaze-v0", lazy=True, **SMALL)
    with pytest.raises(
        ValueError,
        match=r"^low_level keys \['instruction'\] are supplied by high_level_observation\(\) on the steps that acquire "
        r"only: they cannot be in x, which is seen at every step$",
    ):
        AcquisitionWrapper(lazy_maze, 0.1, low_level=["instruction"])

    class NoMethod(gym.Env):
        observation_space = gym.spaces.Dict({"a": gym.spaces.Box(0, 1, (2,))})
        action_space = gym.spaces.Discrete(2)
        high_level_observation_space = gym.spaces.Dict({"b": gym.spaces.Box(0, 1, (2,))})

    with pytest.raises(TypeError, match=r"NoMethod declares high_level_observation_space but has no high_level_observation"):
        AcquisitionWrapper(NoMethod(), 0.1)

    class BoxLazy(NoMethod):
        observation_space = gym.spaces.Box(0, 1, (2,))

        def high_level_observation(self) -> dict[str, np.ndarray]:
            return {"b": np.zeros(2)}

    with pytest.raises(TypeError, match="needs a Dict observation space and a Dict high_level_observation_space"):
        AcquisitionWrapper(BoxLazy(), 0.1)

    class Overlap(BoxLazy):
        observation_space = gym.spaces.Dict({"b": gym.spaces.Box(0, 1, (2,))})

    with pytest.raises(ValueError, match=r"the keys \['b'\] are in both"):
        AcquisitionWrapper(Overlap(), 0.1)

    class Empty(NoMethod):
        high_level_observation_space = gym.spaces.Dict({})

        def high_level_observation(self) -> dict[str, np.ndarray]:
            return {}

    with pytest.raises(
        ValueError, match=r"^high_level_observation_space is an empty Dict: a lazy environment supplies at least one key$"
    ):
        AcquisitionWrapper(Empty(), 0.1)
    # R-PG sees everything at every step: a lazy environment would hide y from it.
    with pytest.raises(ValueError, match="supplies y lazily"):
        RPG("GruPolicy", maker(lazy=True), n_envs=2, n_episodes=2)
    # Under AcquisitionWrapper inside a VecEnv, nothing can ask for y mid-step.
    wrapped = make_vec_env(lambda: AcquisitionWrapper(gym.make("OracleMaze-v0", lazy=True, **SMALL), 0.1, ["surroundings"]), 2)
    with pytest.raises(ValueError, match="supplies y lazily"):
        BONN("BonnPolicy", wrapped, n_episodes=2)


def test_y_is_bought_once_on_its_own_step_and_paid_for() -> None:
    venv = AcquisitionVecEnv(GymnasiumVecEnv(make_batched("OracleMaze-v0", 2, lazy=True, **SMALL)), 0.1, ["surroundings"])
    obs = venv.reset()
    obs.acquire(np.array([1, 0]))
    with pytest.raises(RuntimeError, match=r"acquired already for copies \[0\]"):
        obs.acquire(np.array([1, 0]))
    with pytest.raises(
        ValueError, match=r"^y was acquired for copies \[0\] whose action has sigma = 0: an acquired y is paid for$"
    ):
        venv.step(np.array([[0, 1], [0, 1]]))
    venv.step(np.array([[1, 1], [0, 1]]))
    with pytest.raises(
        RuntimeError, match=r"^y was asked for on an observation of an earlier step: acquire on the latest one$"
    ):
        obs.acquire(np.array([0, 1]))
    # One wrapped environment keeps the same account.
    env = AcquisitionWrapper(OracleMazeEnv(lazy=True, **SMALL), 0.1, ["surroundings"])
    obs, _ = env.reset(seed=0)
    obs.acquire(1)
    with pytest.raises(ValueError, match=r"y was acquired for copies \[0\] whose action has sigma = 0"):
        env.step(np.array([0, 1]))


def test_one_wrapped_lazy_maze_buys_the_eager_mazes_y() -> None:
    # Blind, y holds an eager key (the surroundings) beside the lazy one: both reach the bought y.
    lazy, eager = AcquisitionWrapper(OracleMazeEnv(lazy=True, **SMALL), 0.1), AcquisitionWrapper(OracleMazeEnv(**SMALL), 0.1)
    obs, _ = lazy.reset(seed=4)
    want, _ = eager.reset(seed=4)
    for action in ([1, 0], [1, 2], [1, 1]):
        assert obs["y"].dtype == np.float32  # zeros in the declared dtype until bought
        assert not obs["y"].any()
        obs.acquire(1)
        np.testing.assert_array_equal(obs["y"], want["y"])
        np.testing.assert_array_equal(obs["x"], want["x"])
        obs, want = lazy.step(np.array(action))[0], eager.step(np.array(action))[0]


class ArrayMaze(OracleMazeEnv):
    def high_level_observation(self) -> Any:
        return np.zeros(4, dtype=np.int8)


class OtherKeyMaze(OracleMazeEnv):
    def high_level_observation(self) -> Any:
        return {"plan": np.zeros(4, dtype=np.int8)}


def test_a_lazy_method_that_returns_no_dict_or_other_keys_is_named() -> None:
    for maze, got in ((ArrayMaze, "a ndarray"), (OtherKeyMaze, r"the keys \['plan'\]")):
        env = AcquisitionWrapper(maze(lazy=True, **SMALL), 0.1, low_level=["surroundings"])
        obs, _ = env.reset(seed=0)
        with pytest.raises(
            ValueError,
            match=rf"^{maze.__name__}.high_level_observation\(\) returned {got}, where high_level_observation_space asks "
            r"for the keys \['instruction'\]$",
        ):
            obs.acquire(1)
    with pytest.raises(ValueError, match=r"^acquire takes one sigma per environment \(1\), got \(2,\)$"):
        AcquisitionWrapper(OracleMazeEnv(lazy=True, **SMALL), 0.1, ["surroundings"]).reset(seed=0)[0].acquire(np.ones(2))


def test_a_lazy_observation_pickles_as_a_plain_dict_of_its_values() -> None:
    import pickle

    env = AcquisitionWrapper(OracleMazeEnv(lazy=True, **SMALL), 0.1, ["surroundings"])
    obs, _ = env.reset(seed=0)
    obs.acquire(1)
    back = pickle.loads(pickle.dumps(obs))
    assert type(back) is dict
    assert back.keys() == obs.keys()
    for key in obs:
        np.testing.assert_array_equal(back[key], obs[key])
    assert back["y"].sum() == 1  # the instruction bought

"""The VecEnv-level acquisition step and the adapter of gymnasium's batched environments."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

from sb3_bonn import BONN, AcquisitionWrapper
from sb3_bonn.common.vec_env import AcquisitionVecEnv, BatchedVecMonitor, GymnasiumVecEnv
from sb3_bonn_envs import make_batched

SETTINGS = [("CartPole-v1", None), ("CartPole-v1", [0, 2]), ("Rooms2x2-v0", ["position"]), ("Rooms2x2-v0", None)]


def assert_same_obs(a, b) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])


@pytest.mark.parametrize(("env_id", "low_level"), SETTINGS)
def test_the_vec_env_acquisition_step_is_the_wrappers(env_id: str, low_level: list | None) -> None:
    n = 3
    by_wrapper = make_vec_env(env_id, n_envs=n, seed=7, wrapper_class=AcquisitionWrapper,
                              wrapper_kwargs={"acquisition_cost": 0.3, "low_level": low_level})  # fmt: skip
    by_vec_env = AcquisitionVecEnv(make_vec_env(env_id, n_envs=n, seed=7), 0.3, low_level)
    assert by_vec_env.observation_space == by_wrapper.observation_space
    assert by_vec_env.action_space == by_wrapper.action_space
    assert_same_obs(by_wrapper.reset(), by_vec_env.reset())
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(650):  # past the rooms' 300 step limit, twice
        actions = np.stack([rng.integers(0, 2, n), rng.integers(0, by_wrapper.action_space.nvec[1], n)], axis=-1)
        obs_w, rew_w, done_w, info_w = by_wrapper.step(actions)
        obs_v, rew_v, done_v, info_v = by_vec_env.step(actions)
        assert_same_obs(obs_w, obs_v)
        np.testing.assert_allclose(rew_w, rew_v, rtol=1e-6)
        np.testing.assert_array_equal(done_w, done_v)
        for iw, iv in zip(info_w, info_v, strict=True):
            assert iw["acquired"] == iv["acquired"]
            assert iw["task_reward"] == pytest.approx(iv["task_reward"])
            assert iw["TimeLimit.truncated"] == iv["TimeLimit.truncated"]
            if "terminal_observation" in iw:
                assert_same_obs(iw["terminal_observation"], iv["terminal_observation"])
                # The Monitor's statistics, the task's reward in both.
                assert (iw["episode"]["r"], iw["episode"]["l"]) == (iv["episode"]["r"], iv["episode"]["l"])
        ended += done_w.sum()
    assert ended >= 3


def test_the_vec_env_acquisition_step_refuses_bad_input() -> None:
    venv = AcquisitionVecEnv(make_vec_env("CartPole-v1", n_envs=2), 0.5)
    venv.reset()
    for bad in ([[2, 0], [0, 0]], [[0, 2], [0, 0]], [[0, -1], [1, 1]], [[0, 0]]):
        with pytest.raises(ValueError, match=r"MultiDiscrete|shape"):
            venv.step(np.array(bad))
    binary = DummyVecEnv([lambda: gym.make("CartPole-v1")])
    binary.action_space = gym.spaces.MultiBinary(2)
    with pytest.raises(TypeError, match="Discrete or a Box action space"):
        AcquisitionVecEnv(binary, 0.5)
    with pytest.raises(ValueError, match="acquisition_cost"):
        AcquisitionVecEnv(make_vec_env("CartPole-v1", n_envs=2), -1.0)


def test_the_joint_action_takes_whole_floats_and_refuses_fractions() -> None:
    venv = AcquisitionVecEnv(make_vec_env("CartPole-v1", n_envs=2), 0.5)
    venv.reset()
    _, _, _, infos = venv.step(np.array([[1.0, 0.0], [0.0, 1.0]]))  # a float array of whole numbers, as some callers hand out
    assert [info["acquired"] for info in infos] == [1, 0]
    with pytest.raises(ValueError, match=r"^the actions must be \(sigma, a\) integer pairs of shape \(n, 2\)"):
        venv.step(np.array([[0.5, 1.0], [0.0, 1.0]]))
    three = r"^the actions must be \(sigma, a\) integer pairs of shape \(n, 2\), got \[\[0, 1, 0\]"
    with pytest.raises(ValueError, match=three):
        venv.step(np.array([[0, 1, 0], [0, 1, 0]]))  # a row per copy, but three columns
    sigma, env_actions, previous = venv.joint.split(np.array([[1, 1], [0, 0]]))
    assert (sigma.dtype, env_actions.dtype, previous.dtype) == (np.int64, np.int64, np.float32)
    empty = venv.joint.split(np.zeros((0, 2), np.int64))  # no rows: nothing to check, nothing refused
    assert [part.shape for part in empty] == [(0,), (0,), (0, 2)]
    box = AcquisitionVecEnv(make_vec_env("Pendulum-v1", n_envs=2), 0.5)
    sigma, env_actions, previous = box.joint.split(np.array([[0.7, 3.0], [0.2, -1.0]]))
    assert (sigma.tolist(), env_actions.tolist(), previous.tolist()) == ([1, 0], [[2.0], [-1.0]], [[2.0], [-1.0]])
    assert (sigma.dtype, env_actions.dtype, previous.dtype) == (np.int64, np.float32, np.float32)


def sync(env_id: str, n: int, mode: AutoresetMode = AutoresetMode.SAME_STEP) -> gym.vector.VectorEnv:
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode})


@pytest.mark.parametrize("env_id", ["CartPole-v1", "Rooms2x2-v0"])
def test_the_adapter_steps_as_a_dummy_vec_env(env_id: str) -> None:
    n = 3
    dummy = DummyVecEnv([lambda: gym.make(env_id) for _ in range(n)])
    adapter = GymnasiumVecEnv(sync(env_id, n))
    dummy.seed(11)
    adapter.seed(11)
    obs_d, obs_a = dummy.reset(), adapter.reset()
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(650):
        compare = assert_same_obs if isinstance(obs_d, dict) else np.testing.assert_array_equal
        compare(obs_d, obs_a)
        actions = rng.integers(0, dummy.action_space.n, n)
        obs_d, rew_d, done_d, info_d = dummy.step(actions)
        obs_a, rew_a, done_a, info_a = adapter.step(actions)
        np.testing.assert_array_equal(rew_d, rew_a)
        np.testing.assert_array_equal(done_d, done_a)
        for i in np.flatnonzero(done_d):
            compare(info_d[i]["terminal_observation"], info_a[i]["terminal_observation"])
            assert info_d[i]["TimeLimit.truncated"] == info_a[i]["TimeLimit.truncated"]
            assert set(info_d[i]) == set(info_a[i])
        ended += done_d.sum()
    assert ended >= 3


def test_the_batched_monitor_records_what_sb3s_records(tmp_path) -> None:
    """BatchedVecMonitor visits only the copies that ended: the infos, statistics and file of SB3's VecMonitor."""
    n = 4
    ours = BatchedVecMonitor(GymnasiumVecEnv(make_batched("CartPole-v1", n)), filename=str(tmp_path / "ours"))
    sb3 = VecMonitor(GymnasiumVecEnv(make_batched("CartPole-v1", n)), filename=str(tmp_path / "sb3"))
    for env in (ours, sb3):
        env.seed(3)
        env.reset()
    rng = np.random.default_rng(2)
    for _ in range(300):
        actions = rng.integers(0, 2, n)
        _, rew_o, done_o, info_o = ours.step(actions)
        _, rew_s, done_s, info_s = sb3.step(actions)
        np.testing.assert_array_equal(rew_o, rew_s)
        np.testing.assert_array_equal(done_o, done_s)
        for io, is_ in zip(info_o, info_s, strict=True):
            assert io.keys() == is_.keys()
            if "episode" in io:
                assert (io["episode"]["r"], io["episode"]["l"]) == (is_["episode"]["r"], is_["episode"]["l"])
    assert ours.episode_count == sb3.episode_count >= 20
    ours.close()
    sb3.close()
    rows = [
        [line.split(",")[:2] for line in (tmp_path / f"{name}.monitor.csv").read_text().splitlines()[2:]]
        for name in ("ours", "sb3")
    ]
    assert rows[0] == rows[1]
    assert len(rows[0]) == ours.episode_count


def test_the_adapter_refuses_next_step_resets() -> None:
    with pytest.raises(ValueError, match="SAME_STEP"):
        GymnasiumVecEnv(sync("CartPole-v1", 2, AutoresetMode.NEXT_STEP))


def test_bonn_takes_a_plain_vec_env_and_puts_the_acquisition_step_around_it() -> None:
    model = BONN("BonnPolicy", make_vec_env("CartPole-v0", n_envs=4), acquisition_cost=0.5, n_episodes=4, seed=0)
    assert isinstance(model.env, AcquisitionVecEnv)
    assert model.env.acquisition_cost == 0.5
    model.learn(400)
    lengths = [e["l"] for e in model.ep_info_buffer]
    # The monitored reward is the task's (CartPole: one a step), not the budgeted one.
    assert [e["r"] for e in model.ep_info_buffer] == pytest.approx(lengths)
    # ...and a plain VecEnv under a VecMonitor is taken the same way.
    model.set_env(VecMonitor(make_vec_env("CartPole-v0", n_envs=4)))
    assert isinstance(model.env, AcquisitionVecEnv)


class _BadShape(gym.vector.VectorEnv):
    """A batched environment whose observations lose their batch axis."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self) -> None:
        self.num_envs = 2
        self.single_observation_space = gym.spaces.Box(-1, 1, (3,))
        self.single_action_space = gym.spaces.Discrete(2)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, 2)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, 2)

    def reset(self, *, seed=None, options=None):
        return np.zeros(3, np.float32), {}


def test_the_adapter_refuses_observations_of_another_shape() -> None:
    with pytest.raises(ValueError, match=r"an array of shape \(3,\) as its observation.*\(2, 3\)"):
        GymnasiumVecEnv(_BadShape()).reset()


def test_nan_from_the_environment_stops_the_collection_with_the_model_intact() -> None:
    class NaNReward(gym.Wrapper):
        def step(self, action):
            obs, _, terminated, truncated, info = self.env.step(action)
            return obs, float("nan"), terminated, truncated, info

    model = BONN("BonnPolicy", make_vec_env("CartPole-v1", n_envs=2, wrapper_class=NaNReward), n_episodes=2)
    before = [p.detach().clone() for p in model.policy.parameters()]
    with pytest.raises(ValueError, match=r"NaN or an infinity in rewards of environments \[0, 1\]"):
        model.learn(100)
    assert all(np.array_equal(a, b.detach()) for a, b in zip(before, model.policy.parameters(), strict=True))

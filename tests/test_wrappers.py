import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_bonn import AcquisitionWrapper, ActionNoiseWrapper
from sb3_bonn.common.vec_env import AcquisitionVecEnv


class DictEnv(gym.Env):
    """A tiny Dict-observation environment: reward 1 per step, 5 steps."""

    def __init__(self, nested: bool = False, action_space: spaces.Space | None = None) -> None:
        inner: spaces.Space = spaces.Dict({"c": spaces.Discrete(2)}) if nested else spaces.Discrete(3)
        self.observation_space = spaces.Dict({"a": spaces.Box(0, 1, (2,), np.float32), "b": inner})
        self.action_space = action_space or spaces.Discrete(3)
        self.t = 0

    def _obs(self) -> dict:
        return {"a": np.full(2, 0.5, np.float32), "b": self.t % 3}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        return self._obs(), 1.0, self.t >= 5, False, {}


def test_blind_split_and_accounting() -> None:
    env = AcquisitionWrapper(gym.make("CartPole-v1"), acquisition_cost=0.5)
    assert env.action_space == spaces.MultiDiscrete([2, 2])
    assert env.observation_space["x"].shape == (2,)
    assert env.observation_space["y"].shape == (4,)
    obs, _ = env.reset(seed=0)
    raw = env.unwrapped.state
    np.testing.assert_array_equal(obs["x"], [0, 0])
    np.testing.assert_allclose(obs["y"], raw, rtol=1e-6)
    obs, reward, _terminated, _truncated, info = env.step(np.array([1, 1]))
    assert reward == pytest.approx(1.0 - 0.5)
    assert info["task_reward"] == 1.0
    assert info["acquired"] == 1
    np.testing.assert_array_equal(obs["x"], [0, 1])
    obs, reward, _, _, info = env.step(np.array([0, 0]))
    assert reward == 1.0
    assert info["acquired"] == 0
    np.testing.assert_array_equal(obs["x"], [1, 0])
    obs, _ = env.reset()
    np.testing.assert_array_equal(obs["x"], [0, 0])


def test_box_indices_go_to_x() -> None:
    env = AcquisitionWrapper(gym.make("CartPole-v1"), acquisition_cost=1.0, low_level=[2, 0])
    obs, _ = env.reset(seed=1)
    state = env.unwrapped.state
    np.testing.assert_allclose(obs["x"][:2], [state[2], state[0]], rtol=1e-6)
    np.testing.assert_allclose(obs["y"], [state[1], state[3]], rtol=1e-6)
    assert env.observation_space["x"].shape == (4,)


def test_dict_keys_go_to_x() -> None:
    env = AcquisitionWrapper(DictEnv(), acquisition_cost=0.0, low_level=["b"])
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs["x"], [1, 0, 0, 0, 0, 0])  # one-hot of b = 0, then no previous action
    np.testing.assert_array_equal(obs["y"], [0.5, 0.5])


class SampledEnv(gym.Env):
    """Observations sampled from ``space`` (seeded), to compare the split with gymnasium's flatten."""

    def __init__(self, space: spaces.Space) -> None:
        self.observation_space = space
        self.action_space = spaces.Discrete(2)
        self.last = None

    def _obs(self):
        self.last = self.observation_space.sample()
        return self.last

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.observation_space.seed(seed)
        return self._obs(), {}

    def step(self, action):
        return self._obs(), 0.0, False, False, {}


_PARTS = {
    "flat": spaces.Box(-1, 1, (3,), np.float64),
    "grid": spaces.Box(0, 255, (2, 3), np.uint8),
    "bits": spaces.MultiBinary(4),
    "grid_bits": spaces.MultiBinary([2, 2]),
    "choice": spaces.Discrete(3, start=1),
    "choices": spaces.MultiDiscrete([2, 3], start=[1, -1]),
}


def flattened_split(space: spaces.Space, low_level, last, step: int) -> tuple[np.ndarray, np.ndarray]:
    """x and y as gymnasium would flatten ``last``, float32, x ending with the previous action (0, then ``step - 1``'s)."""
    if isinstance(space, spaces.Dict):
        x_keys = low_level or []
        y_keys = [k for k in space.spaces if k not in x_keys]
        x_want = [spaces.flatten(space[k], last[k]) for k in x_keys]
        y_want = np.concatenate([spaces.flatten(space[k], last[k]) for k in y_keys])
    else:
        flat = spaces.flatten(space, last)
        x_idx = np.asarray(low_level or [], dtype=np.int64)
        x_want, y_want = [flat[x_idx]], np.delete(flat, x_idx)
    prev = np.eye(2, dtype=np.float32)[(step - 1) % 2] if step else np.zeros(2, np.float32)
    return np.concatenate([*x_want, prev]).astype(np.float32), y_want.astype(np.float32)


@pytest.mark.parametrize(
    ("space", "low_level"),
    [
        (spaces.Dict(_PARTS), ["grid", "choice"]),
        (spaces.Dict(_PARTS), ["flat", "bits"]),  # a float64 key in x: x float32 still
        (spaces.Dict(_PARTS), None),
        (spaces.Box(-1, 1, (2, 3), np.float64), [5, 0]),
        (spaces.MultiDiscrete([3, 2]), [1]),
        (spaces.Discrete(4), None),
    ],
)
def test_split_matches_gymnasium_flatten(space, low_level) -> None:
    # Each part is cut as gymnasium would flatten it, cast to float32, x ending with the previous action.
    env = AcquisitionWrapper(SampledEnv(space), acquisition_cost=0.5, low_level=low_level)
    base = env.unwrapped
    obs, _ = env.reset(seed=3)
    for step in range(3):
        x_want, y_want = flattened_split(space, low_level, base.last, step)
        assert obs["x"].dtype == obs["y"].dtype == np.float32
        np.testing.assert_array_equal(obs["x"], x_want)
        np.testing.assert_array_equal(obs["y"], y_want)
        assert env.observation_space.contains(obs)
        obs = env.step(np.array([0, step % 2]))[0]


def test_an_image_observation_is_y_as_it_is() -> None:
    # Kept whole for a CNN extractor, in its own dtype, and copied (the environment may reuse its array).
    env = AcquisitionWrapper(SampledEnv(spaces.Box(0, 255, (8, 8, 3), np.uint8)), 0.5)
    obs, _ = env.reset(seed=0)
    assert (obs["y"].dtype, obs["y"].shape) == (np.uint8, (8, 8, 3))
    np.testing.assert_array_equal(obs["y"], env.unwrapped.last)
    assert obs["y"] is not env.unwrapped.last


@pytest.mark.parametrize(
    ("space", "low_level"),
    [(spaces.Dict(_PARTS), ["grid", "choices"]), (spaces.Dict(_PARTS), None), (spaces.Box(-1, 1, (2, 3), np.float64), [5, 0])],
)
def test_the_vec_env_splits_every_copy_as_gymnasium_flattens_it(space, low_level) -> None:
    # The copies' axis stays in front of each part's flattening: a 2-D Box, one-hots of several choices.
    venv = AcquisitionVecEnv(DummyVecEnv([lambda: SampledEnv(space)] * 3), 0.5, low_level)
    venv.seed(3)
    obs = venv.reset()
    for step in range(3):
        for i, env in enumerate(venv.envs):
            x_want, y_want = flattened_split(space, low_level, env.unwrapped.last, step)
            np.testing.assert_array_equal(obs["x"][i], x_want)
            np.testing.assert_array_equal(obs["y"][i], y_want)
        assert (obs["x"].shape, obs["y"].shape) == ((3, len(x_want)), (3, len(y_want)))
        obs = venv.step(np.array([[0, step % 2]] * 3))[0]


def test_terminated_and_truncated_pass_through() -> None:
    env = AcquisitionWrapper(gym.make("CartPole-v0"), acquisition_cost=0.5)
    env.reset(seed=0)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(np.array([0, 0]))
        steps += 1
    assert terminated
    assert not truncated
    assert steps < 200
    # ...and a time limit's truncation, beneath the wrapper, passes through as truncation.
    env = AcquisitionWrapper(gym.make("CartPole-v0", max_episode_steps=3), acquisition_cost=0.5)
    env.reset(seed=0)
    flags = [env.step(np.array([1, i % 2]))[2:4] for i in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]


@pytest.mark.parametrize(
    ("make", "low_level"),
    [(lambda: gym.make("CartPole-v1"), None), (lambda: gym.make("CartPole-v1"), [0, 1]), (DictEnv, ["a"]), (DictEnv, None)],
)
def test_check_env(make, low_level) -> None:
    gym_check_env(AcquisitionWrapper(make(), 0.5, low_level), skip_render_check=True)
    sb3_check_env(AcquisitionWrapper(make(), 0.5, low_level), warn=False)


@pytest.mark.parametrize(
    ("env", "kwargs", "error", "match"),
    [
        (
            lambda: DictEnv(action_space=spaces.MultiBinary(2)),
            {},
            TypeError,
            r"^AcquisitionWrapper needs a Discrete or a Box action space, got MultiBinary\(2\): "
            r"the acquisition decision is joined to the action$",
        ),
        (lambda: gym.make("CartPole-v1"), {"acquisition_cost": -1.0}, ValueError, ">= 0"),
        (lambda: gym.make("CartPole-v1"), {"acquisition_cost": float("nan")}, ValueError, "finite"),
        (
            lambda: gym.make("CartPole-v1"),
            {"low_level": [4]},
            IndexError,
            r"^low_level indices \[4\] are out of range for an observation of size 4$",
        ),
        (
            lambda: gym.make("CartPole-v1"),
            {"low_level": [0, 1, 2, 3]},
            ValueError,
            "^low_level takes every index: nothing is left for the high-level observation y$",
        ),
        (lambda: gym.make("CartPole-v1"), {"low_level": [1, -3]}, ValueError, r"^low_level has repeated indices: \[1, -3\]$"),
        (
            lambda: gym.make("CartPole-v1"),
            {"low_level": ["a"]},
            TypeError,
            r"^low_level for a Box observation must be indices, got \['a'\]$",
        ),
        (DictEnv, {"low_level": ["z"]}, KeyError, "not in the observation space"),
        (DictEnv, {"low_level": ["a", "a"]}, ValueError, r"^low_level has repeated keys: \['a', 'a'\]$"),
        (
            DictEnv,
            {"low_level": ["a", "b"]},
            ValueError,
            "^low_level takes every key: nothing is left for the high-level observation y$",
        ),
        (
            lambda: DictEnv(nested=True),
            {},
            ValueError,
            r"^nested observation spaces are not supported: key 'b' is a Dict \(leave it out with exclude=\['b'\]\)$",
        ),
        (
            lambda: SampledEnv(spaces.Tuple([spaces.Discrete(2), spaces.Discrete(3)])),
            {},
            TypeError,
            r"^unsupported observation space Tuple\(Discrete\(2\), Discrete\(3\)\): use a Box or a flat Dict$",
        ),
    ],
)
def test_bad_input(env, kwargs, error, match) -> None:
    kwargs = {"acquisition_cost": 0.5, **kwargs}
    with pytest.raises(error, match=match):
        AcquisitionWrapper(env(), **kwargs)


def test_a_negative_index_counts_from_the_end() -> None:
    ends = AcquisitionWrapper(gym.make("CartPole-v1"), 0.5, low_level=[-4, -1])  # position and angular velocity
    obs, _ = ends.reset(seed=0)
    raw, _ = gym.make("CartPole-v1").reset(seed=0)
    np.testing.assert_array_equal(obs["x"][:2], raw[[0, 3]])
    np.testing.assert_array_equal(obs["y"], raw[[1, 2]])


@pytest.mark.parametrize("action", [(2, 0), (-1, 0), (1, 2), (0, -1)])
def test_an_action_outside_the_joint_space_is_refused(action) -> None:
    env = AcquisitionWrapper(gym.make("CartPole-v1"), 0.5)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"MultiDiscrete\(\[2, 2\]\)"):
        env.step(np.array(action))


def test_the_wrappers_name_themselves_and_record_their_arguments() -> None:
    for wrapper in (AcquisitionWrapper, ActionNoiseWrapper):
        with pytest.raises(TypeError, match=f"^{wrapper.__name__} needs a Discrete or a Box action space, got MultiBinary"):
            wrapper(DictEnv(action_space=spaces.MultiBinary(2)), 0.1)
    # gymnasium rebuilds a wrapped environment from its spec with the recorded arguments.
    noisy = ActionNoiseWrapper(gym.make("CartPole-v1"), 0.25)
    assert noisy.spec.additional_wrappers[-1].kwargs == {"epsilon": 0.25}
    wrapped = AcquisitionWrapper(gym.make("CartPole-v1"), 0.3, low_level=[0, 2], max_acquisitions=4)
    kwargs = {"acquisition_cost": 0.3, "low_level": [0, 2], "max_acquisitions": 4, "exclude": None}
    assert wrapped.spec.additional_wrappers[-1].kwargs == kwargs
    remade = gym.make(wrapped.spec)
    assert (remade.max_acquisitions, remade.low_level, remade.acquisition_cost) == (4, [0, 2], 0.3)
    assert AcquisitionWrapper(DictEnv(), 0.1, exclude=["b"]).exclude == ["b"]
    rooms = AcquisitionWrapper(gym.make("Rooms2x2-v0"), 0.1, low_level=["position"], exclude=["goal"])
    assert rooms.spec.additional_wrappers[-1].kwargs["exclude"] == ["goal"]


def test_the_wrapper_passes_the_reset_options_on() -> None:
    env = AcquisitionWrapper(gym.make("CartPole-v1"), 0.5, low_level=[0, 1, 2])
    obs, _ = env.reset(seed=0, options={"low": 0.04, "high": 0.05})  # CartPole's bounds of its first state
    state = np.concatenate([obs["x"][:3], obs["y"]])
    assert ((state >= 0.04) & (state <= 0.05)).all()

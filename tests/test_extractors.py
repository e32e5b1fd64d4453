"""Features extractors for x and y, image y, and the keys of a Dict observation left out."""

import time
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.torch_layers import FlattenExtractor, NatureCNN
from stable_baselines3.common.vec_env import VecEnv, VecTransposeImage

from sb3_bonn import BONN, RPG, AcquisitionWrapper, evaluate
from sb3_bonn.common.policies import KernelStepper
from sb3_bonn.common.torch_layers import SmallCNN
from sb3_bonn.common.vec_env import AcquisitionVecEnv, EpisodeVecEnv

SIDE, N_ACTIONS, LENGTH = 8, 4, 4


class CueImage(gym.Env):
    """
    **Description.** The rewarded action of an episode is drawn at its start and shown once: at
    the first step a bright 4 x 4 square lies in the quadrant of the image that names it. Every
    image is dim noise besides, and the mission string says nothing of the episode, so the only
    useful information is the first image.

    **Action Space.** ``Discrete(4)``.

    **Observation Space.** ``Dict(image=Box(0, 255, (8, 8, 1), uint8), mission=Text)``: the image,
    channels last, and a constant mission string, which no policy can flatten.

    **Rewards.** 1 at each step whose action is the rewarded one, else 0: 4 at best, 1 by chance.

    **Termination.** After 4 steps.
    """

    MISSION = "take the action the cue names"
    observation_space = spaces.Dict(
        image=spaces.Box(0, 255, (SIDE, SIDE, 1), dtype=np.uint8),
        mission=spaces.Text(max_length=40, charset="abcdefghijklmnopqrstuvwxyz "),
    )
    action_space = spaces.Discrete(N_ACTIONS)

    def _obs(self) -> dict[str, Any]:
        image = self.np_random.integers(0, 64, (SIDE, SIDE, 1), dtype=np.uint8)
        if self.t == 0:
            row, col = divmod(self.cue, 2)
            image[4 * row : 4 * row + 4, 4 * col : 4 * col + 4] = 255
        return {"image": image, "mission": self.MISSION}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict[str, Any], dict]:
        super().reset(seed=seed)
        self.t, self.cue = 0, int(self.np_random.integers(N_ACTIONS))
        return self._obs(), {}

    def step(self, action: int) -> tuple[dict[str, Any], float, bool, bool, dict]:
        reward = float(int(action) == self.cue)
        self.t += 1
        return self._obs(), reward, self.t == LENGTH, False, {}


def cue_vec_env(n_envs: int = 8, seed: int = 0, cost: float = 0.1) -> VecEnv:
    """CueImage copies, each in its acquisition step: SB3's VecEnvs cannot hold the mission's text."""
    kwargs = {"acquisition_cost": cost, "exclude": ["mission"]}
    return make_vec_env(
        CueImage, n_envs=n_envs, seed=seed, wrapper_class=AcquisitionWrapper, wrapper_kwargs=kwargs, vec_env_cls=EpisodeVecEnv
    )


def image_only() -> gym.Env:
    """CueImage's image as a Box observation, for R-PG, which observes it all."""
    env = CueImage()
    return gym.wrappers.TransformObservation(env, lambda obs: obs["image"], env.observation_space["image"])


CNN = {"y_extractor_class": SmallCNN, "y_extractor_kwargs": {"features_dim": 8, "n_channels": 4}}


def collect(model: Any, n_episodes: int = 8) -> Any:
    model.n_episodes = n_episodes
    model._setup_learn(10, None)
    model.collect_rollouts(model.env, model._init_callback(None), model.rollout_buffer, n_episodes)
    return model.rollout_buffer.get()


def test_cue_image_pays_what_its_docstring_says() -> None:
    env = CueImage()
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    row, col = divmod(env.cue, 2)
    assert (obs["image"][4 * row : 4 * row + 4, 4 * col : 4 * col + 4] == 255).all()
    assert (obs["image"] == 255).sum() == 16
    rewards, done = [], False
    while not done:
        obs, reward, done, _, _ = env.step(env.cue)
        rewards.append(reward)
        assert obs["image"].max() < 64  # the cue is gone
    assert rewards == [1.0] * LENGTH
    env.reset(seed=3)
    assert env.step((env.cue + 1) % N_ACTIONS)[1] == 0.0


def test_an_image_y_is_kept_as_it_is_and_excluded_keys_are_left_out() -> None:
    env = AcquisitionWrapper(CueImage(), 0.1, exclude=["mission"])
    assert env.observation_space["y"] == CueImage.observation_space["image"]
    assert env.observation_space["x"].shape == (N_ACTIONS,)  # blind: the previous action alone
    obs, _ = env.reset(seed=0)
    assert obs["y"].dtype == np.uint8
    assert obs["y"].shape == (SIDE, SIDE, 1)
    np.testing.assert_array_equal(obs["y"], CueImage().reset(seed=0)[0]["image"])
    # A Box image observation in the blind setting is y as it is too.
    boxed = AcquisitionWrapper(image_only(), 0.1)
    assert boxed.observation_space["y"] == CueImage.observation_space["image"]
    # The rooms without their doors: y is the goal alone.
    rooms = AcquisitionWrapper(gym.make("Rooms2x2-v0"), 1.0, ["position"], exclude=["doors"])
    assert rooms.observation_space["y"].shape == gym.make("Rooms2x2-v0").observation_space["goal"].shape


def test_a_key_that_cannot_be_flattened_is_named_with_the_way_to_leave_it_out() -> None:
    with pytest.raises(TypeError, match=r"key 'mission': a Text observation cannot be flattened.*exclude=\['mission'\]"):
        AcquisitionWrapper(CueImage(), 0.1)
    with pytest.raises(TypeError, match=r"^the observation's key 'mission': a Text observation cannot be flattened into x"):
        AcquisitionWrapper(CueImage(), 0.1, ["mission"])  # asked for in x: named the same way


@pytest.mark.parametrize(
    ("build", "error", "match"),
    [
        (lambda: AcquisitionWrapper(CueImage(), 0.1, exclude=["missing"]), KeyError, r"exclude keys \['missing'\] are not"),
        (lambda: AcquisitionWrapper(CueImage(), 0.1, exclude="mission"), TypeError, "write \\['mission'\\]"),
        (lambda: AcquisitionWrapper(gym.make("CartPole-v1"), 0.1, exclude=["a"]), TypeError, "this observation is a Box"),
        (
            lambda: AcquisitionWrapper(gym.make("Rooms2x2-v0"), 1.0, ["position"], exclude=["position"]),
            ValueError,
            "both in low_level and in exclude",
        ),
        (lambda: BONN("BonnPolicy", "Rooms2x2-v0", exclude=["door"]), KeyError, r"exclude keys \['door'\]"),
        (lambda: BONN("BonnPolicy", CueImage(), exclude=["mission"]), TypeError, r"VecEnvs cannot hold .*'mission', a Text"),
        (lambda: BONN("BonnPolicy", CueImage, exclude=["mission"]), TypeError, r"exclude=\['mission'\]"),
    ],
)
def test_exclude_bad_input(build, error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        build()


def test_exclude_at_the_vecenv_level_is_the_wrappers() -> None:
    venv = AcquisitionVecEnv(make_vec_env("Rooms2x2-v0", n_envs=2, seed=0), 1.0, ["position"], exclude=["doors"])
    wrapped = make_vec_env(
        "Rooms2x2-v0",
        n_envs=2,
        seed=0,
        wrapper_class=AcquisitionWrapper,
        wrapper_kwargs={"acquisition_cost": 1.0, "low_level": ["position"], "exclude": ["doors"]},
    )
    assert venv.observation_space == wrapped.observation_space
    a, b = venv.reset(), wrapped.reset()
    actions = np.random.default_rng(0).integers(0, [2, 4], size=(20, 2, 2))
    for step in actions:
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
        a, b = venv.step(step)[0], wrapped.step(step)[0]
    model = BONN("BonnPolicy", "Rooms2x2-v0", acquisition_cost=1.0, low_level=["position"], exclude=["doors"], seed=0)
    assert model.observation_space == venv.observation_space


def test_the_default_representations_are_the_papers_layers() -> None:
    model = BONN("BonnPolicy", "CartPole-v1", seed=0)
    assert [type(m) for m in model.policy.x_net] == [th.nn.Linear, th.nn.ReLU]
    assert [type(m) for m in model.policy.y_net] == [th.nn.Linear, th.nn.ReLU]
    assert isinstance(model.policy.rollout_stepper(1), KernelStepper)


@pytest.mark.parametrize("fast", [True, False])
def test_a_cnn_y_acts_through_torch_and_its_sampled_log_probs_are_recomputed(fast: bool) -> None:
    model = BONN("BonnPolicy", cue_vec_env(), seed=0, policy_kwargs={**CNN, "fast": fast})
    assert isinstance(model.env, VecTransposeImage)  # SB3's: y is channels first for the CNN
    assert model.observation_space["y"].shape == (1, SIDE, SIDE)
    assert isinstance(model.policy.y_net, SmallCNN)
    assert model.policy.numpy_kernel() is None
    assert not isinstance(model.policy.rollout_stepper(8), KernelStepper)
    batch = collect(model)
    sigma = batch.actions[..., 0].bool() & batch.mask
    assert 0 < sigma.sum() < batch.mask.sum()
    with th.no_grad():
        ev = model.policy.evaluate_episodes(batch.observations, batch.actions)
        # y reaches nothing where it was not bought: other images there change nothing.
        noise = th.randint(0, 256, batch.observations["y"].shape, dtype=th.uint8)
        y = th.where(sigma[..., None, None, None], batch.observations["y"], noise)
        ev_noise = model.policy.evaluate_episodes({**batch.observations, "y": y}, batch.actions)
    mask = batch.mask
    th.testing.assert_close(ev.log_prob[mask], batch.log_probs[mask], rtol=1e-5, atol=1e-5)
    th.testing.assert_close(ev.log_prob, ev_noise.log_prob, rtol=0, atol=0)


def test_the_fast_update_has_the_reference_gradients_with_a_cnn() -> None:
    fast = BONN("BonnPolicy", cue_vec_env(), seed=0, policy_kwargs={**CNN, "fast": True})
    reference = BONN("BonnPolicy", cue_vec_env(), seed=0, policy_kwargs={**CNN, "fast": False})
    reference.policy.load_state_dict(fast.policy.state_dict())
    batch = collect(fast)
    grads = []
    for model in (fast, reference):
        model.policy.zero_grad()
        ev = model.policy.evaluate_episodes(batch.observations, batch.actions)
        (ev.log_prob * batch.mask).sum().backward()
        grads.append({n: p.grad.clone() for n, p in model.policy.named_parameters() if p.grad is not None})
    assert any(n.startswith("y_net.cnn") for n in grads[0])
    for name in grads[0]:
        th.testing.assert_close(grads[0][name], grads[1][name], rtol=1e-4, atol=1e-5, msg=name)


def test_the_kernel_takes_a_flattened_image_y_as_the_torch_step_does() -> None:
    """Without an extractor an image y goes through the paper's layer, flattened and divided by 255, on both paths."""
    model = BONN("BonnPolicy", cue_vec_env(n_envs=4), seed=0)
    kernel = model.policy.numpy_kernel()
    assert kernel is not None
    assert model.policy.y_net[0].in_features == SIDE * SIDE
    obs = model.env.reset()
    state_t = model.policy.initial_state(4)
    state_n = tuple(np.zeros((4, s), np.float32) for s in model.policy.state_sizes)
    rng = np.random.default_rng(0)
    for _ in range(12):
        u = rng.random((4, 3))
        with th.no_grad():
            a_t, lp_t, state_t = model.policy.step(
                {k: th.as_tensor(v) for k, v in obs.items()}, state_t, uniforms=th.as_tensor(u)
            )
        a_n, lp_n, state_n = kernel.step(obs, state_n, u)
        np.testing.assert_array_equal(a_n, a_t.numpy())
        np.testing.assert_allclose(lp_n, lp_t.numpy(), rtol=1e-5, atol=1e-6)
        obs, _, dones, _ = model.env.step(a_n)
        state_t = model.policy.reset_state(state_t, th.as_tensor(dones))
        state_n = tuple(np.where(dones[:, None], 0.0, s).astype(np.float32) for s in state_n)


def test_an_extractor_for_x() -> None:
    model = BONN("BonnPolicy", "CartPole-v1", seed=0, policy_kwargs={"x_extractor_class": FlattenExtractor, "fast": True})
    assert model.policy.actor_gru.input_size == 2  # x, the previous action of CartPole's 2, as it is
    batch = collect(model)
    with th.no_grad():
        ev = model.policy.evaluate_episodes(batch.observations, batch.actions)
    th.testing.assert_close(ev.log_prob[batch.mask], batch.log_probs[batch.mask], rtol=1e-5, atol=1e-5)


def with_policy_kwargs(env: Any, **policy_kwargs: Any) -> Any:
    return lambda: BONN("BonnPolicy", env() if callable(env) else env, policy_kwargs=policy_kwargs)


@pytest.mark.parametrize(
    ("build", "error", "match"),
    [
        (with_policy_kwargs(cue_vec_env, y_extractor_class=NatureCNN), ValueError, "NatureCNN cannot take y"),
        (with_policy_kwargs("CartPole-v1", y_extractor_class=SmallCNN), ValueError, "SmallCNN cannot take y"),
        (with_policy_kwargs(cue_vec_env, x_extractor_class=SmallCNN), ValueError, "SmallCNN cannot take x"),
        (with_policy_kwargs("CartPole-v1", y_extractor_class=th.nn.Linear), TypeError, "BaseFeaturesExtractor"),
        (
            lambda: RPG("GruPolicy", "CartPole-v1", policy_kwargs={"features_extractor_class": SmallCNN}),
            ValueError,
            "SmallCNN cannot take the observation",
        ),
    ],
)
def test_an_extractor_that_cannot_take_its_space_is_refused_before_training(build, error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        build()


def test_rpg_takes_a_cnn_and_acts_through_torch_on_images() -> None:
    model = RPG("GruPolicy", image_only, n_envs=4, seed=0, policy_kwargs={"features_extractor_class": SmallCNN})
    assert model.policy.numpy_kernel() is None
    batch = collect(model, 4)
    with th.no_grad():
        ev = model.policy.evaluate_episodes(batch.observations, batch.actions)
    th.testing.assert_close(ev.log_prob[batch.mask], batch.log_probs[batch.mask], rtol=1e-5, atol=1e-5)
    # Flattened, an image is still divided by 255 in torch: the kernel, which would not, stays out.
    assert RPG("GruPolicy", image_only, seed=0).policy.numpy_kernel() is None


def test_a_model_with_an_extractor_saves_and_loads(tmp_path) -> None:
    model = BONN("BonnPolicy", cue_vec_env(n_envs=2), seed=0, policy_kwargs=CNN)
    model.save(tmp_path / "cnn.zip")
    loaded = BONN.load(tmp_path / "cnn.zip", env=cue_vec_env(n_envs=2))
    assert isinstance(loaded.policy.y_net, SmallCNN)
    obs = loaded.env.reset()
    a, _ = model.predict(obs, deterministic=True)
    b, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(a, b)


def acquisitions_by_step(model: BONN, n_episodes: int = 200) -> tuple[float, np.ndarray]:
    """The mean task reward and the acquisition rate at each step of the episode."""
    env = model.prepare_env(cue_vec_env(n_envs=8, seed=10_000, cost=model.acquisition_cost))
    obs, state = env.reset(), None
    starts = np.ones(8, dtype=bool)
    t = np.zeros(8, dtype=int)
    acquired, steps, returns, total = np.zeros(LENGTH), np.zeros(LENGTH), [], np.zeros(8)
    th.manual_seed(0)
    while len(returns) < n_episodes:
        actions, state = model.predict(obs, state, starts)
        obs, _, dones, infos = env.step(actions)
        for i, info in enumerate(infos):
            acquired[t[i]] += info["acquired"]
            steps[t[i]] += 1
            total[i] += info["task_reward"]
            if dones[i]:
                returns.append(total[i])
                total[i] = 0.0
        t, starts = np.where(dones, 0, t + 1), dones
    return float(np.mean(returns)), acquired / steps


def test_bonn_with_a_cnn_learns_the_cue_and_looks_where_it_is() -> None:
    """Chance is 1 of 4; the cue, seen only through y at the first step, is worth 4, and looking later is worth nothing."""
    start = time.perf_counter()
    model = BONN(
        "BonnPolicy",
        cue_vec_env(n_envs=16, cost=0.5),
        n_episodes=32,
        learning_rate=0.03,
        cost_delay=0.2,  # free looks at first, so that the CNN learns the cue before the gate learns its price
        seed=0,
        policy_kwargs=CNN,
    )
    model.learn(total_timesteps=20_000)
    reward, by_step = acquisitions_by_step(model)
    print(f"reward {reward:.2f}, acquisitions by step {np.round(by_step, 2)}, {time.perf_counter() - start:.1f} s")
    assert reward > 3.0
    assert by_step[0] > 0.85
    assert by_step[1:].max() < 0.1
    result = evaluate(model, cue_vec_env(n_envs=8, seed=10_000, cost=0.5), n_eval_episodes=50, seed=0)
    assert result["reward_mean"] > 3.0
    assert 0.2 < result["obs_fraction"] < 0.3  # about one look in four steps

"""Continuous (Box) actions: the joint action, the Gaussian actor on both paths, the bad input, a learning test."""

import re
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from test_fast_path import assert_same_update, collect

from sb3_bonn import BONN, RPG, AcquisitionWrapper, ActionNoiseWrapper, evaluate
from sb3_bonn.common.distributions import gaussian_log_prob_entropy
from sb3_bonn.common.vec_env import AcquisitionVecEnv

HORIZON, SPEED = 10, 0.25


class ReachTarget(gym.Env):
    """
    One dimension, ``HORIZON`` steps: the agent starts at 0 and moves by ``SPEED * a`` for an
    action ``a`` in [-1, 1] (the environment clips, as gymnasium's do); the target is -0.5 or 0.5,
    drawn at each reset, and the reward at each step is ``-|position - target|``. The observation
    is ``(position, target)``.

    Standing still scores -5 an episode, the best policy -0.25 (two full steps, then none): a
    policy must learn which way the target is, which BONN in the blind setting learns only by
    acquiring ``y``.
    """

    observation_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
    action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.t, self.position = 0, 0.0
        self.target = float(self.np_random.choice([-0.5, 0.5]))
        return self._obs(), {}

    def _obs(self) -> np.ndarray:
        return np.array([self.position, self.target], dtype=np.float32)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        move = float(np.clip(np.asarray(action, dtype=np.float64)[0], -1.0, 1.0))
        self.position = float(np.clip(self.position + SPEED * move, -1.0, 1.0))
        self.t += 1
        return self._obs(), -abs(self.position - self.target), False, self.t >= HORIZON, {}


class Unbounded(ReachTarget):
    action_space = spaces.Box(-np.inf, np.inf, (1,), dtype=np.float32)


def test_reach_target_pays_what_its_docstring_says() -> None:
    env = ReachTarget()
    for plan, total in (([0.0] * HORIZON, -5.0), ([1.0, 1.0] + [0.0] * (HORIZON - 2), -0.25)):
        env.reset(seed=0)
        sign = np.sign(env.target)
        assert sum(env.step(np.array([sign * a]))[1] for a in plan) == pytest.approx(total)


# ----------------------------------------------------------------------------- the joint action
def test_the_joint_action_of_a_box_thresholds_sigma_clips_a_and_feeds_its_value_to_x() -> None:
    env = AcquisitionWrapper(gym.make("Pendulum-v1"), acquisition_cost=0.5)
    assert env.action_space == spaces.Box(np.array([0, -2], np.float32), np.array([1, 2], np.float32), dtype=np.float32)
    assert env.observation_space["x"] == spaces.Box(-2.0, 2.0, (1,), dtype=np.float32)  # blind: the previous action
    raw = gym.make("Pendulum-v1")
    obs, _ = env.reset(seed=3)
    raw_obs, _ = raw.reset(seed=3)
    np.testing.assert_array_equal(obs["x"], [0.0])
    np.testing.assert_array_equal(obs["y"], raw_obs)
    # sigma is 1 from 0.5 up; a beyond the bounds reaches the environment clipped, and x shows the clipped value.
    for action, sigma, carried_out in (([0.49, 5.0], 0, 2.0), ([0.5, -0.75], 1, -0.75), ([1.0, -9.0], 1, -2.0)):
        obs, reward, _, _, info = env.step(np.array(action, dtype=np.float32))
        raw_obs, raw_reward, *_ = raw.step(np.array([carried_out], dtype=np.float32))
        np.testing.assert_array_equal(obs["x"], [carried_out])
        np.testing.assert_array_equal(obs["y"], raw_obs)
        assert info["acquired"] == sigma
        assert reward == pytest.approx(raw_reward - 0.5 * sigma)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([1.0, np.nan], dtype=np.float32))
    with pytest.raises(ValueError, match="rows of Box"):
        env.step(np.array([1.0], dtype=np.float32))


class OneSided(ReachTarget):
    """A Box whose bounds leave 0 out on both sides: [0.5, 0.8] and [-3, -1]."""

    action_space = spaces.Box(np.array([0.5, -3.0], np.float32), np.array([0.8, -1.0], np.float32), dtype=np.float32)


def test_the_previous_action_part_of_x_spans_the_box_and_the_blank() -> None:
    # x starts an episode with zeros, then holds the clipped action: its bounds span both, and no more.
    env = AcquisitionWrapper(OneSided(), acquisition_cost=0.5)
    previous = env.observation_space["x"]
    np.testing.assert_array_equal(previous.low, [0.0, -3.0])
    np.testing.assert_array_equal(previous.high, np.array([0.8, 0.0], np.float32))
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    obs = env.step(np.array([1.0, 0.6, -9.0], np.float32))[0]
    np.testing.assert_array_equal(obs["x"], np.array([0.6, -3.0], np.float32))
    assert env.observation_space.contains(obs)


def test_the_vec_env_acquisition_step_takes_box_actions_as_the_wrapper_does() -> None:
    n = 3
    by_wrapper = make_vec_env("Pendulum-v1", n_envs=n, seed=7, wrapper_class=AcquisitionWrapper,
                              wrapper_kwargs={"acquisition_cost": 0.3, "low_level": [2]})  # fmt: skip
    by_vec_env = AcquisitionVecEnv(make_vec_env("Pendulum-v1", n_envs=n, seed=7), 0.3, [2])
    assert by_vec_env.observation_space == by_wrapper.observation_space
    assert by_vec_env.action_space == by_wrapper.action_space
    by_wrapper.reset()
    by_vec_env.reset()
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(450):  # past Pendulum's 200-step limit, twice
        actions = np.stack([rng.random(n), rng.uniform(-3.0, 3.0, n)], axis=-1).astype(np.float32)
        obs_w, rew_w, done_w, info_w = by_wrapper.step(actions)
        obs_v, rew_v, done_v, info_v = by_vec_env.step(actions)
        for key in obs_w:
            np.testing.assert_array_equal(obs_w[key], obs_v[key])
        np.testing.assert_allclose(rew_w, rew_v, rtol=1e-6)
        np.testing.assert_array_equal(done_w, done_v)
        for iw, iv in zip(info_w, info_v, strict=True):
            assert iw["acquired"] == iv["acquired"] == int(iw["acquired"])
            if "terminal_observation" in iw:
                for key in obs_w:
                    np.testing.assert_array_equal(iw["terminal_observation"][key], iv["terminal_observation"][key])
        ended += done_w.sum()
    assert ended == 2 * n
    # At an episode's start x's previous action is 0 again.
    assert np.all(obs_v["x"][:, -1] == np.clip(actions[:, 1], -2, 2))


class HalfBounded(ReachTarget):
    action_space = spaces.Box(np.array([-1.0], np.float32), np.array([np.inf], np.float32), dtype=np.float32)


@pytest.mark.parametrize(
    ("make", "who"),
    [
        (lambda: AcquisitionWrapper(Unbounded(), 0.5), "AcquisitionWrapper"),
        (lambda: AcquisitionVecEnv(make_vec_env(Unbounded, n_envs=2), 0.5), "AcquisitionVecEnv"),
        (lambda: ActionNoiseWrapper(Unbounded(), 0.25), "ActionNoiseWrapper"),
        (lambda: BONN("BonnPolicy", Unbounded, acquisition_cost=0.5), "AcquisitionVecEnv"),
        (lambda: RPG("GruPolicy", Unbounded), "RPG"),
    ],
    ids=["wrapper", "vec-env", "noise", "bonn", "rpg"],
)
def test_a_box_with_infinite_bounds_is_refused_before_any_work(make, who: str) -> None:
    message = (
        f"{who} needs finite bounds on a Box action space, got low=[-inf], high=[inf]: the Gaussian actor's samples "
        "are clipped into the bounds before the environment steps, and BONN's x carries the previous action within "
        "them; declare the bounds the environment accepts"
    )
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        make()


def test_a_box_with_one_infinite_bound_is_refused_too() -> None:
    with pytest.raises(
        ValueError, match=r"^ActionNoiseWrapper needs finite bounds on a Box action space, got low=\[-1\.\], high=\[inf\]"
    ):
        ActionNoiseWrapper(HalfBounded(), 0.25)


def test_a_box_of_more_than_one_axis_is_refused() -> None:
    class Square(ReachTarget):
        action_space = spaces.Box(-1.0, 1.0, (2, 2), dtype=np.float32)

    for make, who in (
        (lambda: AcquisitionWrapper(Square(), 0.5), "AcquisitionWrapper"),
        (lambda: ActionNoiseWrapper(Square(), 0.5), "ActionNoiseWrapper"),
        (lambda: RPG("GruPolicy", Square), "RPG"),
    ):
        with pytest.raises(
            ValueError, match=rf"^{who} takes a Box action space of one axis, shape \(d,\); got shape \(2, 2\)$"
        ):
            make()


def test_action_noise_on_a_box_is_a_uniform_action_with_probability_epsilon() -> None:
    env = ActionNoiseWrapper(gym.make("Pendulum-v1"), epsilon=0.25)
    env.reset(seed=0)
    chosen = np.array([1.5], dtype=np.float32)
    replaced, carried_out = [], []
    for _ in range(4000):
        env.unwrapped.state = np.array([0.0, 0.0])
        _, _, _, _, info = env.step(chosen)
        replaced.append(info["action_replaced"])
        carried_out.append(env.unwrapped.last_u)
    replaced_arr, carried = np.array(replaced), np.array(carried_out, dtype=np.float64).ravel()
    assert replaced_arr.mean() == pytest.approx(0.25, abs=0.03)
    assert np.all(carried[~replaced_arr] == 1.5)
    random = carried[replaced_arr]
    assert random.min() >= -2.0
    assert random.max() <= 2.0
    assert random.mean() == pytest.approx(0.0, abs=0.15)
    assert random.std() == pytest.approx(4 / np.sqrt(12), abs=0.1)
    never = ActionNoiseWrapper(gym.make("Pendulum-v1"), epsilon=0.0)
    never.reset(seed=0)
    assert not any(never.step(chosen)[4]["action_replaced"] for _ in range(50))


# ----------------------------------------------------------------------------- the Gaussian actor
BONN_CONFIGS = {
    "gru": {},
    "linear": {"option_model": "linear"},
    "d-bonn": {"n_options": 3},
    "coin": {"gate": "coin", "gate_rate": 0.3},
    "periodic": {"gate": "periodic", "gate_rate": 0.3},
}


def model_of(algo: str, config: dict, fast: bool = True, log_std_init: float = 0.0) -> BONN | RPG:
    kwargs = {**config, "fast": fast, "log_std_init": log_std_init}
    if algo == "rpg":
        return RPG("GruPolicy", ReachTarget, n_envs=4, seed=0, policy_kwargs=kwargs)
    return BONN("BonnPolicy", ReachTarget, acquisition_cost=0.1, n_envs=4, seed=0, policy_kwargs=kwargs)


CONFIGS = [("bonn", name) for name in BONN_CONFIGS] + [("rpg", "gru")]


def config_of(algo: str, name: str) -> dict:
    return BONN_CONFIGS[name] if algo == "bonn" else {}


@pytest.mark.parametrize(("algo", "name"), CONFIGS)
def test_the_kernel_step_is_the_torch_step_for_the_same_draws(algo: str, name: str) -> None:
    model = model_of(algo, config_of(algo, name))
    policy, env = model.policy, model.env
    kernel = policy.numpy_kernel()
    assert kernel is not None
    obs = env.reset()
    state_t = policy.initial_state(env.num_envs)
    state_n = tuple(np.zeros((env.num_envs, s), np.float32) for s in policy.state_sizes)
    rng = np.random.default_rng(0)
    for _ in range(25):
        u = rng.random((env.num_envs, kernel.n_draws))
        with th.no_grad():
            tensors = {k: th.as_tensor(v) for k, v in obs.items()} if isinstance(obs, dict) else th.as_tensor(obs)
            a_t, lp_t, state_t = policy.step(tensors, state_t, uniforms=th.as_tensor(u))
        a_n, lp_n, state_n = kernel.step(obs, state_n, u)
        assert a_n.dtype == np.float32
        assert a_t.dtype == th.float32
        np.testing.assert_allclose(a_n, a_t.numpy(), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(lp_n, lp_t.numpy(), rtol=1e-5, atol=1e-5)
        for s_n, s_t in zip(state_n, state_t, strict=True):
            np.testing.assert_allclose(s_n, s_t.numpy(), rtol=1e-5, atol=1e-6)
        obs, _, dones, _ = env.step(policy.env_actions(a_n))
        state_t = policy.reset_state(state_t, th.as_tensor(dones))
        state_n = tuple(np.where(dones[:, None], 0.0, s).astype(np.float32) for s in state_n)


@pytest.mark.parametrize(("algo", "name"), CONFIGS)
@pytest.mark.parametrize("fast", [True, False], ids=["fast", "reference"])
def test_the_update_recomputes_the_log_probs_of_the_unclipped_samples(algo: str, name: str, fast: bool) -> None:
    # A wide Gaussian: about a third of its samples fall outside [-1, 1].
    model = model_of(algo, config_of(algo, name), fast, log_std_init=0.5)
    batch = collect(model)
    policy = model.policy
    mask = batch.mask
    sample = batch.actions[..., 1:2] if algo == "bonn" else batch.actions[..., :1]
    outside = (sample.abs() > 1.0)[..., 0] & mask
    assert outside.float().sum() / mask.sum() > 0.1  # recorded as drawn, not clipped
    with th.no_grad():
        ev = policy.evaluate_episodes(batch.observations, batch.actions)
    th.testing.assert_close(ev.log_prob[mask], batch.log_probs[mask], rtol=1e-5, atol=1e-5)
    # The Gaussian part by hand, on the unclipped values: the entropy is that of N(., exp(0.5)^2).
    entropy = 0.5 + 0.5 * np.log(2 * np.pi) + 0.5
    gate = 0.0 if algo == "rpg" else ev.gate_entropy
    th.testing.assert_close(ev.entropy - gate, th.full_like(ev.entropy, entropy) + _index_entropy(ev, policy, batch))
    if algo == "bonn":
        # x carries the previous action as the environment received it: clipped.
        x = batch.observations["x"][1:, ..., -1][mask[1:]]
        assert x.abs().max() <= 1.0
        assert (x.abs() == 1.0).any()
    _, g = gaussian_log_prob_entropy(th.zeros(1), th.tensor([0.5]), th.zeros(1))
    assert g.item() == pytest.approx(entropy)


def _index_entropy(ev: Any, policy: Any, batch: Any) -> th.Tensor:
    """D-BONN's part of the entropy (its option index on acquisition steps), zero otherwise."""
    if getattr(policy, "n_options", None) is None:
        return th.zeros_like(ev.entropy)
    with th.no_grad():
        x_repr = policy.x_net(batch.observations["x"])
        y_repr = policy.y_net(batch.observations["y"])
        log_p = th.log_softmax(policy._option_scores(x_repr, y_repr), dim=-1)
    return -(log_p.exp() * log_p).sum(-1) * batch.actions[..., 0]


@pytest.mark.parametrize(("algo", "name"), CONFIGS)
def test_the_fast_update_has_the_reference_values_and_gradients(algo: str, name: str) -> None:
    fast, reference = model_of(algo, config_of(algo, name), True), model_of(algo, config_of(algo, name), False)
    grads = assert_same_update(fast, reference, collect(fast))
    assert grads["log_std"].abs().sum() > 0


def test_the_periodic_gate_acquires_on_its_schedule_with_box_actions() -> None:
    model = model_of("bonn", {"gate": "periodic", "gate_rate": 0.25})
    batch = collect(model)
    sigma = batch.actions[..., 0].numpy()
    expected = (np.ceil((np.arange(HORIZON) + 1) * 0.25) > np.ceil(np.arange(HORIZON) * 0.25)).astype(np.float32)
    np.testing.assert_array_equal(sigma, np.broadcast_to(expected[:, None], sigma.shape))


@pytest.mark.parametrize("algo", ["bonn", "rpg"])
def test_predict_and_evaluate_policy_carry_box_actions(algo: str, tmp_path) -> None:
    model = model_of(algo, {}, log_std_init=1.0)
    env = model.prepare_env(ReachTarget, n_envs=3, seed=0)
    obs = env.reset()
    actions, state = model.predict(obs, episode_start=np.ones(3, dtype=bool))
    assert actions.shape == (3, *env.action_space.shape)
    assert actions.dtype == np.float32
    assert env.action_space.contains(actions[0])  # clipped into the bounds: std e^1 draws fall outside
    # Deterministic: the mean, sigma the more likely choice.
    mean, _ = model.predict(obs, state, episode_start=np.ones(3, dtype=bool), deterministic=True)
    with th.no_grad():
        recorded, _, _ = model.policy.step(model.policy.obs_to_tensor(obs)[0], model.policy.initial_state(3), True)
    np.testing.assert_allclose(mean, model.policy.env_actions(recorded.numpy()), rtol=1e-6)
    rewards, lengths = evaluate_policy(model, env, n_eval_episodes=4, return_episode_rewards=True)
    # Whole episodes, scored by the task's reward (at most 1.5 from the target a step).
    assert lengths == [HORIZON] * 4
    assert all(-1.5 * HORIZON <= r <= 0.0 for r in rewards)
    model.save(tmp_path / "model.zip")
    loaded = type(model).load(tmp_path / "model.zip")
    again, _ = loaded.predict(obs, episode_start=np.ones(3, dtype=bool), deterministic=True)
    np.testing.assert_array_equal(again, mean)


# ----------------------------------------------------------------------------- learning
def test_rpg_learns_to_reach_the_target() -> None:
    model = RPG("GruPolicy", ReachTarget, n_envs=16, n_episodes=32, seed=0, learning_rate=0.01, gamma=0.9)
    model.learn(40_000)
    result = evaluate(model, ReachTarget, n_eval_episodes=50, seed=0)
    assert result["reward_mean"] >= -2.0  # standing still: -5, a random policy about -6


def test_blind_bonn_learns_to_reach_the_target_by_acquiring() -> None:
    model = BONN("BonnPolicy", ReachTarget, acquisition_cost=0.05, n_envs=16, n_episodes=32, seed=0,
                 learning_rate=0.01, gamma=0.9)  # fmt: skip
    model.learn(40_000)
    result = evaluate(model, ReachTarget, n_eval_episodes=50, seed=0)
    assert result["reward_mean"] >= -2.0  # blind, x only the previous action: the target is in y alone
    assert 0.0 < result["obs_fraction"] < 1.0


def test_a_hard_budget_holds_with_box_actions() -> None:
    model = BONN("BonnPolicy", ReachTarget, acquisition_cost=0.0, max_acquisitions=2, n_envs=4, seed=0)
    batch = collect(model)
    acquired = (batch.actions[..., 0] * batch.mask).sum(dim=0)
    assert acquired.max() == 2  # the learned gate starts near 0.5: it spends the budget
    assert (batch.observations["can_acquire"][..., 0][batch.actions[..., 0] == 1] == 1).all()

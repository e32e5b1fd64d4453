import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_bonn import BONN, RPG, AcquisitionWrapper, BonnPolicy


def rollout(policy, env: AcquisitionWrapper, seed: int, perturb: np.ndarray | None = None):
    """One episode with the policy; where ``perturb[t]`` is set, y_t is replaced by noise."""
    obs, _ = env.reset(seed=seed)
    state = policy.initial_state(1)
    noise = np.random.default_rng(seed)
    actions, states = [], []
    done, t = False, 0
    th.manual_seed(seed)
    while not done:
        if perturb is not None and t < len(perturb) and perturb[t]:
            obs = {"x": obs["x"], "y": noise.normal(0, 100, obs["y"].shape).astype(np.float32)}
        tensors = {k: th.as_tensor(v)[None] for k, v in obs.items()}
        with th.no_grad():
            action, _, state = policy.step(tensors, state)
        actions.append(action[0].numpy())
        states.append(th.cat(state, dim=-1)[0].numpy())
        obs, _, terminated, truncated, _ = env.step(action[0].numpy())
        done, t = terminated or truncated, t + 1
    return np.array(actions), np.array(states)


@pytest.mark.parametrize("kwargs", [{"option_model": "gru"}, {"option_model": "linear"}, {"n_y": None}])
def test_y_has_no_influence_without_acquisition(kwargs: dict) -> None:
    model = BONN("BonnPolicy", "CartPole-v1", acquisition_cost=0.1, seed=0, policy_kwargs=kwargs)
    if kwargs.get("n_y", 5) is None:  # y enters the option model raw: 5 + 4 inputs for the GRU
        assert model.policy.option_net.weight_ih.shape == (3 * 5, 5 + 4)
    env = AcquisitionWrapper(gym.make("CartPole-v1"), 0.1)
    for seed in range(5):
        actions, states = rollout(model.policy, env, seed)
        not_acquired = actions[:, 0] == 0
        assert 0 < not_acquired.sum() < len(actions)  # both kinds of step are exercised
        actions_p, states_p = rollout(model.policy, env, seed, perturb=not_acquired)
        np.testing.assert_array_equal(actions, actions_p)
        np.testing.assert_array_equal(states, states_p)
        # ...while perturbing y on the acquiring steps does change the states.
        _, states_q = rollout(model.policy, env, seed, perturb=~not_acquired)
        first = int(np.argmax(~not_acquired))
        assert not np.array_equal(states[first], states_q[first])


@pytest.mark.parametrize("algo", ["BonnPolicy", "DiscreteBonnPolicy", "GruPolicy"])
def test_recurrent_predict_contract(algo: str) -> None:
    model = (
        RPG("GruPolicy", "CartPole-v1", seed=0)
        if algo == "GruPolicy"
        else BONN(algo, "CartPole-v1", acquisition_cost=0.5, seed=0)
    )
    env = model.prepare_env("CartPole-v1", n_envs=3, seed=0)
    obs = env.reset()
    actions, state = model.predict(obs, state=None, episode_start=np.ones(3, dtype=bool), deterministic=True)
    assert actions.shape == (*env.action_space.shape[:0], 3, *env.action_space.shape)
    assert all(s.shape == (3, size) for s, size in zip(state, model.policy.state_sizes, strict=True))
    # A state with episode_start set is reset: the same as starting from no state at all.
    garbage = tuple(np.full_like(s, 3.0) for s in state)
    again, state_again = model.predict(obs, state=garbage, episode_start=np.ones(3, dtype=bool), deterministic=True)
    np.testing.assert_array_equal(actions, again)
    for a, b in zip(state, state_again, strict=True):
        np.testing.assert_allclose(a, b)
    # ...and without episode_start the state matters.
    _, state_cont = model.predict(obs, state=garbage, episode_start=np.zeros(3, dtype=bool), deterministic=True)
    assert not np.allclose(state_cont[0], state[0])
    # A single, non-vectorised observation gives a single action.
    single = {k: v[0] for k, v in obs.items()} if isinstance(obs, dict) else obs[0]
    one, _ = model.predict(single, deterministic=True)
    assert one.shape == env.action_space.shape
    # SB3's evaluate_policy runs the recurrent contract unchanged.
    rewards, lengths = evaluate_policy(model, env, n_eval_episodes=3, return_episode_rewards=True)
    assert len(rewards) == 3
    for reward, length in zip(rewards, lengths, strict=True):
        # Whole episodes, scored by the task's reward (CartPole's 1 a step): the Monitor sits
        # under the acquisition wrapper, so BONN's costs are not in SB3's episode statistics.
        assert length >= 8
        assert reward == length


def test_policies_reject_wrong_spaces_and_sizes() -> None:
    with pytest.raises(TypeError, match=r"Dict\(x=Box, y=Box\)"):
        RPG(BonnPolicy, "CartPole-v1")
    with pytest.raises(TypeError, match="Discrete or a Box action space"):
        RPG(
            "GruPolicy",
            make_vec_env("CartPole-v1", wrapper_class=AcquisitionWrapper, wrapper_kwargs={"acquisition_cost": 0.5}),
        )
    with pytest.raises(ValueError, match="n_x, n_y and n_gru"):
        BONN("BonnPolicy", "CartPole-v1", policy_kwargs={"n_x": 0})


def one_step(policy: BonnPolicy, x: th.Tensor, y: th.Tensor, h_prev: th.Tensor, o_last: th.Tensor):
    """A step of the policy from the state (h_prev, o_last) at t = 3."""
    counters = th.tensor([[0.0, 3.0]]).expand(len(x), 2)
    with th.no_grad():
        return policy.step({"x": x, "y": y}, (h_prev, o_last, counters))


@pytest.mark.parametrize("option_model", ["gru", "linear"])
def test_an_acquisition_resets_the_actor_to_the_new_option(option_model: str) -> None:
    # Section 4.1: on acquisition h_t = o_t, o_t = gru_opt([x_t, y_t], o_last) (or tanh(W [x_t, y_t])),
    # whatever h_{t-1}; without one h_t = gru(x_t, h_{t-1}) and the option is kept.
    th.manual_seed(0)
    policy = BONN("BonnPolicy", "CartPole-v1", seed=0, policy_kwargs=dict(option_model=option_model)).policy
    x, y = th.tensor([[1.0, 0.0], [0.0, 1.0]]), th.randn(2, 4)  # blind: x is the previous action; y: 4 numbers
    o_last = th.randn(2, 5)
    th.nn.init.constant_(policy.acquisition_net.bias, 50.0)  # sigma = 1 on every step
    _, _, (h_a, o_a, _) = one_step(policy, x, y, th.randn(2, 5), o_last)
    _, _, (h_b, _, _) = one_step(policy, x, y, th.randn(2, 5), o_last)
    with th.no_grad():
        option_in = th.cat([policy.x_net(x), policy.y_net(y)], dim=-1)
        net = policy.option_net
        by_hand = net(option_in, o_last) if option_model == "gru" else th.tanh(net[0](option_in))
    th.testing.assert_close(h_a, by_hand)
    th.testing.assert_close(h_b, by_hand)  # h_{t-1} is forgotten
    th.testing.assert_close(o_a, by_hand)
    _, _, (h_c, _, _) = one_step(policy, x, y, th.randn(2, 5), o_last + 1.0)
    assert (option_model == "gru") == (not th.allclose(h_c, by_hand))  # the GRU option model reads o_last
    th.nn.init.constant_(policy.acquisition_net.bias, -50.0)  # sigma = 0
    h_prev = th.randn(2, 5)
    _, _, (h_d, o_d, _) = one_step(policy, x, y, h_prev, o_last)
    with th.no_grad():
        th.testing.assert_close(h_d, policy.actor_gru(policy.x_net(x), h_prev))
    th.testing.assert_close(o_d, o_last)


def test_the_gate_reads_the_last_state_and_x() -> None:
    # P(sigma_t = 1) = sigmoid(w . [h_{t-1}, x_t] + b), with the weights set by hand.
    policy = BONN("BonnPolicy", "CartPole-v1", seed=0).policy
    w = th.linspace(-1.0, 1.0, 5 + 5)
    with th.no_grad():
        policy.acquisition_net.weight.copy_(w[None])
        policy.acquisition_net.bias.fill_(0.3)
    x, y = th.tensor([[0.0, 1.0]]), th.randn(1, 4)
    h_prev = th.randn(1, 5)
    with th.no_grad():
        p = th.sigmoid(w @ th.cat([h_prev[0], policy.x_net(x)[0]]) + 0.3)
    th.manual_seed(1)
    n = 4000
    big = one_step(policy, x.expand(n, 2), y.expand(n, 4), h_prev.expand(n, 5), th.zeros(n, 5))
    assert float(big[0][:, 0].float().mean()) == pytest.approx(float(p), abs=0.025)
    actions, log_p, _ = one_step(policy, x, y, h_prev, th.zeros(1, 5))
    with th.no_grad():
        h = th.where(actions[0, 0].bool(), policy._option(policy.x_net(x), policy.y_net(y), th.zeros(1, 5)),
                     policy.actor_gru(policy.x_net(x), h_prev))  # fmt: skip
        log_p_action = th.log_softmax(policy.action_net(h), -1)[0, actions[0, 1]]
    log_p_sigma = th.log(p) if actions[0, 0] == 1 else th.log1p(-p)
    assert float(log_p) == pytest.approx(float(log_p_sigma + log_p_action), abs=1e-5)  # eq. 4: both choices


def test_predict_resets_only_the_episodes_that_start() -> None:
    model = BONN(
        "BonnPolicy", "CartPole-v1", acquisition_cost=0.5, seed=0, policy_kwargs=dict(gate="periodic", gate_rate=0.25)
    )
    env = model.prepare_env("CartPole-v1", n_envs=3, seed=0)
    obs = env.reset()
    _, fresh_state = model.predict(obs, state=None, episode_start=np.ones(3, dtype=bool), deterministic=True)
    garbage = tuple(np.full_like(s, 3.0) for s in fresh_state)
    _, mixed = model.predict(obs, state=garbage, episode_start=np.array([True, False, True]), deterministic=True)
    for fresh_part, mixed_part in zip(fresh_state, mixed, strict=True):
        np.testing.assert_allclose(mixed_part[[0, 2]], fresh_part[[0, 2]])
        assert not np.allclose(mixed_part[1], fresh_part[1])
    assert mixed[2][1, 1] == 4.0  # the periodic gate's step counter goes on in the episode that did not start
    assert fresh_state[2][0, 1] == 1.0

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_bonn import BONN, RPG, AcquisitionWrapper, evaluate
from sb3_bonn.common.baselines import MovingAverageBaseline, discounted_returns
from sb3_bonn.common.episodic import step_mean
from sb3_bonn.common.rollout import EpisodeTally, obs_fraction
from sb3_bonn.common.vec_env import EpisodeVecEnv, vectorize


def collect(model) -> None:
    """One collection of the model's episode batch, with the current parameters."""
    _, callback = model._setup_learn(10_000, None)
    assert model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_episodes)


def make(algo: str, **kwargs):
    if algo == "bonn":
        return BONN("BonnPolicy", "CartPole-v1", acquisition_cost=0.5, **kwargs)
    if algo == "dbonn":
        return BONN("DiscreteBonnPolicy", "CartPole-v1", acquisition_cost=0.5, **kwargs)
    return RPG("GruPolicy", "CartPole-v1", **kwargs)


def test_discounted_returns_by_hand() -> None:
    rewards = np.array([[1.0, 1.0], [2.0, 1.0], [3.0, 7.0]])
    mask = np.array([[True, True], [True, True], [True, False]])
    returns = discounted_returns(rewards, mask, gamma=0.5)
    # Episode 0: 1 + .5*2 + .25*3, 2 + .5*3, 3. Episode 1 ends after two steps: the 7 is padding.
    np.testing.assert_allclose(returns, [[2.75, 1.5], [3.5, 1.0], [3.0, 0.0]])


def test_moving_average_baseline_by_hand() -> None:
    baseline = MovingAverageBaseline(rate=0.25)
    np.testing.assert_array_equal(baseline(3), [0, 0, 0])
    baseline.update(np.array([[4.0, 2.0], [1.0, 0.0]]), np.array([[True, True], [True, False]]))
    np.testing.assert_allclose(baseline(3), [3.0, 1.0, 0.0])  # first visits initialise
    baseline.update(np.array([[7.0], [5.0], [2.0]]), np.array([[True], [True], [True]]))
    np.testing.assert_allclose(baseline(3), [0.75 * 3 + 0.25 * 7, 0.75 * 1 + 0.25 * 5, 2.0])
    with pytest.raises(ValueError, match="rate"):
        MovingAverageBaseline(rate=0.0)


@pytest.mark.parametrize("algo", ["bonn", "dbonn", "rpg"])
@pytest.mark.parametrize("n_envs", [1, 3])
def test_episodes_are_whole_and_log_probs_recomputed(algo: str, n_envs: int) -> None:
    model = make(algo, n_episodes=5, n_envs=n_envs, seed=1)
    collect(model)
    batch = model.rollout_buffer.get()
    assert len(batch.lengths) == 5
    with th.no_grad():
        evaluation = model.policy.evaluate_episodes(batch.observations, batch.actions)
    mask = batch.mask
    np.testing.assert_allclose(evaluation.log_prob[mask].numpy(), batch.log_probs[mask].numpy(), atol=1e-5)
    np.testing.assert_array_equal(sorted(batch.lengths), sorted(e["l"] for e in model.ep_info_buffer))
    if algo != "rpg":
        # Each recorded episode starts at a reset: no previous action in x at t = 0, one after.
        x = batch.observations["x"]
        assert th.all(x[0] == 0)
        assert th.all(x[1:][mask[1:]].sum(-1) == 1)
        # CartPole pays 1 per step: the task return is the length even though sigma was charged.
        np.testing.assert_allclose(batch.task_rewards.sum(0), batch.lengths)
        sigma = batch.actions[..., 0].numpy() * batch.mask.numpy()
        np.testing.assert_allclose(batch.rewards.sum(0), batch.lengths - 0.5 * sigma.sum(0))


@pytest.mark.parametrize("baseline", ["none", "moving_average", "value"])
def test_policy_loss_by_hand(baseline: str) -> None:
    model = make("bonn", n_episodes=4, n_envs=2, seed=2, baseline=baseline, gamma=0.9)
    model.moving_average.update(np.full((500, 1), 3.0), np.ones((500, 1), dtype=bool))
    collect(model)
    batch = model.rollout_buffer.get()
    mask = batch.mask.numpy()
    returns = np.zeros_like(batch.rewards)
    for b, length in enumerate(batch.lengths):  # the return-to-go, written out
        for t in range(length):
            returns[t, b] = sum(0.9 ** (k - t) * batch.rewards[k, b] for k in range(t, length))
    with th.no_grad():
        values = model.policy.evaluate_episodes(batch.observations, batch.actions).values.numpy()
    base = {"none": 0.0, "moving_average": 3.0, "value": values}[baseline]
    expected = -(batch.log_probs.numpy() * (returns - base) * mask).sum() / mask.sum()
    model.train()
    assert model.logger.name_to_value["train/policy_loss"] == pytest.approx(expected, rel=1e-4)


def test_the_update_is_the_gradient_of_equation_4_by_hand() -> None:
    # With the gate's logit fixed to c and the actor's logits to 0, every log-probability is known:
    # log P(sigma) + log 1/2, and one plain SGD step moves c by lr / N * sum (sigma - p)(R* - b) and
    # the action biases by lr / N * sum (1[a = j] - 1/2)(R* - b), the budgeted return R* of r - 0.5 sigma.
    lr, c = 0.1, 0.4
    model = make("bonn", n_episodes=4, n_envs=2, seed=2, gamma=0.9, max_grad_norm=None, learning_rate=lr,
                 policy_kwargs=dict(optimizer_class=th.optim.SGD))  # fmt: skip
    policy = model.policy
    with th.no_grad():
        for layer, bias in ((policy.acquisition_net, c), (policy.action_net, 0.0)):
            layer.weight.zero_()
            layer.bias.fill_(bias)
    model.moving_average.update(np.full((500, 1), 3.0), np.ones((500, 1), dtype=bool))
    collect(model)
    batch = model.rollout_buffer.get()
    mask = batch.mask.numpy()
    sigma, action = batch.actions[..., 0].numpy(), batch.actions[..., 1].numpy()
    p = 1 / (1 + np.exp(-c))
    log_p = np.where(sigma == 1, np.log(p), np.log(1 - p)) + np.log(0.5)
    np.testing.assert_allclose(batch.log_probs.numpy()[mask], log_p[mask], rtol=1e-5)  # the gate's choice counts
    returns = discounted_returns(batch.rewards, mask, 0.9)
    np.testing.assert_allclose((batch.rewards * mask).sum(0), batch.lengths - 0.5 * (sigma * mask).sum(0))
    advantage = (returns - 3.0) * mask
    n = mask.sum()
    gate_bias, action_bias = policy.acquisition_net.bias.item(), policy.action_net.bias.detach().numpy().copy()
    model.train()
    assert policy.acquisition_net.bias.item() - gate_bias == pytest.approx(lr / n * ((sigma - p) * advantage).sum(), rel=1e-4)
    for j in range(2):
        step = lr / n * (((action == j) - 0.5) * advantage).sum()
        assert policy.action_net.bias[j].item() - action_bias[j] == pytest.approx(step, rel=1e-4, abs=1e-7)
    # The baseline then moves halfway toward the batch's mean budgeted return at each step.
    reached = mask.sum(1)
    batch_mean = (returns * mask).sum(1) / reached
    np.testing.assert_allclose(model.moving_average(len(reached)), 0.5 * 3.0 + 0.5 * batch_mean)


def test_training_changes_parameters_and_logs() -> None:
    model = make("bonn", n_episodes=4, n_envs=2, seed=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(200)
    assert model._n_updates >= 1
    moved = {name: not th.equal(a, b) for (name, b), a in zip(model.policy.named_parameters(), before, strict=True)}
    for part in ("x_net", "y_net", "acquisition_net", "option_net", "actor_gru", "action_net"):
        assert all(v for k, v in moved.items() if k.startswith(part)), part  # every part of the model learns
    assert not any(v for k, v in moved.items() if k.startswith("value_net"))  # no critic with the moving average
    assert model.num_timesteps >= 200
    logged = model.logger.name_to_value  # the last update's
    assert logged["train/acquisition_cost"] == 0.5
    assert logged["train/episodes"] == 4
    assert logged["train/loss"] == pytest.approx(logged["train/policy_loss"])  # no bonus, no critic


@pytest.mark.parametrize("algo", ["bonn", "dbonn", "rpg"])
def test_seeded_runs_are_reproducible(algo: str) -> None:
    runs = []
    for _ in range(2):
        model = make(algo, n_episodes=4, n_envs=2, seed=7)
        model.learn(600)
        runs.append((th.nn.utils.parameters_to_vector(model.policy.parameters()), [e["r"] for e in model.ep_info_buffer]))
    assert th.equal(runs[0][0], runs[1][0])
    assert runs[0][1] == runs[1][1]
    other = make(algo, n_episodes=4, n_envs=2, seed=8)
    other.learn(600)
    assert not th.equal(runs[0][0], th.nn.utils.parameters_to_vector(other.policy.parameters()))


# One prediction loop, run in a fresh process on the saved model and here on the model in memory.
PREDICTIONS = """
import json, sys, numpy as np, torch as th

def predictions(model):
    env = model.prepare_env("CartPole-v1", n_envs=2, seed=3)
    obs, state, starts, out = env.reset(), None, np.ones(2, dtype=bool), []
    th.manual_seed(0)
    for _ in range(30):
        action, state = model.predict(obs, state=state, episode_start=starts, deterministic=False)
        obs, _, starts, _ = env.step(action)
        out.append(action.tolist())
    return out
"""
FRESH_PROCESS = (
    PREDICTIONS
    + """
from sb3_bonn import {cls}
print(json.dumps(predictions({cls}.load(sys.argv[1]))))
"""
)


@pytest.mark.parametrize(("algo", "cls"), [("bonn", "BONN"), ("dbonn", "BONN"), ("rpg", "RPG")])
def test_save_load_in_a_fresh_process(tmp_path: Path, algo: str, cls: str) -> None:
    model = make(algo, n_episodes=4, n_envs=2, seed=0, policy_kwargs={"n_gru": 7})
    model.learn(300)
    path = tmp_path / "model.zip"
    model.save(path)
    script = tmp_path / "predict.py"
    script.write_text(FRESH_PROCESS.format(cls=cls))
    runs = [
        subprocess.run([sys.executable, str(script), str(path)], capture_output=True, text=True, check=True) for _ in range(2)
    ]
    here = json.loads(runs[0].stdout)
    assert here == json.loads(runs[1].stdout)
    # The loaded model is the saved one: the same predictions as the model in memory.
    namespace: dict = {}
    exec(PREDICTIONS, namespace)
    assert namespace["predictions"](model) == here
    loaded = type(model).load(path)
    assert loaded.policy.n_gru == 7
    if algo != "rpg":
        assert loaded.acquisition_cost == 0.5
        np.testing.assert_array_equal(loaded.moving_average(50), model.moving_average(50))


def test_tensorboard_logs_task_reward_and_acquisitions(tmp_path: Path) -> None:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    model = BONN(
        "BonnPolicy", "CartPole-v1", acquisition_cost=10.0, n_episodes=4, n_envs=2, seed=0, tensorboard_log=str(tmp_path)
    )
    model.learn(1500, progress_bar=True)
    (run,) = list(tmp_path.iterdir())
    events = EventAccumulator(str(run))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    expected = {
        "rollout/ep_rew_mean",
        "rollout/acquisition_rate",
        "rollout/ep_acquisitions_mean",
        "time/fps",
        "train/policy_loss",
        "train/entropy",
        "train/acquisition_cost",
    }
    assert expected <= tags
    # With lambda = 10 the budgeted return would be negative; the logged one is CartPole's own.
    assert all(e.value > 0 for e in events.Scalars("rollout/ep_rew_mean"))
    # The last rate logged is the mean over the last episodes of acquisitions / steps.
    acquired, lengths = (np.array(column) for column in zip(*model.ep_acquisition_buffer, strict=True))
    last = events.Scalars("rollout/acquisition_rate")[-1].value
    assert last == pytest.approx(float(np.mean(acquired / lengths)), rel=1e-6)
    assert events.Scalars("rollout/ep_acquisitions_mean")[-1].value == pytest.approx(float(acquired.mean()), rel=1e-6)


def test_cost_warmup_scales_lambda() -> None:
    model = make("bonn", cost_warmup=0.5)
    model._current_progress_remaining = 1.0
    assert model.current_acquisition_cost() == 0.0
    model._current_progress_remaining = 0.75
    assert model.current_acquisition_cost() == pytest.approx(0.25)
    model._current_progress_remaining = 0.2
    assert model.current_acquisition_cost() == pytest.approx(0.5)
    delayed = make("bonn", cost_delay=0.2, cost_warmup=0.4)
    for remaining, cost in [(1.0, 0.0), (0.85, 0.0), (0.6, 0.25), (0.3, 0.5), (0.0, 0.5)]:
        delayed._current_progress_remaining = remaining
        assert delayed.current_acquisition_cost() == pytest.approx(cost)
    delayed.cost_warmup = 0.0  # a delay alone: free, then the full cost at once
    delayed._current_progress_remaining = 0.79
    assert delayed.current_acquisition_cost() == 0.5


def test_obs_fraction_is_the_mean_over_episodes() -> None:
    # 1 of 2 steps and 1 of 8: (0.5 + 0.125) / 2, not the pooled 2 / 10.
    assert obs_fraction(np.array([1, 1]), np.array([2, 8])) == pytest.approx(0.3125)
    tally = EpisodeTally(2)
    tally.add(slice(None), np.array([1.0, -1.0]), np.array([1, 0]))
    tally.add(1, 5.0, 1)
    assert tally.close(1) == (4.0, 1.0, 2)
    tally.add(slice(None), np.array([2.0, 3.0]), np.array([0, 1]))
    assert tally.close(0) == (3.0, 1.0, 2)
    assert tally.close(1) == (3.0, 1.0, 1)  # started again at 0 after its close


def test_step_mean_weighs_every_recorded_step_the_same() -> None:
    # Two episodes of 3 and 1 steps, padded to T = 3: the mean is over the 4 real steps.
    values = th.tensor([[1.0, 10.0], [2.0, 100.0], [3.0, 100.0]])
    mask = th.tensor([[1.0, 1.0], [1.0, 0.0], [1.0, 0.0]])
    assert float(step_mean(values, mask)) == pytest.approx((1 + 2 + 3 + 10) / 4)


def test_gate_entropy_bonus_is_the_bernoulli_entropy_of_sigma() -> None:
    model = make("bonn", n_episodes=4, seed=1, gate_ent_coef=0.3)
    collect(model)
    batch = model.rollout_buffer.get()
    mask = batch.mask.float()
    # Against a hand Bernoulli entropy: the gate's logit from the acquisition network pushed to a
    # constant, so p is known on every step.
    th.nn.init.zeros_(model.policy.acquisition_net.weight)
    th.nn.init.constant_(model.policy.acquisition_net.bias, 1.0)
    evaluation = model.policy.evaluate_episodes(batch.observations, batch.actions)
    p = 1 / (1 + np.exp(-1.0))
    by_hand = -(p * np.log(p) + (1 - p) * np.log(1 - p))
    bonus = model._extra_bonus(evaluation, mask)
    assert float(bonus.detach()) == pytest.approx(0.3 * by_hand, rel=1e-5)
    assert (evaluation.entropy[batch.mask] > evaluation.gate_entropy[batch.mask]).all()  # the actions' part too
    assert make("bonn", n_episodes=4)._extra_bonus(evaluation, mask) == 0.0


def test_the_loss_adds_its_terms_with_their_signs_and_weights() -> None:
    model = make("bonn", n_episodes=4, n_envs=2, seed=0, baseline="value", ent_coef=0.1, vf_coef=0.7, gate_ent_coef=0.2)
    collect(model)
    model.train()
    logged = model.logger.name_to_value
    bonuses = 0.1 * logged["train/entropy"] + 0.2 * logged["train/gate_entropy"]
    expected = logged["train/policy_loss"] - bonuses + 0.7 * logged["train/value_loss"]
    assert logged["train/loss"] == pytest.approx(expected, rel=1e-5)


@pytest.mark.parametrize("bonus", ["ent_coef", "gate_ent_coef"])
def test_an_entropy_bonus_raises_the_entropy_it_rewards(bonus: str) -> None:
    model = make("bonn", n_episodes=4, n_envs=2, seed=0, learning_rate=0.01, max_grad_norm=None, **{bonus: 100.0},
                 policy_kwargs=dict(optimizer_class=th.optim.SGD))  # fmt: skip
    with th.no_grad():  # a nearly sure gate and actor, so that the entropy has room to grow
        model.policy.acquisition_net.bias.fill_(3.0)
        model.policy.action_net.bias.copy_(th.tensor([3.0, -3.0]))
    collect(model)
    batch = model.rollout_buffer.get()
    field = "entropy" if bonus == "ent_coef" else "gate_entropy"

    def entropy() -> float:
        with th.no_grad():
            evaluation = model.policy.evaluate_episodes(batch.observations, batch.actions)
            return float(step_mean(getattr(evaluation, field), batch.mask.float()))

    before = entropy()
    model.train()
    assert entropy() > before + 0.01


def test_normalized_advantages_are_the_returns_standardised_over_the_batch() -> None:
    model = make("rpg", n_episodes=4, n_envs=2, seed=0, baseline="none", normalize_advantage=True, gamma=0.9)
    collect(model)
    batch = model.rollout_buffer.get()
    mask = batch.mask.numpy()
    returns = discounted_returns(batch.rewards, mask, 0.9)
    advantages = model._advantages(returns, mask, th.zeros(mask.shape)).numpy()
    valid = returns[mask]
    # th.std is the sample deviation (n - 1), and padding stays out of the statistics.
    np.testing.assert_allclose(advantages[mask], (valid - valid.mean()) / valid.std(ddof=1), rtol=1e-4, atol=1e-5)


def test_evaluate_counts_acquisitions_and_task_reward() -> None:
    model = BONN("BonnPolicy", "CartPole-v1", acquisition_cost=10.0, seed=0)
    for bias, fraction in [(50.0, 1.0), (-50.0, 0.0)]:
        th.nn.init.constant_(model.policy.acquisition_net.bias, bias)
        result = evaluate(model, "CartPole-v1", n_eval_episodes=6, n_envs=3, seed=0)
        assert result["obs_fraction"] == fraction
        assert result["acquisitions_mean"] == pytest.approx(fraction * result["length_mean"])
        assert result["reward_mean"] == pytest.approx(result["length_mean"])  # CartPole: +1 per step, no cost
    # A look every third step: episodes of L steps get ceil(L / 3) looks, and the rate is their mean
    # ratio over episodes (not the pooled looks / steps).
    periodic = BONN("BonnPolicy", "CartPole-v1", seed=0, policy_kwargs=dict(gate="periodic", gate_rate=1 / 3))
    result = evaluate(periodic, "CartPole-v1", n_eval_episodes=6, n_envs=2, deterministic=True, seed=4)
    _, lengths = evaluate_policy(periodic, periodic.prepare_env("CartPole-v1", n_envs=2, seed=4), n_eval_episodes=6,
                                 deterministic=True, return_episode_rewards=True)  # fmt: skip
    lengths = np.array(lengths)
    assert len(set(lengths)) > 1
    assert result["obs_fraction"] == pytest.approx(np.mean(np.ceil(lengths / 3) / lengths))
    assert result["obs_fraction"] != pytest.approx(np.ceil(lengths / 3).sum() / lengths.sum())
    rpg = RPG("GruPolicy", "CartPole-v1", seed=0)
    result = evaluate(rpg, gym.make("CartPole-v1"), n_eval_episodes=4)
    assert result["obs_fraction"] == 1.0
    assert set(result) == {"reward_mean", "reward_std", "obs_fraction", "acquisitions_mean", "length_mean"}
    with pytest.raises(ValueError, match="n_eval_episodes"):
        evaluate(rpg, "CartPole-v1", n_eval_episodes=0)
    plain = evaluate(model, make_vec_env("CartPole-v1", n_envs=2, seed=4), n_eval_episodes=6, deterministic=True)
    assert plain == evaluate(model, "CartPole-v1", n_eval_episodes=6, n_envs=2, deterministic=True, seed=4)
    with pytest.raises(ValueError, match="n_envs"):
        evaluate(rpg, "CartPole-v1", n_eval_episodes=2, n_envs=0)


def test_wrapped_environments_are_used_as_they_are() -> None:
    vec = make_vec_env(
        "CartPole-v1", n_envs=2, wrapper_class=AcquisitionWrapper, wrapper_kwargs={"acquisition_cost": 0.25, "low_level": [0]}
    )
    model = BONN("BonnPolicy", vec)
    assert model.acquisition_cost == 0.25
    assert model.low_level == [0]
    assert model.env is vec
    single = BONN("BonnPolicy", AcquisitionWrapper(gym.make("CartPole-v1"), 0.75), acquisition_cost=0.75)
    assert single.acquisition_cost == 0.75
    raw = BONN("BonnPolicy", gym.make("CartPole-v1"), acquisition_cost=2.0, low_level=[1, 3])
    assert (raw.env.acquisition_cost, raw.env.low_level) == (2.0, [1, 3])  # the VecEnv-level acquisition step


def _multi_binary_vec_env() -> DummyVecEnv:
    """A VecEnv whose actions are neither Discrete nor Box, which BONN cannot join sigma to."""
    venv = DummyVecEnv([lambda: gym.make("CartPole-v1")])
    venv.action_space = gym.spaces.MultiBinary(2)
    return venv


@pytest.mark.parametrize(
    ("build", "error", "match"),
    [
        (
            lambda: BONN("BonnPolicy", AcquisitionWrapper(gym.make("CartPole-v1"), 0.5), acquisition_cost=1.0),
            ValueError,
            "wrapped with acquisition_cost=0.5",
        ),
        (
            lambda: BONN(
                "BonnPolicy",
                DummyVecEnv([lambda: AcquisitionWrapper(gym.make("CartPole-v1"), 0.5), lambda: gym.make("CartPole-v1")]),
            ),
            ValueError,
            "some environments of the VecEnv are wrapped",
        ),
        (lambda: BONN("BonnPolicy", _multi_binary_vec_env()), TypeError, "Discrete or a Box action space"),
        (lambda: BONN("BonnPolicy", "CartPole-v1", acquisition_cost=-0.5), ValueError, ">= 0"),
        (lambda: BONN("BonnPolicy", "CartPole-v1", acquisition_cost=float("inf")), ValueError, "finite number"),
        (lambda: BONN("BonnPolicy", "CartPole-v1", acquisition_cost="0.5"), ValueError, "finite number >= 0, got '0.5'"),
        (lambda: BONN("BonnPolicy", "CartPole-v1", low_level=[9]), IndexError, "out of range"),
        (lambda: BONN("BonnPolicy", "CartPole-v1", n_episodes=0), ValueError, "n_episodes"),
        (lambda: BONN("BonnPolicy", "CartPole-v1", n_episodes=2.5), ValueError, "an integer"),
        (lambda: BONN("BonnPolicy", "Rooms2x2-v0", low_level="position"), TypeError, r"write \['position'\]"),
        (lambda: BONN("BonnPolicy", "CartPole-v1", policy_kwargs=dict(gate_rate=0.1)), ValueError, "control gate"),
        (lambda: BONN("BonnPolicy", "CartPole-v1", baseline="critic"), ValueError, "baseline"),
        (lambda: BONN("BonnPolicy", "CartPole-v1", cost_warmup=2.0), ValueError, "cost_warmup"),
        (lambda: BONN("BonnPolicy", "CartPole-v1", cost_delay=0.6, cost_warmup=0.6), ValueError, "cost_delay"),
        (lambda: BONN("BonnPolicy", "CartPole-v1", gate_ent_coef=-1.0), ValueError, "gate_ent_coef"),
        (lambda: RPG("GruPolicy", AcquisitionWrapper(gym.make("CartPole-v1"), 0.5)), TypeError, "without an Acquisition"),
        (
            lambda: RPG("GruPolicy", Monitor(gym.make("CartPole-v1"), allow_early_resets=False)),
            ValueError,
            "allow_early_resets=True",
        ),
        (lambda: RPG("GruPolicy", "CartPole-v1", gamma=1.5), ValueError, "gamma"),
        (lambda: RPG("GruPolicy", "CartPole-v1", ent_coef=-0.1), ValueError, "ent_coef and vf_coef must be >= 0"),
        (lambda: RPG("GruPolicy", "CartPole-v1", learning_rate=0.0), ValueError, "learning_rate must be > 0"),
        (lambda: RPG("GruPolicy", gym.make("CartPole-v1"), n_envs=8), ValueError, "this environment is 1"),
        (lambda: RPG("GruPolicy", make_vec_env("CartPole-v1", n_envs=2), n_envs=4), ValueError, "this environment is 2"),
    ],
)
def test_bad_input(build, error, match) -> None:
    with pytest.raises(error, match=match):
        build()


def test_discrete_options_change_only_on_acquisitions_and_are_logged() -> None:
    model = make("dbonn", n_episodes=6, n_envs=2, seed=3, policy_kwargs=dict(n_options=4))
    collect(model)
    batch = model.rollout_buffer.get()
    sigma, index, mask = batch.actions[..., 0], batch.actions[..., 2], batch.mask
    assert model.policy.n_options == 4
    assert int(index.max()) < 4
    for b in range(len(batch.lengths)):
        length = int(batch.lengths[b])
        current = -1  # no option before the first acquisition
        for t in range(length):
            if sigma[t, b] == 1:
                current = int(index[t, b])
                assert 0 <= current < 4
            assert int(index[t, b]) == current
    model.train()
    logged = model.logger.name_to_value
    chosen = index[mask & (sigma == 1)]
    assert logged["rollout/options_used"] == len(th.unique(chosen))
    # The index term joins the log-probability only where an option was drawn (equation (5)):
    # against the same policy with the index scores zeroed (a uniform index, log 1/4), the
    # log-probabilities differ by sigma * (log softmax(scores)[index] + log 4), and nowhere else.
    policy = model.policy
    with th.no_grad():
        scores = policy._option_scores(policy.x_net(batch.observations["x"]), policy.y_net(batch.observations["y"]))
        log_p_index = th.log_softmax(scores, -1).gather(-1, index.clamp(min=0).unsqueeze(-1)).squeeze(-1)
        drawn = policy.evaluate_episodes(batch.observations, batch.actions).log_prob
        for p in policy.option_score.parameters():
            p.zero_()
        uniform = policy.evaluate_episodes(batch.observations, batch.actions).log_prob
    by_hand = sigma * (log_p_index + np.log(4))
    assert int((mask & (sigma == 1)).sum()) > 0
    np.testing.assert_allclose((drawn - uniform)[mask].numpy(), by_hand[mask].numpy(), atol=1e-5)
    with pytest.raises(ValueError, match="n_options"):
        make("bonn", policy_kwargs=dict(n_options=0))


@pytest.mark.parametrize("gate", ["coin", "periodic"])
def test_control_gates_acquire_at_their_rate(gate: str) -> None:
    model = make("bonn", n_episodes=8, n_envs=2, seed=4, policy_kwargs=dict(gate=gate, gate_rate=0.25))
    collect(model)
    batch = model.rollout_buffer.get()
    sigma, mask = batch.actions[..., 0], batch.mask
    with th.no_grad():
        evaluation = model.policy.evaluate_episodes(batch.observations, batch.actions)
    np.testing.assert_allclose(evaluation.log_prob[mask].numpy(), batch.log_probs[mask].numpy(), atol=1e-5)
    if gate == "periodic":
        t = th.arange(sigma.shape[0]).unsqueeze(-1).expand_as(sigma)
        assert th.equal(sigma[mask], (t[mask] % 4 == 0).long())
    else:
        n = int(mask.sum())
        rate = float(sigma[mask].float().mean())
        assert abs(rate - 0.25) < 4 * np.sqrt(0.25 * 0.75 / n)
    with pytest.raises(ValueError, match="gate_rate"):
        make("bonn", policy_kwargs=dict(gate=gate))


def test_periodic_gate_keeps_its_exact_rate() -> None:
    # A rate of 0.3 is not one look every round(1 / 0.3) = 3 steps (0.333) but intervals of
    # 3, 3, 4: by hand, ceil((t + 1) * 0.3) > ceil(t * 0.3) at these steps.
    policy = make("bonn", policy_kwargs=dict(gate="periodic", gate_rate=0.3)).policy
    t = th.arange(40)
    logit = policy._acquisition_logit(th.zeros(40, 3), t)
    assert (logit > 0).nonzero().squeeze(-1).tolist() == [0, 3, 6, 10, 13, 16, 20, 23, 26, 30, 33, 36]


def test_vectorize_never_asks_for_rendering() -> None:
    # An rgb_array LunarLander that is never rendered keeps its engine particles: it slows down.
    vec_env = vectorize("LunarLander-v3", n_envs=2, seed=0)
    assert [env.unwrapped.render_mode for env in vec_env.envs] == [None, None]
    assert vectorize(vec_env) is vec_env


def test_vectorize_copies_each_steps_infos() -> None:
    # The infos are copied dict by dict, not deep-copied: a caller's infos still do not change
    # with the next step, and the episode end still carries SB3's keys.
    vec_env = vectorize("CartPole-v1", n_envs=2, seed=0, batched=False)
    assert isinstance(vec_env, EpisodeVecEnv)
    vec_env.reset()
    _, _, _, infos = vec_env.step(np.zeros(2, dtype=np.int64))
    assert all(a is not b for a, b in zip(infos, vec_env.buf_infos, strict=True))
    infos[0]["mark"] = 1
    assert "mark" not in vec_env.buf_infos[0]
    for _ in range(500):
        _, _, dones, infos = vec_env.step(np.zeros(2, dtype=np.int64))
        if dones.any():
            break
    assert dones.any()
    assert "terminal_observation" in infos[int(np.flatnonzero(dones)[0])]


class _CountSteps(gym.Wrapper):
    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.steps = 0

    def step(self, action):
        self.steps += 1
        return self.env.step(action)


@pytest.mark.parametrize("algo", ["bonn", "rpg"])
def test_copies_that_owe_no_episode_are_paused_not_stepped(algo: str) -> None:
    # Six episodes from four copies of single environments: copies 0 and 1 record two each, 2 and
    # 3 one each. A copy whose share is done waits without stepping, so the environments' own
    # step counts are the recorded steps, and num_timesteps is what they took.
    envs = [lambda: _CountSteps(gym.make("CartPole-v1")) for _ in range(4)]
    vec_env = EpisodeVecEnv(envs)
    model = (BONN("BonnPolicy", vec_env, acquisition_cost=0.5, n_episodes=6, seed=0) if algo == "bonn"
             else RPG("GruPolicy", vec_env, n_episodes=6, seed=0))  # fmt: skip
    model.learn(1)
    counted = [env.get_wrapper_attr("steps") for env in vec_env.envs]
    recorded = sum(int(info["l"]) for info in model.ep_info_buffer)
    assert len(model.ep_info_buffer) == 6
    assert sum(counted) == recorded == model.num_timesteps
    # The next collection steps every copy again.
    model.learn(1, reset_num_timesteps=False)
    counted = [env.get_wrapper_attr("steps") for env in vec_env.envs]
    assert len(model.ep_info_buffer) == 12
    assert sum(counted) == model.num_timesteps == sum(int(i["l"]) for i in model.ep_info_buffer)


def test_monitor_sees_the_task_reward_whatever_the_source() -> None:
    # Always acquiring at lambda 0.5: SB3's episode statistics are CartPole's 1 a step, from an
    # id (batched), a plain environment and a plain VecEnv alike, not the budgeted 0.5 a step.
    model = BONN("BonnPolicy", "CartPole-v1", acquisition_cost=0.5)
    for source in ("CartPole-v1", gym.make("CartPole-v1"), make_vec_env("CartPole-v1")):
        vec_env = model.prepare_env(source, seed=0)
        vec_env.reset()
        for _ in range(500):
            _, rewards, dones, infos = vec_env.step(np.array([[1, 0]]))
            assert rewards[0] == 0.5
            if dones[0]:
                break
        assert infos[0]["episode"]["r"] == infos[0]["episode"]["l"] > 0


def test_vectorize_seeds_a_vec_env() -> None:
    first = [vectorize(make_vec_env("CartPole-v1", n_envs=2), seed=3).reset() for _ in range(2)]
    np.testing.assert_array_equal(*first)


@pytest.mark.parametrize("algo", ["bonn", "rpg"])
def test_set_env_and_load_wrap_a_plain_environment(tmp_path: Path, algo: str) -> None:
    model = make(algo, n_episodes=2, seed=0)
    model.set_env(gym.make("CartPole-v1"))
    model.learn(50)
    model.save(tmp_path / "m.zip")
    loaded = type(model).load(tmp_path / "m.zip", env="CartPole-v1", n_envs=3)
    assert loaded.env.num_envs == 3  # load, unlike set_env, takes another number of copies
    loaded.learn(50, reset_num_timesteps=False)
    assert loaded.num_timesteps > model.num_timesteps


def test_a_loaded_model_averages_its_acquisitions_over_the_saved_window(tmp_path: Path) -> None:
    model = make("bonn", n_episodes=2, seed=0, stats_window_size=3)
    model.learn(50)
    model.save(tmp_path / "m.zip")
    loaded = BONN.load(tmp_path / "m.zip", env="CartPole-v1")
    loaded.learn(200, reset_num_timesteps=False)
    assert loaded.ep_acquisition_buffer.maxlen == loaded.ep_info_buffer.maxlen == 3
    assert len(loaded.ep_acquisition_buffer) == 3


def test_eval_callback_with_a_raw_environment_fails_before_training() -> None:
    from stable_baselines3.common.callbacks import EvalCallback

    model = make("bonn", n_episodes=2, seed=0)
    with pytest.raises(ValueError, match="prepare_env"):
        model.learn(100, callback=EvalCallback(gym.make("CartPole-v1"), eval_freq=10))
    assert model.num_timesteps == 0


@pytest.mark.parametrize("algo", ["bonn", "rpg"])
def test_a_policy_saved_alone_loads_and_acts_the_same(tmp_path: Path, algo: str) -> None:
    model = make(algo, n_episodes=2, seed=0, policy_kwargs=dict(optimizer_class=th.optim.SGD))
    model.learn(50)
    model.policy.save(tmp_path / "policy.pt")
    loaded = type(model.policy).load(tmp_path / "policy.pt")
    assert isinstance(loaded.optimizer, th.optim.SGD)
    obs = model.env.reset()
    actions, state = model.predict(obs, deterministic=True)
    again, state_again = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(actions, again)
    for a, b in zip(state, state_again, strict=True):
        np.testing.assert_allclose(a, b)


def test_load_with_another_number_of_environments_goes_on_training(tmp_path: Path) -> None:
    model = make("rpg", n_episodes=4, seed=0)
    model.save(tmp_path / "m.zip")
    loaded = RPG.load(tmp_path / "m.zip", env=make_vec_env("CartPole-v1", n_envs=4))
    assert loaded.env.num_envs == loaded.rollout_buffer.n_envs == 4  # the buffer is sized for them
    loaded.learn(50)
    assert loaded.num_timesteps >= 50
    with pytest.raises(ValueError, match="keeps the number of environments"):
        loaded.set_env(make_vec_env("CartPole-v1", n_envs=2))


def test_an_environment_wrapped_otherwise_than_the_model_is_refused(tmp_path: Path) -> None:
    model = make("bonn", n_episodes=2, seed=0)
    for other in (AcquisitionWrapper(gym.make("CartPole-v1"), 5.0), AcquisitionWrapper(gym.make("CartPole-v1"), 0.5, [0])):
        with pytest.raises(ValueError, match=r"the model's are acquisition_cost=0\.5, low_level=None"):
            model.set_env(other)
    model.save(tmp_path / "m.zip")
    with pytest.raises(ValueError, match=r"wrapped with acquisition_cost=5\.0"):
        BONN.load(tmp_path / "m.zip", env=AcquisitionWrapper(gym.make("CartPole-v1"), 5.0))


def test_a_wrapped_plain_environment_is_monitored_under_the_wrapper() -> None:
    model = make("bonn", n_episodes=2, seed=0)
    vec_env = model.prepare_env(AcquisitionWrapper(gym.make("CartPole-v1"), 0.5))
    vec_env.reset()
    for _ in range(500):  # always acquiring at 0.5: the Monitor must see CartPole's 1 a step
        _, rewards, dones, infos = vec_env.step(np.array([[1, 0]]))
        if dones[0]:
            break
    assert rewards[0] == 0.5
    assert infos[0]["episode"]["r"] == infos[0]["episode"]["l"] > 0
    hidden = gym.wrappers.TimeAwareObservation(AcquisitionWrapper(gym.make("CartPole-v1"), 0.5), flatten=False)
    with pytest.raises(ValueError, match="put a Monitor under the AcquisitionWrapper"):
        model.prepare_env(hidden)


def test_lambda_never_falls_when_training_goes_on() -> None:
    # The training reward is r - lambda_now * sigma: the environment charged the full 0.5, the
    # warm-up gives back (0.5 - lambda_now) per acquisition, and lambda_now never falls back.
    model = make("bonn", n_episodes=4, seed=0, cost_warmup=1.0)
    collect(model)
    batch = model.rollout_buffer.get()
    sigma = batch.actions[..., 0].numpy() * batch.mask.numpy()
    assert (sigma > 0).any()
    for remaining, charged in [(0.6, 0.2), (0.9, 0.2), (0.5, 0.25)]:  # 0.9: a new learn call's progress
        model._current_progress_remaining = remaining
        rewards = model._training_rewards(batch)
        assert model.logger.name_to_value["train/acquisition_cost"] == pytest.approx(charged)
        np.testing.assert_allclose(rewards, batch.rewards + (0.5 - charged) * sigma, rtol=1e-6)
    model.learn(200)
    assert model._cost_reached == 0.5  # a whole training ends at the full cost

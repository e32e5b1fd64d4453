"""More learning per batch (not in the paper): PPO's surrogate over several epochs, GAE from the critic."""

import numpy as np
import pytest
import torch as th

from sb3_bonn import BONN, RPG
from sb3_bonn.common.baselines import discounted_returns, gae_advantages


def test_gae_by_hand() -> None:
    rewards = np.array([[1.0, 2.0], [3.0, 0.0], [5.0, 0.0]])
    values = np.array([[0.5, 1.0], [2.0, 9.0], [1.0, 9.0]])
    mask = np.array([[True, True], [True, False], [True, False]])
    gamma, lam = 0.9, 0.5
    # Episode 0: three steps, no value after the last; episode 1: one step.
    d2 = 5.0 - 1.0
    d1 = 3.0 + gamma * 1.0 - 2.0
    d0 = 1.0 + gamma * 2.0 - 0.5
    expected = np.array([[d0 + gamma * lam * (d1 + gamma * lam * d2), 2.0 - 1.0], [d1 + gamma * lam * d2, 0.0], [d2, 0.0]])
    np.testing.assert_allclose(gae_advantages(rewards, values, mask, gamma, lam), expected)
    # lambda = 1: the Monte-Carlo return minus the value; lambda = 0: the one-step error.
    mc = discounted_returns(rewards, mask, gamma) - np.where(mask, values, 0.0)
    np.testing.assert_allclose(gae_advantages(rewards, values, mask, gamma, 1.0), mc)
    np.testing.assert_allclose(gae_advantages(rewards, values, mask, gamma, 0.0)[:, 0], [d0, d1, d2])


def grads_after_first_epoch(**kwargs) -> dict[str, th.Tensor]:
    model = RPG("GruPolicy", "CartPole-v1", n_episodes=4, n_envs=2, seed=0, learning_rate=1e-3, **kwargs)
    model._setup_learn(10, None)
    model.collect_rollouts(model.env, model._init_callback(None), model.rollout_buffer, 4)
    captured: dict[str, th.Tensor] = {}
    step = model.policy.optimizer.step

    def capture(*args, **kw):
        if not captured:
            captured.update({n: p.grad.clone() for n, p in model.policy.named_parameters() if p.grad is not None})
        return step(*args, **kw)

    model.policy.optimizer.step = capture
    model.train()
    return captured


def test_the_first_epoch_of_the_surrogate_is_the_reinforce_step() -> None:
    """At the sampling policy the ratio is 1 and its gradient that of the log-probability."""
    th.manual_seed(0)
    plain = grads_after_first_epoch()
    th.manual_seed(0)
    ppo = grads_after_first_epoch(n_epochs=3, clip_range=0.2)
    for name, grad in plain.items():
        th.testing.assert_close(ppo[name], grad, rtol=1e-5, atol=1e-7, msg=name)


def test_the_epochs_take_several_steps_and_log_the_ratio() -> None:
    model = BONN("BonnPolicy", "CartPole-v1", n_episodes=4, n_envs=4, seed=0, n_epochs=4, clip_range=0.1,
                 baseline="value", gae_lambda=0.9)  # fmt: skip
    steps = []
    step = model.policy.optimizer.step
    model.policy.optimizer.step = lambda *a, **k: (steps.append(1), step(*a, **k))[1]
    model.learn(100)
    assert len(steps) == 4 * model._n_updates
    logged = model.logger.name_to_value
    assert "train/clip_fraction" in logged
    assert "train/approx_kl" in logged
    assert logged["train/approx_kl"] > 0  # the later epochs moved the policy away from the sampling one


def test_the_clipped_ratio_stops_the_gradient_outside_its_range() -> None:
    """PPO's min: beyond 1 + eps with a positive advantage the term is constant."""
    log_prob = th.tensor([0.5, 0.0], requires_grad=True)
    ratio = th.exp(log_prob - th.zeros(2))
    advantages = th.tensor([1.0, 1.0])
    loss = -th.min(ratio * advantages, ratio.clamp(0.8, 1.2) * advantages).sum()
    loss.backward()
    assert log_prob.grad.tolist() == pytest.approx([0.0, -1.0])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_epochs": 0}, "n_epochs"),
        ({"clip_range": 0.0}, "clip_range"),
        ({"gae_lambda": 1.5}, "gae_lambda"),
        ({"gae_lambda": 0.9}, "needs baseline"),
    ],
)
def test_bad_epoch_settings_are_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        RPG("GruPolicy", "CartPole-v1", **kwargs)

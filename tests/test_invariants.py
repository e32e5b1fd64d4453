"""
The promise of Section 4.1 as invariants: ``y_t`` reaches nothing on a step that does not acquire
it. On every such step the gradient of every output with respect to ``y_t`` is exactly zero, and
``y_t`` replaced by noise changes no output of ``evaluate_episodes``, no gradient, no update and
no rollout step. Run over every BONN policy configuration (``BONN_CONFIGS`` in conftest.py).
"""

import copy
from typing import Any

import numpy as np
import pytest
import torch as th

from sb3_bonn import BONN
from sb3_bonn.common.buffers import EpisodeBatch

FIELDS = ("log_prob", "entropy", "values", "gate_entropy")


def build(config: tuple[str, dict[str, Any]], seed: int = 0, **kwargs: Any) -> BONN:
    policy, policy_kwargs = config
    # Blind CartPole: x is the previous action only, y the whole state, so y is all the policy can use.
    settings = dict(acquisition_cost=0.5, n_episodes=6, n_envs=2, seed=seed, baseline="value", ent_coef=0.05)
    settings.update(kwargs)
    return BONN(policy, "CartPole-v1", policy_kwargs=policy_kwargs, **settings)


def collected(model: BONN) -> EpisodeBatch:
    """One collection with the current parameters, as a padded batch."""
    _, callback = model._setup_learn(10_000, None)
    assert model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_episodes)
    return model.rollout_buffer.get()


def without_acquisition(batch: EpisodeBatch) -> th.Tensor:
    """``(T, B)``: the recorded steps that did not acquire y."""
    return batch.mask & (batch.actions[..., 0] == 0)


def noised(batch: EpisodeBatch, where: th.Tensor, seed: int = 1) -> EpisodeBatch:
    """The batch with ``y`` replaced by large noise on the steps ``where``."""
    y = batch.observations["y"]
    noise = th.randn(y.shape, generator=th.Generator().manual_seed(seed)) * 10.0
    obs = {"x": batch.observations["x"], "y": th.where(where.unsqueeze(-1), noise, y)}
    return EpisodeBatch(obs, batch.actions, batch.rewards, batch.task_rewards, batch.log_probs, batch.mask, batch.lengths)


def weighted_loss(evaluation: Any, mask: th.Tensor, seed: int = 2) -> th.Tensor:
    """Every output at every recorded step, each with its own random weight: a loss that reads everything."""
    gen = th.Generator().manual_seed(seed)
    total = th.zeros(())
    for field in FIELDS:
        value = getattr(evaluation, field)
        if value is not None:
            total = total + (th.randn(value.shape, generator=gen) * value * mask).sum()
    return total


def both_kinds_of_step(batch: EpisodeBatch) -> None:
    sigma = batch.actions[..., 0][batch.mask]
    assert 0 < int(sigma.sum()) < len(sigma), "the batch must hold steps that acquire and steps that do not"


@pytest.mark.parametrize("seed", [0, 1])
def test_no_output_has_a_gradient_wrt_y_where_y_is_not_acquired(bonn_config, seed: int) -> None:
    model = build(bonn_config, seed=seed)
    batch = collected(model)
    both_kinds_of_step(batch)
    off = without_acquisition(batch)
    on = batch.mask & (batch.actions[..., 0] == 1)
    seen = th.zeros(())
    for field in FIELDS:
        y = batch.observations["y"].clone().requires_grad_(True)
        evaluation = model.policy.evaluate_episodes({"x": batch.observations["x"], "y": y}, batch.actions)
        output = getattr(evaluation, field)
        if output is None or not output.requires_grad:  # a control gate's entropy is a constant
            continue
        weights = th.randn(output.shape, generator=th.Generator().manual_seed(seed))
        (grad,) = th.autograd.grad((weights * output * batch.mask).sum(), y, allow_unused=True)
        if grad is None:
            continue
        # Exactly zero, not small: torch.where selects, and a zero upstream gradient stays zero.
        assert th.count_nonzero(grad[off]) == 0, f"{field} has a gradient wrt y on steps that do not acquire"
        seen = seen + grad[on].abs().sum()
    # ...while y does reach the outputs where it is acquired: the test can see a gradient.
    assert seen > 0


@pytest.mark.parametrize("seed", [0, 1])
def test_noise_in_unacquired_y_changes_no_output_and_no_gradient(bonn_config, seed: int) -> None:
    model = build(bonn_config, seed=seed)
    batch = collected(model)
    both_kinds_of_step(batch)
    off = without_acquisition(batch)
    policy = model.policy
    outputs, grads = [], []
    for b in (batch, noised(batch, off)):
        policy.zero_grad(set_to_none=True)
        evaluation = policy.evaluate_episodes(b.observations, b.actions)
        weighted_loss(evaluation, b.mask.float()).backward()
        outputs.append(evaluation)
        grads.append({name: p.grad.clone() for name, p in policy.named_parameters() if p.grad is not None})
    for field in FIELDS:
        clean, noisy = getattr(outputs[0], field), getattr(outputs[1], field)
        if clean is not None:
            assert th.equal(clean, noisy), f"{field} changed with y on steps that do not acquire"
    assert grads[0].keys() == grads[1].keys()
    for name in grads[0]:
        assert th.equal(grads[0][name], grads[1][name]), f"the gradient of {name} changed"
    # The same noise where y is acquired changes the outputs: the comparison can fail.
    acquired = noised(batch, batch.mask & ~off)
    with th.no_grad():
        changed = policy.evaluate_episodes(acquired.observations, acquired.actions)
    assert not th.equal(changed.log_prob[batch.mask], outputs[0].log_prob[batch.mask])


def test_noise_in_unacquired_y_changes_no_update(bonn_config) -> None:
    # The algorithm's own loss (policy, entropy, gate entropy, value), clipping and optimizer step.
    kwargs = dict(gate_ent_coef=0.05, vf_coef=0.5)
    models = [build(bonn_config, seed=3, **kwargs) for _ in range(2)]
    batch = collected(models[0])
    both_kinds_of_step(batch)
    collected(models[1])  # sets up the second model's logger and buffer as the first's
    for model, b in zip(models, (batch, noised(batch, without_acquisition(batch))), strict=True):
        model.rollout_buffer.get = lambda b=b: b  # type: ignore[method-assign]
        model.train()
    for (name, p), q in zip(models[0].policy.named_parameters(), models[1].policy.parameters(), strict=True):
        assert th.equal(p, q), f"{name} was updated differently"
    assert models[0].logger.name_to_value["train/loss"] == models[1].logger.name_to_value["train/loss"]


def stepper_state(stepper: Any) -> list[np.ndarray]:
    state = stepper.state_np if hasattr(stepper, "state_np") else stepper.state
    return [np.asarray(s).copy() for s in state]


def test_noise_in_unacquired_y_changes_no_rollout_step(bonn_config) -> None:
    # The acting step the collection uses (the numpy kernel or the torch step), at every state
    # of a collected batch: where the step does not acquire, y replaced by noise gives the same
    # actions, log-probabilities and next state, for the same draws.
    model = build(bonn_config, seed=4)
    batch = collected(model)
    obs = {k: v.numpy() for k, v in batch.observations.items()}
    stepper = model.policy.rollout_stepper(batch.actions.shape[1])
    rng = np.random.default_rng(5)
    skipped = 0
    for t in range(batch.actions.shape[0]):
        twin = copy.deepcopy(stepper)
        np.random.seed(t)
        th.manual_seed(t)
        actions, log_p = stepper({"x": obs["x"][t], "y": obs["y"][t]})
        off = actions[:, 0] == 0
        skipped += int(off.sum())
        y = np.where(off[:, None], rng.normal(0.0, 10.0, obs["y"][t].shape), obs["y"][t]).astype(np.float32)
        np.random.seed(t)
        th.manual_seed(t)
        actions_n, log_p_n = twin({"x": obs["x"][t], "y": y})
        np.testing.assert_array_equal(actions[off], actions_n[off])
        np.testing.assert_array_equal(log_p[off], log_p_n[off])
        for s, s_n in zip(stepper_state(stepper), stepper_state(twin), strict=True):
            np.testing.assert_array_equal(s[off], s_n[off])
    assert skipped > 0


def test_the_rollout_step_and_the_replay_agree_on_every_configuration(bonn_config) -> None:
    # evaluate_episodes replays what step sampled: the same log-probabilities, step by step.
    model = build(bonn_config, seed=5)
    batch = collected(model)
    with th.no_grad():
        evaluation = model.policy.evaluate_episodes(batch.observations, batch.actions)
    np.testing.assert_allclose(evaluation.log_prob[batch.mask].numpy(), batch.log_probs[batch.mask].numpy(), atol=1e-5)

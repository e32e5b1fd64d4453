"""
The update of equation (4) pinned in full, over every policy configuration (``any_config`` in
conftest.py): the gradient that reaches the optimizer is the gradient of the loss written out
here from a forward pass written out here (the model of Section 4.1 step by step), with
non-zero weights everywhere; the last layers' gradients also in closed form; the critic's
gradient reaches no policy parameter and the policy's no critic parameter (the advantage is
detached); the policy and the critic are clipped apart, each to its own norm; D-BONN's index
term (equation 5) counts only on acquisitions.
"""

from typing import Any

import numpy as np
import pytest
import torch as th
import torch.nn.functional as F

from sb3_bonn import BONN, RPG
from sb3_bonn.common.buffers import EpisodeBatch

GAMMA, ENT, GATE_ENT, VF = 0.9, 0.05, 0.03, 0.7


def build(config: tuple[str, str, dict[str, Any]], seed: int = 0, **kwargs: Any) -> BONN | RPG:
    algo, policy, policy_kwargs = config
    settings: dict[str, Any] = dict(n_episodes=5, n_envs=2, seed=seed, gamma=GAMMA, ent_coef=ENT, vf_coef=VF)
    settings.update(kwargs)
    if algo == "rpg":
        return RPG(policy, "CartPole-v1", policy_kwargs=policy_kwargs, **settings)
    settings.setdefault("gate_ent_coef", GATE_ENT)
    return BONN(policy, "CartPole-v1", acquisition_cost=0.5, policy_kwargs=policy_kwargs, **settings)


def collected(model: BONN | RPG) -> EpisodeBatch:
    _, callback = model._setup_learn(10_000, None)
    assert model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_episodes)
    return model.rollout_buffer.get()


def gradients_at_the_step(model: BONN | RPG) -> dict[str, th.Tensor]:
    """Run ``train`` and return the gradients the optimizer steps with (after the clipping)."""
    grads: dict[str, th.Tensor] = {}

    def record(*_: Any) -> None:
        for name, p in model.policy.named_parameters():
            grads[name] = th.zeros_like(p) if p.grad is None else p.grad.detach().clone()

    handle = model.policy.optimizer.register_step_pre_hook(record)
    model.train()
    handle.remove()
    return grads


def returns_by_hand(batch: EpisodeBatch) -> np.ndarray:
    """The discounted return-to-go of each episode, written out."""
    returns = np.zeros_like(batch.rewards)
    for b, length in enumerate(batch.lengths):
        for t in range(length):
            returns[t, b] = sum(GAMMA ** (k - t) * batch.rewards[k, b] for k in range(t, length))
    return returns


def bonn_forward(policy: Any, batch: EpisodeBatch) -> dict[str, th.Tensor]:
    """
    BONN written out step by step (Section 4.1, Algorithm 1): the states, the decision inputs
    ``[h_{t-1}, x_t]``, the logits of every choice, and the option-score inputs for D-BONN.
    """
    x = policy.x_net(batch.observations["x"])
    y = policy.y_net(batch.observations["y"])
    sigma = batch.actions[..., 0]
    n_steps, n_envs = sigma.shape
    h, o = th.zeros(n_envs, policy.n_gru), th.zeros(n_envs, policy.n_gru)
    decisions, states = [], []
    for t in range(n_steps):
        decisions.append(th.cat([h, x[t]], -1))
        u = th.cat([x[t], y[t]], -1)
        if policy.n_options is not None:
            option = policy.option_embeddings[batch.actions[t, :, 2].clamp(min=0)]
        elif policy.option_model == "gru":
            option = policy.option_net(u, o)
        else:
            option = policy.option_net(u)
        new_h = policy.actor_gru(x[t], h)
        acquired = sigma[t].bool().unsqueeze(-1)
        h = th.where(acquired, option, new_h)
        o = th.where(acquired, option, o)
        states.append(h)
    decision = th.stack(decisions)
    out = {"decision": decision, "state": th.stack(states), "option_in": th.cat([x, y], -1)}
    if policy.gate == "learned":
        out["gate"] = policy.acquisition_net(decision).squeeze(-1)
    elif policy.gate == "coin":
        rate = policy.gate_rate
        out["gate"] = th.full(sigma.shape, float(np.log(rate / (1 - rate))))
    else:
        t = th.arange(n_steps, dtype=th.float64).unsqueeze(-1).expand(sigma.shape)
        due = th.ceil((t + 1) * policy.gate_rate) > th.ceil(t * policy.gate_rate)
        out["gate"] = th.where(due, 50.0, -50.0).float()
    out["action"] = policy.action_net(out["state"])
    out["value"] = policy.value_net(decision.detach()).squeeze(-1)
    if policy.n_options is not None:
        out["score"] = policy.option_score(out["option_in"]) @ policy.option_embeddings.T
    return out


def categorical(logits: th.Tensor, choice: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    log_p = F.log_softmax(logits, -1)
    return log_p.gather(-1, choice.unsqueeze(-1)).squeeze(-1), -(log_p.exp() * log_p).sum(-1)


def bernoulli(logit: th.Tensor, choice: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    p = th.sigmoid(logit)
    log_p = th.where(choice.bool(), F.logsigmoid(logit), F.logsigmoid(-logit))
    return log_p, -(p * F.logsigmoid(logit) + (1 - p) * F.logsigmoid(-logit))


def loss_by_hand(model: BONN | RPG, batch: EpisodeBatch) -> tuple[th.Tensor, dict[str, th.Tensor]]:
    """
    Equation (4) on the written-out forward, with the advantage as numbers (nothing flows through
    it): ``-mean(log pi * (R - b)) - ent * mean(H) [- gate_ent * mean(H_sigma)] [+ vf * mean((R - V)^2)]``.
    """
    policy = model.policy
    mask = batch.mask.float()
    n = mask.sum()
    returns = th.as_tensor(returns_by_hand(batch), dtype=th.float32)
    if isinstance(model, BONN):
        out = bonn_forward(policy, batch)
        log_p_sigma, h_sigma = bernoulli(out["gate"], batch.actions[..., 0])
        log_p_action, h_action = categorical(out["action"], batch.actions[..., 1])
        log_p, entropy = log_p_sigma + log_p_action, h_sigma + h_action
        if policy.n_options is not None:
            sigma = batch.actions[..., 0].float()
            log_p_index, h_index = categorical(out["score"], batch.actions[..., 2].clamp(min=0))
            log_p, entropy = log_p + sigma * log_p_index, entropy + sigma * h_index
    else:
        hidden, _ = policy.gru(policy.repr_net(batch.observations.float()))
        out = {"state": hidden, "decision": hidden, "action": policy.action_net(hidden)}
        out["value"] = policy.value_net(hidden.detach()).squeeze(-1)
        log_p, entropy = categorical(out["action"], batch.actions[..., 0])
        h_sigma = None
    if model.baseline == "value":
        base = out["value"].detach()
    elif model.baseline == "moving_average":
        base = th.as_tensor(model.moving_average(len(returns)), dtype=th.float32)[:, None]
    else:
        base = th.zeros(())
    out["advantage"] = (returns - base).detach()
    out["returns"] = returns
    loss = -(log_p * out["advantage"] * mask).sum() / n - model.ent_coef * (entropy * mask).sum() / n
    if h_sigma is not None:
        loss = loss - model.gate_ent_coef * (h_sigma * mask).sum() / n
    if model.baseline == "value":
        loss = loss + model.vf_coef * (((returns - out["value"]) ** 2) * mask).sum() / n
    return loss, out


def closed_forms(model: BONN | RPG, batch: EpisodeBatch, out: dict[str, th.Tensor]) -> dict[str, th.Tensor]:
    """
    The last layers' gradients in closed form: for a linear layer ``z = W u + b`` whose output
    enters the loss through ``dL/dz``, ``dW = sum_t dL/dz_t u_t^T`` and ``db = sum_t dL/dz_t``.
    """
    policy = model.policy
    with th.no_grad():
        mask = batch.mask.float()
        n = mask.sum()
        adv = out["advantage"] * mask / n
        ent = model.ent_coef * mask / n
        is_bonn = isinstance(model, BONN)
        actions = batch.actions[..., 1 if is_bonn else 0]
        pi = th.softmax(out["action"], -1)
        log_pi = th.log_softmax(out["action"], -1)
        entropy = -(pi * log_pi).sum(-1, keepdim=True)
        # d(-A log pi_a)/dz = -A (e_a - pi); d(-c H)/dz = c pi (log pi + H).
        dz = -adv.unsqueeze(-1) * (F.one_hot(actions, pi.shape[-1]) - pi) + ent.unsqueeze(-1) * pi * (log_pi + entropy)
        forms = {
            "action_net.weight": th.einsum("tbk,tbj->kj", dz, out["state"]),
            "action_net.bias": dz.sum((0, 1)),
        }
        if model.baseline == "value":
            # d(vf (R - V)^2)/dV = -2 vf (R - V).
            dv = -2 * model.vf_coef * (out["returns"] - out["value"]) * mask / n
            forms["value_net.weight"] = th.einsum("tb,tbj->j", dv, out["decision"])[None]
            forms["value_net.bias"] = dv.sum()[None]
        if is_bonn and policy.gate == "learned":
            sigma = batch.actions[..., 0].float()
            g = out["gate"]
            p = th.sigmoid(g)
            # d log P(sigma)/dg = sigma - p; dH/dg = -g p (1 - p).
            bonus = (model.ent_coef + model.gate_ent_coef) * mask / n
            dg = -adv * (sigma - p) + bonus * g * p * (1 - p)
            forms["acquisition_net.weight"] = th.einsum("tb,tbj->j", dg, out["decision"])[None]
            forms["acquisition_net.bias"] = dg.sum()[None]
        if is_bonn and policy.n_options is not None:
            sigma = batch.actions[..., 0].float().unsqueeze(-1)
            q = th.softmax(out["score"], -1)
            log_q = th.log_softmax(out["score"], -1)
            index = F.one_hot(batch.actions[..., 2].clamp(min=0), q.shape[-1])
            h_q = -(q * log_q).sum(-1, keepdim=True)
            ds = sigma * (-adv.unsqueeze(-1) * (index - q) + ent.unsqueeze(-1) * q * (log_q + h_q))
            # s_k = e_k . (W u + b): dL/d(W u + b) = sum_k dL/ds_k e_k.
            dpre = ds @ policy.option_embeddings
            forms["option_score.weight"] = th.einsum("tbk,tbj->kj", dpre, out["option_in"])
            forms["option_score.bias"] = dpre.sum((0, 1))
    return forms


def by_hand(model: BONN | RPG, batch: EpisodeBatch) -> tuple[dict[str, th.Tensor], dict[str, th.Tensor]]:
    """The by-hand loss's gradient of every parameter (autograd on the written-out forward), and the closed forms."""
    loss, out = loss_by_hand(model, batch)
    names, params = zip(*model.policy.named_parameters(), strict=True)
    grads = th.autograd.grad(loss, params, allow_unused=True)
    full = {k: th.zeros_like(p) if g is None else g for k, p, g in zip(names, params, grads, strict=True)}
    return full, closed_forms(model, batch, out)


def with_weights(model: BONN | RPG, seed: int) -> None:
    """Every parameter drawn afresh, biases included, so that no gradient is a bias-only special case."""
    gen = th.Generator().manual_seed(seed)
    with th.no_grad():
        for p in model.policy.parameters():
            p.copy_(th.randn(p.shape, generator=gen) * 0.5)


@pytest.mark.parametrize("baseline", ["moving_average", "value"])
def test_the_update_is_the_gradient_of_equation_4_by_hand(any_config, baseline: str) -> None:
    model = build(any_config, seed=1, baseline=baseline, max_grad_norm=None)
    with_weights(model, seed=1)
    # A baseline already holding values (a previous batch's), so that b_t is not zero.
    model.moving_average.update(np.linspace(5.0, 1.0, 200)[:, None], np.ones((200, 1), dtype=bool))
    batch = collected(model)
    full, forms = by_hand(model, batch)
    at_step = gradients_at_the_step(model)
    assert at_step.keys() == full.keys()
    for name, grad in full.items():
        th.testing.assert_close(at_step[name], grad, rtol=1e-4, atol=1e-6, msg=f"the gradient of {name}")
    for name, grad in forms.items():
        assert grad.abs().sum() > 0, name  # the closed form has something to compare
        th.testing.assert_close(at_step[name], grad, rtol=1e-4, atol=1e-6, msg=f"the closed-form gradient of {name}")
    if baseline == "moving_average":
        # No critic without the value baseline: nothing reaches it.
        assert all(th.count_nonzero(g) == 0 for k, g in at_step.items() if k.startswith("value_net"))


def test_the_critics_gradient_reaches_no_policy_parameter_and_the_advantage_is_detached(any_config) -> None:
    model = build(any_config, seed=2, baseline="value", max_grad_norm=None)
    with_weights(model, seed=2)
    batch = collected(model)
    policy = model.policy
    critic = {id(p) for p in policy.value_net.parameters()}
    evaluation = policy.evaluate_episodes(batch.observations, batch.actions)
    returns = th.as_tensor(returns_by_hand(batch), dtype=th.float32)
    value_loss = (((returns - evaluation.values) ** 2) * batch.mask).sum()
    for p in policy.parameters():
        (grad,) = th.autograd.grad(value_loss, p, retain_graph=True, allow_unused=True)
        if id(p) in critic:
            assert grad is not None
            assert grad.abs().sum() > 0
        else:
            assert grad is None or th.count_nonzero(grad) == 0  # the critic shapes no state
    # With vf_coef = 0 the policy loss alone: no gradient reaches the critic through the advantage.
    model.vf_coef = 0.0
    at_step = gradients_at_the_step(model)
    assert all(th.count_nonzero(g) == 0 for k, g in at_step.items() if k.startswith("value_net"))
    assert any(th.count_nonzero(g) > 0 for k, g in at_step.items() if not k.startswith("value_net"))


def test_the_policy_and_the_critic_are_clipped_apart_to_their_norms(any_config) -> None:
    clip = 0.05
    model = build(any_config, seed=3, baseline="value", max_grad_norm=clip)
    with_weights(model, seed=3)
    batch = collected(model)
    full, _ = by_hand(model, batch)
    at_step = gradients_at_the_step(model)
    critic = [k for k in full if k.startswith("value_net")]
    actor = [k for k in full if k not in critic]
    for part in (actor, critic):
        norm = th.sqrt(sum((full[k] ** 2).sum() for k in part))
        assert norm > 2 * clip  # both are clipped, by different factors
        clipped = th.sqrt(sum((at_step[k] ** 2).sum() for k in part))
        assert float(clipped) == pytest.approx(clip, rel=1e-4)
        for k in part:  # each scaled by its own part's factor, its direction kept
            th.testing.assert_close(at_step[k], full[k] * (clip / norm), rtol=1e-3, atol=1e-7)
    assert model.logger.name_to_value["train/grad_norm"] == pytest.approx(
        float(th.sqrt(sum((full[k] ** 2).sum() for k in actor))), rel=1e-4
    )


def test_the_dbonn_index_term_counts_only_on_acquisitions() -> None:
    model = BONN("DiscreteBonnPolicy", "CartPole-v1", acquisition_cost=0.5, n_episodes=5, n_envs=2, seed=4,
                 policy_kwargs=dict(n_options=4))  # fmt: skip
    with_weights(model, seed=4)
    batch = collected(model)
    policy = model.policy
    sigma = batch.actions[..., 0].bool()
    evaluation = policy.evaluate_episodes(batch.observations, batch.actions)
    score_params = list(policy.option_score.parameters())
    for field in ("log_prob", "entropy"):
        for where, zero in ((batch.mask & ~sigma, True), (batch.mask & sigma, False)):
            total = (getattr(evaluation, field) * where).sum()
            grads = th.autograd.grad(total, score_params, retain_graph=True, allow_unused=True)
            nonzero = sum(0 if g is None else int(th.count_nonzero(g)) for g in grads)
            assert (nonzero == 0) == zero, f"{field}: the index scores {'count' if zero else 'do not count'} off acquisitions"


def test_the_moving_average_by_hand_at_its_edges() -> None:
    from sb3_bonn.common.baselines import MovingAverageBaseline

    assert MovingAverageBaseline().rate == 0.5  # the default, as the algorithm's baseline_rate
    assert MovingAverageBaseline(1.0).rate == 1.0  # a rate of 1 keeps only the newest batch
    for rate in (0.0, -0.5, 1.5):
        with pytest.raises(ValueError, match="rate must be in"):
            MovingAverageBaseline(rate)
    baseline = MovingAverageBaseline(rate=0.5)
    # A batch padded beyond every episode: step 2 is reached by none, so it is neither set nor seen.
    baseline.update(np.array([[4.0, 2.0], [1.0, 3.0], [9.0, 9.0]]), np.array([[True, True], [True, True], [False, False]]))
    np.testing.assert_array_equal(baseline(4), [3.0, 2.0, 0.0, 0.0])
    np.testing.assert_array_equal(baseline.seen, [True, True, False])
    # A batch that reaches step 0 only blends it, and keeps step 1 as it was, still seen.
    baseline.update(np.array([[5.0], [7.0]]), np.array([[True], [False]]))
    np.testing.assert_array_equal(baseline(3), [4.0, 2.0, 0.0])
    np.testing.assert_array_equal(baseline.seen, [True, True, False])
    # Step 2 first reached now: it starts at its mean; steps 0 and 1 blend (step 1 was seen).
    baseline.update(np.array([[6.0], [4.0], [8.0]]), np.array([[True], [True], [True]]))
    np.testing.assert_array_equal(baseline(3), [5.0, 3.0, 8.0])
    np.testing.assert_array_equal(baseline.seen, [True, True, True])
    baseline.update(np.zeros((4, 1)), np.ones((4, 1), dtype=bool))
    assert baseline.values.shape == (4,)  # grown to the longest horizon, no further


def test_the_moving_average_is_read_before_the_batch_updates_it() -> None:
    # An episode's own return must not be in its baseline: the first batch's advantages are its
    # returns less the empty average (0), the second's less the first batch's step means (a step's
    # first observation sets its average).
    model = RPG("GruPolicy", "CartPole-v1", n_episodes=2, seed=0)
    returns = np.array([[3.0, 1.0], [2.0, 0.0]])
    mask = np.array([[True, True], [True, False]])
    first = model._advantages(returns, mask, th.zeros(2, 2)).numpy()
    np.testing.assert_allclose(first[mask], returns[mask])
    second = model._advantages(returns, mask, th.zeros(2, 2)).numpy()
    base = np.array([(3.0 + 1.0) / 2, 2.0])  # step 0: both episodes; step 1: the one that reached it
    np.testing.assert_allclose(second[mask], (returns - base[:, None])[mask])

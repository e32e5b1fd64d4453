"""The fast path's numpy kernels against the torch reference: same draws, same values, same gradients."""

import numpy as np
import pytest
import torch as th

from sb3_bonn import BONN, RPG
from sb3_bonn.common.kernels import GruCell, recurrence

BONN_CONFIGS = {
    "gru": {"option_model": "gru"},
    "linear": {"option_model": "linear"},
    "raw y": {"n_y": None, "option_model": "gru"},
    "d-bonn": {"n_options": 4},
    "coin": {"gate": "coin", "gate_rate": 0.3},
    "periodic": {"gate": "periodic", "gate_rate": 0.3},
}


def bonn(kwargs: dict, fast: bool = True, env: str = "CartPole-v1") -> BONN:
    return BONN("BonnPolicy", env, acquisition_cost=0.1, n_envs=4, seed=0, policy_kwargs={**kwargs, "fast": fast})


def collect(model, n_episodes: int = 6):
    """A collection of the model's, then its batch."""
    model.n_episodes = n_episodes
    model._setup_learn(10, None)
    model.collect_rollouts(model.env, model._init_callback(None), model.rollout_buffer, n_episodes)
    return model.rollout_buffer.get()


@pytest.mark.parametrize("config", BONN_CONFIGS)
def test_the_kernel_step_is_the_torch_step_for_the_same_draws(config: str) -> None:
    model = bonn(BONN_CONFIGS[config])
    kernel = model.policy.numpy_kernel()
    env = model.env
    obs = env.reset()
    state_t = model.policy.initial_state(env.num_envs)
    state_n = tuple(np.zeros((env.num_envs, s), np.float32) for s in model.policy.state_sizes)
    rng = np.random.default_rng(0)
    acquired = 0
    for _ in range(60):
        u = rng.random((env.num_envs, 3))
        with th.no_grad():
            a_t, lp_t, state_t = model.policy.step(
                {k: th.as_tensor(v) for k, v in obs.items()}, state_t, uniforms=th.as_tensor(u)
            )
        a_n, lp_n, state_n = kernel.step(obs, state_n, u)
        np.testing.assert_array_equal(a_n, a_t.numpy())
        np.testing.assert_allclose(lp_n, lp_t.numpy(), rtol=1e-5, atol=1e-6)
        for s_n, s_t in zip(state_n, state_t, strict=True):
            np.testing.assert_allclose(s_n, s_t.numpy(), rtol=1e-5, atol=1e-6)
        acquired += a_n[:, 0].sum()
        obs, _, dones, _ = env.step(a_n[:, :2])
        state_t = model.policy.reset_state(state_t, th.as_tensor(dones))
        state_n = tuple(np.where(dones[:, None], 0.0, s).astype(np.float32) for s in state_n)
    assert 0 < acquired < 60 * env.num_envs  # both kinds of step were taken


@pytest.mark.parametrize("config", BONN_CONFIGS)
def test_the_fast_update_has_the_reference_values_and_gradients(config: str) -> None:
    fast, reference = bonn(BONN_CONFIGS[config], True), bonn(BONN_CONFIGS[config], False)
    batch = collect(fast)
    assert batch.actions[..., 0].float().mean() > 0  # acquisitions in the batch
    assert_same_update(fast, reference, batch)


def assert_same_update(fast, reference, batch) -> dict[str, th.Tensor]:
    """
    The fast path's log-probabilities, entropies, values and gradients on ``batch`` are the torch
    reference's, for the same parameters (the reference's are set to the fast model's).

    :return: the gradients, by parameter name.
    """
    reference.policy.load_state_dict(fast.policy.state_dict())
    weights = th.randn(3, *batch.mask.shape, generator=th.Generator().manual_seed(1))
    grads, values = [], []
    for model in (fast, reference):
        model.policy.zero_grad()
        ev = model.policy.evaluate_episodes(batch.observations, batch.actions)
        mask = batch.mask.float()
        loss = ((ev.log_prob * weights[0] + ev.entropy * weights[1] + ev.values * weights[2]) * mask).sum()
        loss.backward()
        values.append([t.detach() * mask for t in (ev.log_prob, ev.entropy, ev.values)])
        grads.append({n: p.grad.clone() for n, p in model.policy.named_parameters() if p.grad is not None})
    for v_fast, v_ref in zip(*values, strict=True):
        th.testing.assert_close(v_fast, v_ref, rtol=1e-5, atol=1e-5)
    assert grads[0].keys() == grads[1].keys()
    for name in grads[0]:
        th.testing.assert_close(grads[0][name], grads[1][name], rtol=1e-4, atol=1e-5, msg=name)
    return grads[0]


@pytest.mark.parametrize("config", BONN_CONFIGS)
def test_the_sampled_log_probs_are_recomputed_by_the_fast_update(config: str) -> None:
    model = bonn(BONN_CONFIGS[config])
    batch = collect(model)
    with th.no_grad():
        ev = model.policy.evaluate_episodes(batch.observations, batch.actions)
    mask = batch.mask
    th.testing.assert_close(ev.log_prob[mask], batch.log_probs[mask], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("config", ["gru", "linear", "d-bonn"])
def test_y_reaches_nothing_on_the_steps_that_do_not_acquire_on_the_fast_path(config: str) -> None:
    model = bonn(BONN_CONFIGS[config])
    batch = collect(model)
    sigma = batch.actions[..., 0].bool()
    y = batch.observations["y"].clone().requires_grad_(True)
    noisy = th.where(sigma.unsqueeze(-1), y.detach(), th.randn_like(y) * 100)
    outs = []
    for obs_y in (y, noisy):
        ev = model.policy.evaluate_episodes({"x": batch.observations["x"], "y": obs_y}, batch.actions)
        outs.append(ev)
    for a, b in zip(outs[0][:3], outs[1][:3], strict=True):
        th.testing.assert_close(a, b, rtol=0, atol=0)
    ev = outs[0]
    (ev.log_prob.sum() + ev.entropy.sum()).backward()
    assert y.grad is not None
    assert th.all(y.grad[~sigma] == 0)
    assert th.any(y.grad[sigma] != 0)


@pytest.mark.parametrize("env", ["CartPole-v1", "Rooms2x2-v0"])
def test_the_gru_kernel_step_is_the_torch_step(env: str) -> None:
    model = RPG("GruPolicy", env, n_envs=3, seed=0)
    kernel = model.policy.numpy_kernel()
    assert kernel is not None
    obs = model.env.reset()
    state_t = model.policy.initial_state(3)
    state_n = (np.zeros((3, model.policy.n_gru), np.float32),)
    rng = np.random.default_rng(0)
    for _ in range(30):
        u = rng.random((3, 1))
        with th.no_grad():
            tensors = {k: th.as_tensor(v) for k, v in obs.items()} if isinstance(obs, dict) else th.as_tensor(obs)
            a_t, lp_t, state_t = model.policy.step(tensors, state_t, uniforms=th.as_tensor(u))
        a_n, lp_n, state_n = kernel.step(obs, state_n, u)
        np.testing.assert_array_equal(a_n, a_t.numpy())
        np.testing.assert_allclose(lp_n, lp_t.numpy(), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(state_n[0], state_t[0].numpy(), rtol=1e-5, atol=1e-6)
        obs, _, dones, _ = model.env.step(a_n[:, 0])
        state_t = model.policy.reset_state(state_t, th.as_tensor(dones))
        state_n = (np.where(dones[:, None], 0.0, state_n[0]).astype(np.float32),)


def test_the_recurrence_gradients_are_autograds() -> None:
    """The BPTT of the kernel against torch's autograd through the same equations, in float64."""
    g = th.Generator().manual_seed(0)
    horizon, batch, size = 6, 4, 3
    actor, option = th.nn.GRUCell(2, size).double(), th.nn.GRUCell(5, size).double()
    sigma = (th.rand(horizon, batch, generator=g) < 0.4).long()
    x = th.randn(horizon, batch, 2, dtype=th.float64, generator=g)
    y = th.randn(horizon, batch, 5, dtype=th.float64, generator=g)
    for use_gru in (True, False):

        def by_kernel(x: th.Tensor, y: th.Tensor, use_gru: bool = use_gru) -> th.Tensor:
            gi = th.nn.functional.linear(x, actor.weight_ih, actor.bias_ih)
            if use_gru:
                return recurrence(sigma, gi, actor, th.nn.functional.linear(y, option.weight_ih, option.bias_ih), option)
            return recurrence(sigma, gi, actor, th.tanh(y[..., :size]))

        assert th.autograd.gradcheck(by_kernel, (x.requires_grad_(True), y.requires_grad_(True)))

        # The recurrent weights too: gradcheck perturbs them in place, where the kernels' views see it.
        def by_weights(w_act: th.Tensor, w_opt: th.Tensor, use_gru: bool = use_gru) -> th.Tensor:
            return by_kernel(x.detach(), y.detach(), use_gru)

        assert th.autograd.gradcheck(by_weights, (actor.weight_hh, option.weight_hh), check_undefined_grad=False)


def test_gru_cell_is_torchs() -> None:
    cell = th.nn.GRUCell(3, 4)
    x, h = th.randn(5, 3), th.randn(5, 4)
    ours = GruCell(cell)
    out, _ = ours.forward(ours.input_part(x.numpy()), h.numpy())
    np.testing.assert_allclose(out, cell(x, h).detach().numpy(), rtol=1e-5, atol=1e-6)

"""Numpy kernels of the fast path: the rollout step and the hand-written BPTT of the update.

The policies are a few layers of five to sixty-four units. At that size a step costs what its
calls cost, not what they compute: a torch call is a few microseconds of dispatch (and autograd
records a node for each), a numpy call about one. So the fast path acts with the policies'
layers transcribed to numpy (read from the torch parameters, which the optimizer updates in
place, so nothing is copied), and the update runs the recurrence of a whole padded batch, forward
and backward, in numpy inside one ``torch.autograd.Function``: one autograd node where the torch
loop records a dozen per time step. Everything else of the update (the layers applied to the
whole batch at once, the losses, Adam) stays torch.

Every function here has a torch counterpart that the reference path uses and that the tests
compare it with: the same values for the same random draws, and the same gradients.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th


def as_array(tensor: th.Tensor) -> np.ndarray:
    """
    A numpy view of a CPU tensor's data (no copy: an optimizer's in-place step shows through).

    :param tensor: a CPU tensor, parameter or not.
    """
    return tensor.detach().numpy()


def sigmoid(x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The logistic function, through ``tanh`` (no overflow for large ``|x|``).

    :param x: an array.
    :param out: where to write it (``x`` itself: in place); ``None``: a new array.
    """
    out = np.multiply(x, 0.5, out=out)
    np.tanh(out, out=out)
    out *= 0.5
    out += 0.5
    return out


def log_sigmoid(x: np.ndarray) -> np.ndarray:
    """``log sigmoid(x)``, stable for large ``|x|``: ``min(x, 0) - log1p(exp(-|x|))``.

    :param x: an array.
    """
    return np.minimum(x, 0.0) - np.log1p(np.exp(-np.abs(x)))


def log_softmax(logits: np.ndarray) -> np.ndarray:
    """``log softmax`` over the last axis, shifted by the maximum as torch does.

    :param logits: ``(..., K)``.
    """
    shifted = logits - logits.max(axis=-1, keepdims=True)
    return shifted - np.log(np.exp(shifted).sum(axis=-1, keepdims=True))


def linear(x: np.ndarray, weight: np.ndarray, bias: np.ndarray | None) -> np.ndarray:
    """``x W^T + b``, as ``torch.nn.functional.linear``.

    :param x: ``(..., in)``.
    :param weight: ``(out, in)``.
    :param bias: ``(out,)``, or ``None``.
    """
    out = x @ weight.T
    return out if bias is None else out + bias


def sample_bernoulli(logit: np.ndarray, uniform: np.ndarray, deterministic: bool) -> tuple[np.ndarray, np.ndarray]:
    """
    ``sigma ~ Bernoulli(sigmoid(logit))`` from uniform draws (``sigma = 1`` iff ``u < p``), and its log-probability.

    :param logit: the log-odds of 1, ``(n,)``.
    :param uniform: one draw in [0, 1) per row, ``(n,)``.
    :param deterministic: ``sigma = 1`` iff ``logit > 0`` instead.
    """
    sigma = logit > 0 if deterministic else uniform < sigmoid(logit)
    return sigma.astype(np.int64), log_sigmoid(np.where(sigma, logit, -logit))


def sample_categorical(logits: np.ndarray, uniform: np.ndarray, deterministic: bool) -> tuple[np.ndarray, np.ndarray]:
    """
    A choice from ``softmax(logits)`` by inverting its cumulative distribution at ``uniform``,
    and its log-probability.

    :param logits: ``(n, K)``.
    :param uniform: one draw in [0, 1) per row, ``(n,)``.
    :param deterministic: the most likely choice instead.
    """
    log_p = log_softmax(logits)
    if deterministic:
        choice = log_p.argmax(axis=-1)
    else:
        cumulative = np.exp(log_p).cumsum(axis=-1)
        # The last bin takes what rounding leaves of the total below 1.
        choice = np.minimum((cumulative < uniform[:, None]).sum(axis=-1), logits.shape[-1] - 1)
    return choice, log_p[np.arange(len(choice)), choice]


LOG_SQRT_2PI = 0.5 * np.log(2.0 * np.pi)


def standard_normal(uniforms: np.ndarray) -> np.ndarray:
    """
    Standard normal draws from pairs of uniform ones (Box-Muller), in float64: the torch
    counterpart is :func:`sb3_bonn.common.distributions.standard_normal`.

    :param uniforms: ``(n, 2 d)`` draws in [0, 1): radii in the first ``d`` columns, angles in the last ``d``.
    """
    radius, angle = np.split(np.asarray(uniforms, dtype=np.float64), 2, axis=-1)
    return np.sqrt(-2.0 * np.log1p(-radius)) * np.cos(2.0 * np.pi * angle)


def sample_gaussian(
    mean: np.ndarray, log_std: np.ndarray, uniforms: np.ndarray, deterministic: bool
) -> tuple[np.ndarray, np.ndarray]:
    """
    A draw from ``N(mean, exp(log_std)^2)`` (diagonal) and its log-density, computed from the
    float32 draw that is recorded, so that the update's recomputation finds the same value.

    :param mean: ``(n, d)``.
    :param log_std: ``(d,)``.
    :param uniforms: ``(n, 2 d)`` draws in [0, 1) (see :func:`standard_normal`).
    :param deterministic: the mean instead.
    """
    noise = standard_normal(uniforms).astype(np.float32)
    action = mean if deterministic else (mean + np.exp(log_std) * noise).astype(np.float32)
    z = (action - mean) * np.exp(-log_std)
    return action, (-0.5 * z * z - log_std - LOG_SQRT_2PI).sum(axis=-1)


class ActorHead:
    """
    The actor's last layer and its draw in numpy, for the policy's action space: a softmax over
    ``Discrete`` actions (one uniform draw, the choice as an int64 column) or the diagonal
    Gaussian of a ``Box`` (``2 d`` draws, the unclipped sample as ``d`` float32 columns).

    :param action_net: the linear layer giving the logits or the mean.
    :param log_std: the Gaussian's state-independent log standard deviations (``None``: discrete).
    """

    def __init__(self, action_net: th.nn.Linear, log_std: th.Tensor | None) -> None:
        self.weight, self.bias = as_array(action_net.weight), as_array(action_net.bias)
        self.log_std = None if log_std is None else as_array(log_std)

    def __call__(self, h: np.ndarray, uniforms: np.ndarray, deterministic: bool) -> tuple[np.ndarray, np.ndarray]:
        """
        The actions' columns ``(n, m)`` and their log-probabilities ``(n,)`` from the states ``h``.

        :param h: ``(n, H)``.
        :param uniforms: ``(n, k)`` draws in [0, 1), the head's share of a step's draws.
        :param deterministic: the most likely action instead.
        """
        out = linear(h, self.weight, self.bias)
        if self.log_std is None:
            choice, log_p = sample_categorical(out, uniforms[:, 0], deterministic)
            return choice[:, None], log_p
        return sample_gaussian(out, self.log_std, uniforms, deterministic)


class GruCell:
    """
    One step of ``torch.nn.GRUCell`` on numpy views of its parameters, and its backward pass.

    Torch's equations, gates in its order ``(r, z, n)``: ``r = sigma(W_ir x + b_ir + W_hr h + b_hr)``,
    ``z = sigma(W_iz x + b_iz + W_hz h + b_hz)``, ``n = tanh(W_in x + b_in + r (W_hn h + b_hn))``,
    ``h' = (1 - z) n + z h``. The input part ``W_i x + b_i`` comes in precomputed (``gi``), for a
    whole batch of episodes at once in the update.

    :param cell: a ``GRUCell`` (or a one-layer ``GRU``, whose layer-0 parameters are read).
    """

    def __init__(self, cell: th.nn.Module) -> None:
        suffix = "" if isinstance(cell, th.nn.GRUCell) else "_l0"
        self.weight_ih = as_array(getattr(cell, f"weight_ih{suffix}"))
        self.bias_ih = as_array(getattr(cell, f"bias_ih{suffix}"))
        self.weight_hh = as_array(getattr(cell, f"weight_hh{suffix}"))
        self.bias_hh = as_array(getattr(cell, f"bias_hh{suffix}"))
        self.size = self.weight_hh.shape[1]

    def input_part(self, x: np.ndarray) -> np.ndarray:
        """``W_i x + b_i``, ``(..., 3 H)``.

        :param x: ``(..., in)``.
        """
        return linear(x, self.weight_ih, self.bias_ih)

    def forward(
        self, gi: np.ndarray, h: np.ndarray, cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """
        ``h'`` from the input part ``gi`` and ``h``, and what the backward pass needs: the gates
        ``(r, z)`` side by side ``(n, 2 H)``, ``r (W_hn h + b_hn)`` and ``n`` ``(n, H)`` each.

        :param gi: ``(n, 3 H)``.
        :param h: ``(n, H)``.
        :param cache: arrays of those shapes to write them into (views of a whole sequence's
            arrays in the update, so that its backward pass finds them without a copy); ``None``: new ones.
        """
        size = self.size
        rz_out, r_gh_n_out, n_out = (None, None, None) if cache is None else cache
        gh = linear(h, self.weight_hh, self.bias_hh)
        rz = sigmoid(np.add(gi[:, : 2 * size], gh[:, : 2 * size], out=rz_out), out=rz_out)
        r, z = rz[:, :size], rz[:, size:]
        r_gh_n = np.multiply(r, gh[:, 2 * size :], out=r_gh_n_out)
        n = np.add(gi[:, 2 * size :], r_gh_n, out=n_out)
        np.tanh(n, out=n)
        return n + z * (h - n), (rz, r_gh_n, n)

    def backward(
        self,
        grad_out: np.ndarray,
        keep: np.ndarray | None,
        h_prev: np.ndarray,
        cache: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """
        BPTT through a sequence of steps ``h_t = keep_t h'_t + (1 - keep_t) (...)``, ``h'_t`` this
        cell's step from ``h_{t-1}``: the gradients of the input parts, of ``W_hh`` and ``b_hh``,
        and of each ``h_t`` from every step after it.

        What the steps' gates contribute to the gradients does not depend on the gradient that
        flows back, so it is computed once for the whole sequence; the loop over time keeps only
        the products that carry the gradient from ``h_t`` to ``h_{t-1}``.

        :param grad_out: the gradients of the ``h_t`` from outside the recurrence, ``(T, n, H)``.
        :param keep: 1 where ``h_t`` is the cell's step, 0 where it is replaced, ``(T, n, 1)``;
            ``None``: the cell's step everywhere.
        :param h_prev: the steps' ``h`` (``h_{t-1}``), ``(T, n, H)``.
        :param cache: what :meth:`forward` wrote at each step, stacked: ``(T, n, 2 H)``,
            ``(T, n, H)``, ``(T, n, H)``.
        :return: the gradients of the input parts ``(T, n, 3 H)``, of ``W_hh`` ``(3 H, H)``, of
            ``b_hh`` ``(3 H,)``, and the whole gradients of the ``h_t`` ``(T, n, H)``.
        """
        rz, r_gh_n, n = cache
        horizon, batch, size = grad_out.shape
        # Each gate contiguous: numpy's loops over a strided (T, n, H) view cost five times as much.
        r, z = np.ascontiguousarray(rz[..., :size]), np.ascontiguousarray(rz[..., size:])
        # The derivatives of h' with respect to the gates' pre-activations, in torch's order
        # (r, z, n): for the input part's n that of tanh's argument, for the hidden part's r times it.
        one_minus_z = 1.0 - z
        d_n = 1.0 - n * n
        d_n *= one_minus_z
        planes = np.empty((3, horizon, batch, size), dtype=grad_out.dtype)
        np.multiply(d_n, r_gh_n, out=planes[0])
        planes[0] *= 1.0 - r
        np.subtract(h_prev, n, out=planes[1])
        planes[1] *= z
        planes[1] *= one_minus_z
        np.multiply(d_n, r, out=planes[2])
        coef = np.ascontiguousarray(planes.transpose(1, 2, 0, 3))  # (T, n, 3, H): a step's row whole
        grad = np.empty_like(grad_out)  # into h_t, by every path
        d_step = grad if keep is None else np.empty_like(grad_out)  # into h'_t
        d_gh = np.empty_like(coef)
        d_h = np.zeros((batch, size), dtype=grad_out.dtype)  # into h_t from the steps after t
        for t in range(horizon - 1, -1, -1):
            g = np.add(grad_out[t], d_h, out=grad[t])
            if keep is not None:
                g = np.multiply(g, keep[t], out=d_step[t])
            step = np.multiply(g[:, None, :], coef[t], out=d_gh[t]).reshape(batch, 3 * size)
            d_h = g * z[t] + step @ self.weight_hh
        d_gi = d_gh.copy()
        np.multiply(d_step, d_n, out=d_gi[:, :, 2])
        # Through torch, which keeps to its own thread setting: a product this long would start
        # numpy's BLAS threads, which spin on a core the other runs need.
        flat = th.from_numpy(d_gh.reshape(-1, 3 * size))
        d_w = (flat.T @ th.from_numpy(h_prev.reshape(-1, size))).numpy()
        return d_gi.reshape(horizon, batch, 3 * size), d_w, flat.sum(dim=0).numpy(), grad


class _Recurrence(th.autograd.Function):
    """
    BONN's actor recurrence over a padded batch (Section 4.1), forward and backward in numpy:
    ``h_t = o_t`` where ``sigma_t = 1``, else ``h_t = gru_act(x_t, h_{t-1})``, from ``h_{-1} = 0``,
    the options ``o_t`` given.
    """

    @staticmethod
    def forward(  # type: ignore[override]
        ctx: Any,
        sigma: th.Tensor,
        gi_act: th.Tensor,
        weight_hh_act: th.Tensor,
        bias_hh_act: th.Tensor,
        options: th.Tensor,
        actor: GruCell,
    ) -> th.Tensor:
        s = as_array(sigma).astype(bool)[..., None]
        gi = as_array(gi_act)
        opts = as_array(options)
        horizon, batch = s.shape[:2]
        shape, dtype = (horizon, batch, actor.size), gi.dtype
        # Where each step's h comes from and what its backward pass needs, one array each.
        h_prev = np.zeros((horizon + 1, *shape[1:]), dtype=dtype)
        cache = (
            np.empty((horizon, batch, 2 * actor.size), dtype=dtype),
            np.empty(shape, dtype=dtype),
            np.empty(shape, dtype=dtype),
        )
        for t in range(horizon):
            h_act, _ = actor.forward(gi[t], h_prev[t], (cache[0][t], cache[1][t], cache[2][t]))
            np.copyto(h_prev[t + 1], np.where(s[t], opts[t], h_act))
        ctx.actor, ctx.s, ctx.h_prev, ctx.cache = actor, s, h_prev[:-1], cache
        return th.from_numpy(h_prev[1:])

    @staticmethod
    def backward(ctx: Any, grad_h: th.Tensor) -> tuple[Any, ...]:  # type: ignore[override]
        s, g_out = ctx.s, as_array(grad_h)
        # h_t = where(s, o_t, h_act): where() passes the gradient to the branch it selected.
        keep = (~s).astype(g_out.dtype) if s.any() else None
        d_gi_act, d_w_act, d_b_act, grad = ctx.actor.backward(g_out, keep, ctx.h_prev, ctx.cache)
        d_options = grad * s
        return (
            None,
            th.from_numpy(d_gi_act),
            th.from_numpy(d_w_act),
            th.from_numpy(d_b_act),
            th.from_numpy(d_options),
            None,
        )


def _hh(cell: th.nn.Module) -> tuple[th.Tensor, th.Tensor]:
    suffix = "" if isinstance(cell, th.nn.GRUCell) else "_l0"
    return getattr(cell, f"weight_hh{suffix}"), getattr(cell, f"bias_hh{suffix}")


def option_chain(sigma: th.Tensor, gi_opt: th.Tensor, option_gru: th.nn.GRUCell) -> th.Tensor:
    """
    The options of the option GRU over a padded batch, ``(T, B, H)``:
    ``o_t = gru_opt([x_t, y_t], o_last)`` at the acquisitions, ``o_last`` the option of the
    episode's previous acquisition (0 before the first).

    The option GRU's state moves only at acquisitions, so its recurrence runs over each episode's
    acquisitions in order (``k = 0, 1, ...``), at most as many steps as the batch's most
    acquisitions in one episode, not over every time step: at an obs rate of 5% a twentieth of
    the calls. Where ``sigma_t = 0`` the value is a placeholder that the actor's ``where`` never
    selects, and the cell's inputs (so ``y``) there reach nothing.

    :param sigma: ``(T, B)`` acquisition choices.
    :param gi_opt: the option GRU's input part ``W_i [x_t, y_t] + b_i``, ``(T, B, 3 H)``.
    :param option_gru: the option GRU.
    """
    horizon, batch = sigma.shape
    rank = sigma.cumsum(0) - 1  # the acquisition's place among its episode's, where sigma = 1
    n_chain = int(rank[-1].max().item()) + 1 if horizon else 0
    if n_chain == 0:
        return gi_opt.new_zeros((horizon, batch, option_gru.hidden_size))
    t_idx, b_idx = th.nonzero(sigma, as_tuple=True)
    k_idx = rank[t_idx, b_idx]
    chain_in = gi_opt.new_zeros((n_chain, batch, gi_opt.shape[-1])).index_put((k_idx, b_idx), gi_opt[t_idx, b_idx])
    # A plain GRU over the chain: the actor's recurrence with no acquisition (its options unused).
    none = sigma.new_zeros((n_chain, batch))
    chain = _Recurrence.apply(
        none, chain_in, *_hh(option_gru), chain_in.new_zeros((n_chain, batch, option_gru.hidden_size)), GruCell(option_gru)
    )
    return chain[rank.clamp(min=0), th.arange(batch, device=sigma.device)]


def recurrence(
    sigma: th.Tensor,
    gi_act: th.Tensor,
    actor: th.nn.Module,
    options: th.Tensor,
    option_gru: th.nn.GRUCell | None = None,
) -> th.Tensor:
    """
    The states ``h_t`` ``(T, B, H)`` of BONN's actor over a padded batch, differentiable (see
    :class:`_Recurrence`): one autograd node for the actor's recurrence, and one for the option
    GRU's (:func:`option_chain`).

    :param sigma: ``(T, B)`` acquisition choices (0 everywhere: a plain GRU).
    :param gi_act: the actor GRU's input part ``W_i x_t + b_i``, ``(T, B, 3 H)``.
    :param actor: the actor's ``GRUCell`` (or one-layer ``GRU``).
    :param options: the options ``o_t`` ``(T, B, H)``, or, with ``option_gru``, its input part
        ``W_i [x_t, y_t] + b_i`` ``(T, B, 3 H)``.
    :param option_gru: the option GRU, ``None`` for given options.
    """
    if option_gru is not None:
        options = option_chain(sigma, options, option_gru)
    return _Recurrence.apply(sigma, gi_act.contiguous(), *_hh(actor), options.contiguous(), GruCell(actor))

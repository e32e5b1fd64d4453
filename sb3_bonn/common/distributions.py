"""Sampling and log-probabilities of the choices the policies make: categorical, Bernoulli, diagonal Gaussian.

Written out rather than taken from ``torch.distributions``: at one step of a few environments
the distribution objects cost more than the networks they sample from.
"""

from __future__ import annotations

import math

import torch as th
import torch.nn.functional as F


def sample_categorical(logits: th.Tensor, deterministic: bool, uniform: th.Tensor | None = None) -> th.Tensor:
    """
    Draw from ``softmax(logits)`` over the last axis of a ``(n, K)`` tensor (its mode if deterministic).

    :param logits: ``(n, K)`` unnormalised log-probabilities.
    :param deterministic: take the most likely choice instead of sampling.
    :param uniform: ``(n,)`` draws in [0, 1) to invert the cumulative distribution at, as the
        fast path's kernel does (:func:`sb3_bonn.common.kernels.sample_categorical`); ``None``:
        torch's own sampling.
    """
    if deterministic:
        return logits.argmax(dim=-1)
    probs = th.softmax(logits, dim=-1)
    if uniform is None:
        return th.multinomial(probs, 1).squeeze(-1)
    return (probs.cumsum(dim=-1) < uniform.unsqueeze(-1)).sum(dim=-1).clamp(max=logits.shape[-1] - 1)


def categorical_log_prob(logits: th.Tensor, choice: th.Tensor) -> th.Tensor:
    """
    Log-probability of ``choice`` under ``softmax(logits)``, over the last axis.

    :param logits: ``(..., K)`` unnormalised log-probabilities.
    :param choice: ``(...)`` int64 indices in ``[0, K)``.
    """
    return F.log_softmax(logits, dim=-1).gather(-1, choice.unsqueeze(-1)).squeeze(-1)


def categorical_log_prob_entropy(logits: th.Tensor, choice: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """
    Log-probability of ``choice`` under ``softmax(logits)`` and the entropy, over the last axis.

    :param logits: ``(..., K)`` unnormalised log-probabilities.
    :param choice: ``(...)`` int64 indices in ``[0, K)``.
    """
    log_p = F.log_softmax(logits, dim=-1)
    entropy = -(log_p.exp() * log_p).sum(dim=-1)
    return log_p.gather(-1, choice.unsqueeze(-1)).squeeze(-1), entropy


def sample_bernoulli(logit: th.Tensor, deterministic: bool, uniform: th.Tensor | None = None) -> th.Tensor:
    """
    Draw ``sigma ~ Bernoulli(sigmoid(logit))`` as int64 (``sigma = 1`` iff ``logit > 0`` if deterministic).

    :param logit: the log-odds of ``sigma = 1``.
    :param deterministic: take the more likely value instead of sampling.
    :param uniform: draws in [0, 1), the shape of ``logit`` (``sigma = 1`` iff ``u < p``); ``None``: torch's.
    """
    if deterministic:
        return (logit > 0).long()
    return ((th.rand_like(logit) if uniform is None else uniform) < th.sigmoid(logit)).long()


def bernoulli_log_prob(logit: th.Tensor, choice: th.Tensor) -> th.Tensor:
    """
    Log-probability of ``choice`` in {0, 1} under ``Bernoulli(sigmoid(logit))``.

    :param logit: the log-odds of ``1``.
    :param choice: 0 or 1, the shape of ``logit``.
    """
    return F.logsigmoid(th.where(choice.bool(), logit, -logit))


def bernoulli_log_prob_entropy(logit: th.Tensor, choice: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """
    Log-probability of ``choice`` in {0, 1} under ``Bernoulli(sigmoid(logit))`` and the entropy.

    :param logit: the log-odds of ``1``.
    :param choice: 0 or 1, the shape of ``logit``.
    """
    entropy = F.softplus(logit) - th.sigmoid(logit) * logit
    return bernoulli_log_prob(logit, choice), entropy


LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def standard_normal(uniforms: th.Tensor) -> th.Tensor:
    """
    Standard normal draws from pairs of uniform ones by the Box-Muller transform, as the fast
    path's kernel makes them (:func:`sb3_bonn.common.kernels.standard_normal`), in float64.

    :param uniforms: ``(n, 2 d)`` draws in [0, 1): the first ``d`` columns give the radii, the last ``d`` the angles.
    :return: ``(n, d)`` draws.
    """
    u = uniforms.to(th.float64)
    radius, angle = u.chunk(2, dim=-1)
    return th.sqrt(-2.0 * th.log1p(-radius)) * th.cos(2.0 * math.pi * angle)


def sample_gaussian(mean: th.Tensor, log_std: th.Tensor, deterministic: bool, uniforms: th.Tensor | None = None) -> th.Tensor:
    """
    Draw from the diagonal Gaussian ``N(mean, exp(log_std)^2)`` (its mean if deterministic), as
    SB3's ``DiagGaussianDistribution`` with its state-independent ``log_std``.

    :param mean: ``(n, d)`` means.
    :param log_std: ``(d,)`` log standard deviations.
    :param deterministic: take the mean instead of sampling.
    :param uniforms: ``(n, 2 d)`` draws in [0, 1) turned into normal ones by :func:`standard_normal`;
        ``None``: torch's ``randn``.
    """
    if deterministic:
        return mean
    noise = th.randn_like(mean) if uniforms is None else standard_normal(uniforms).to(mean.dtype)
    return mean + log_std.exp() * noise


def gaussian_log_prob_entropy(mean: th.Tensor, log_std: th.Tensor, action: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """
    Log-density of ``action`` under ``N(mean, exp(log_std)^2)``, summed over the last axis, and the entropy.

    :param mean: ``(..., d)`` means.
    :param log_std: ``(d,)`` log standard deviations.
    :param action: ``(..., d)`` actions (the unclipped samples).
    """
    z = (action - mean) * th.exp(-log_std)
    log_p = (-0.5 * z * z - log_std - LOG_SQRT_2PI).sum(dim=-1)
    entropy = (0.5 + LOG_SQRT_2PI + log_std).sum().expand(log_p.shape)
    return log_p, entropy

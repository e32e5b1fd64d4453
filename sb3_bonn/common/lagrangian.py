"""A Lagrange multiplier for a constraint on the acquisition rate, PID-controlled (not in the paper)."""

from __future__ import annotations

import math


class PIDLagrangian:
    """
    The multiplier ``lambda`` of the constraint ``J_c <= d`` (here: acquisitions / steps at most
    the target rate ``d``), updated once per batch by the PID Lagrangian method of Stooke, Achiam
    and Abbeel (2020, "Responsive Safety in Reinforcement Learning by PID Lagrangian Methods";
    OmniSafe's ``pid_lagrange.py``): with ``delta = J_c - d``,
    ``I <- max(0, I + K_I delta)`` and ``lambda = max(0, K_P delta + I + K_D max(0, J_c - J_c_prev))``.
    With ``K_P = K_D = 0`` it is plain dual ascent (RCPO, Tessler et al. 2019) at the rate ``K_I``.
    The integral term carries ``lambda`` to the price at which the policy acquires at the target;
    the proportional term answers an overshoot at once, without waiting for the integral. The
    defaults are slow dual ascent from the initial price: on CartPole a multiplier that moved
    faster (``ki`` 0.05, or ``kp`` 0.5) drove the price up while the actor still needed ``y`` and
    the task was lost, and one that started at 0 taught the actor to rely on ``y`` at every step
    (benchmarks/TUNING.md).

    With ``equality=True`` the constraint is ``J_c = d``, a set point: neither the integral nor
    ``lambda`` is held at 0, so that where the task needs fewer acquisitions than ``d`` the price
    turns negative (each acquisition pays) until the rate rises to ``d``. The multiplier of an
    equality constraint is free in sign; the inequality's is not.

    :param target: ``d``, the rate allowed, in (0, 1].
    :param ki: the integral gain (the dual ascent's step size).
    :param kp: the proportional gain.
    :param kd: the derivative gain (on rises of ``J_c`` only).
    :param initial: the multiplier's starting value (its integral's).
    :param equality: keep the rate at ``d`` rather than under it.
    """

    def __init__(
        self, target: float, ki: float = 0.005, kp: float = 0.0, kd: float = 0.0, initial: float = 0.0, equality: bool = False
    ) -> None:
        if not (isinstance(target, (int, float)) and 0.0 < target <= 1.0):
            raise ValueError(f"target_obs_rate is a fraction of the steps, in (0, 1]; got {target!r}")
        for name, gain in (("ki", ki), ("kp", kp), ("kd", kd), ("initial", initial)):
            if not (math.isfinite(gain) and gain >= 0):
                raise ValueError(f"the multiplier's {name} must be a finite number >= 0, got {gain}")
        if not isinstance(equality, bool):
            raise TypeError(f"the multiplier's equality must be True or False, got {equality!r}")
        self.target, self.ki, self.kp, self.kd = float(target), float(ki), float(kp), float(kd)
        self.floor = -math.inf if equality else 0.0
        self.integral = float(initial)
        self.previous: float | None = None
        self.value = float(initial)

    def update(self, rate: float) -> float:
        """
        Fold in the acquisition rate measured on the last batch; return the new multiplier.

        :param rate: ``J_c``, the batch's acquisitions / steps.
        """
        delta = rate - self.target
        self.integral = max(self.floor, self.integral + self.ki * delta)
        rise = 0.0 if self.previous is None else max(0.0, rate - self.previous)
        self.previous = rate
        self.value = max(self.floor, self.kp * delta + self.integral + self.kd * rise)
        return self.value

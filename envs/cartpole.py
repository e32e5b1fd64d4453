"""CartPole-v0 and CartPole-v1 as batched copies that equal gymnasium's single environment step for step."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.envs.classic_control import utils
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

from sb3_bonn_envs.vector import BatchedEnv, Info

RESET_BOUNDS = (-0.05, 0.05)  # CartPoleEnv.reset's default bounds of the state's uniform draw


class CartPoleVectorEnv(BatchedEnv):
    """
    ## Description
    ``num_envs`` copies of gymnasium's ``CartPoleEnv`` behind its registered time limit
    (``gym.make("CartPole-v0")``, 200 steps; ``"CartPole-v1"``, 500), stepped as numpy arrays in
    one call. The physics are ``CartPoleEnv.step``'s, written over a ``(4, num_envs)`` float64
    state with the constants read from a ``CartPoleEnv``: the same operations in the same order
    on the same float64 numbers, so copy ``i`` equals the single environment reset with seed
    ``s_i`` and stepped with the same actions, bit for bit (observations, rewards,
    terminations, truncations), including the episodes after an automatic reset.

    gymnasium's own ``CartPoleVectorEnv`` cannot: its copies share one generator and it resets
    them on the step after the end (``AutoresetMode.NEXT_STEP``, an extra step of reward 0).
    Here each copy has its own generator, seeded as the single environment's ``np_random``,
    and episodes end as in ``SyncVectorEnv`` with ``autoreset_mode=AutoresetMode.SAME_STEP``
    (:mod:`sb3_bonn_envs.vector`); only the resets' draws and the noise draws loop over the
    copies that need them.

    ## Action Space
    ``MultiDiscrete([2] * num_envs)``: push the cart left (0) or right (1), per copy. With
    probability ``epsilon`` an action is replaced by a uniformly random one, drawn from the
    copy's generator as ``sb3_bonn.ActionNoiseWrapper(gym.make("CartPole-v0"), epsilon)`` draws
    from the environment's ``np_random`` (a gymnasium ``Wrapper``'s ``np_random`` is the
    environment's); ``infos["action_replaced"]`` is then given, as that wrapper gives it.

    ## Observation Space
    ``CartPoleEnv``'s ``Box`` of 4 float32 (position, velocity, angle, angular velocity),
    ``(num_envs, 4)``.

    ## Rewards
    1 per step, the step that ends the episode included (with ``sutton_barto_reward``: 0 per
    step and -1 on the step that fails), as ``CartPoleEnv``.

    ## Termination
    Terminated when the pole leans more than 12 degrees or the cart leaves [-2.4, 2.4];
    truncated after ``max_episode_steps`` steps (``TimeLimit``'s rule).

    ## Registered Configurations
    Not registered (``CartPole-v0`` and ``-v1`` are gymnasium's, and their
    ``vector_entry_point`` is gymnasium's vector CartPole): ``sb3_bonn_envs.make_batched("CartPole-v0", 64)``
    gives this one with the id's time limit, or ``CartPoleVectorEnv(64, max_episode_steps=200)``.

    :param num_envs: the number of copies.
    :param max_episode_steps: the time limit (500, CartPole-v1's; CartPole-v0's is 200).
    :param epsilon: probability that an action is replaced by a random one.
    :param sutton_barto_reward: ``CartPoleEnv``'s reward of Sutton and Barto.
    :param render_mode: only ``None``.
    """

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = 500,
        epsilon: float = 0.0,
        sutton_barto_reward: bool = False,
        render_mode: str | None = None,
    ) -> None:
        self.physics = CartPoleEnv(sutton_barto_reward=sutton_barto_reward)  # the constants and the spaces
        if self.physics.kinematics_integrator != "euler":
            raise NotImplementedError("the batched CartPole steps with CartPoleEnv's Euler integrator only")
        super().__init__(
            num_envs, self.physics.observation_space, self.physics.action_space, epsilon, max_episode_steps, render_mode
        )
        self.sutton_barto_reward = bool(sutton_barto_reward)
        self.state = np.zeros((4, self.num_envs), dtype=np.float64)

    def _reset_copies(self, rows: np.ndarray, options: dict[str, Any] | None) -> None:
        low, high = utils.maybe_parse_reset_bounds(options, *RESET_BOUNDS)
        for i in rows:
            self.state[:, i] = self._rngs[i].uniform(low=low, high=high, size=(4,))

    def _advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p = self.physics
        x, x_dot, theta, theta_dot = self.state
        force = np.where(actions == 1, p.force_mag, -p.force_mag)
        costheta = np.cos(theta)
        sintheta = np.sin(theta)
        # CartPoleEnv.step's equations, term for term, so that the float64 results are the same.
        temp = (force + p.polemass_length * np.square(theta_dot) * sintheta) / p.total_mass
        thetaacc = (p.gravity * sintheta - costheta * temp) / (
            p.length * (4.0 / 3.0 - p.masspole * np.square(costheta) / p.total_mass)
        )
        xacc = temp - p.polemass_length * thetaacc * costheta / p.total_mass
        x = x + p.tau * x_dot
        x_dot = x_dot + p.tau * xacc
        theta = theta + p.tau * theta_dot
        theta_dot = theta_dot + p.tau * thetaacc
        self.state = np.stack((x, x_dot, theta, theta_dot))
        terminated = (
            (x < -p.x_threshold)
            | (x > p.x_threshold)
            | (theta < -p.theta_threshold_radians)
            | (theta > p.theta_threshold_radians)
        )
        rewards = np.where(terminated, -1.0, 0.0) if self.sutton_barto_reward else np.ones(self.num_envs)
        return rewards, terminated, np.zeros(self.num_envs, dtype=bool)

    def _observe(self, rows: np.ndarray | slice) -> np.ndarray:
        return np.ascontiguousarray(self.state[:, rows].T, dtype=np.float32)

    def _infos(self, rows: np.ndarray | slice, replaced: np.ndarray | None) -> Info:
        # CartPoleEnv gives no info; ActionNoiseWrapper adds action_replaced to a step's.
        if replaced is None or self.epsilon == 0.0:
            return {}
        return {"action_replaced": replaced[rows]}

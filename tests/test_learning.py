"""Seeded learning tests: small budgets, thresholds that a broken update cannot clear."""

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from sb3_bonn import BONN, RPG, evaluate

DELAY, OFFSET = 10, 10.0


class NowOrLater(gym.Env):
    """
    One choice at the first step: 1 now (action 0) or 2 after ``DELAY`` more steps (action 1), on
    top of ``OFFSET`` at every step of an episode that always lasts ``DELAY + 1`` steps. The
    observation is the one-hot of the step.

    Discounted at 0.9 the reward now is worth more (1 > 2 * 0.9**10 = 0.70): an update that drops
    the discount learns to wait. The offset dwarfs the difference (a return of about 69 against
    gaps of 0.3): an update without a baseline, or with one that holds the episode's own return,
    sees mostly noise at this budget.
    """

    observation_space = gym.spaces.Box(0.0, 1.0, (DELAY + 1,), dtype=np.float32)
    action_space = gym.spaces.Discrete(2)

    def _obs(self) -> np.ndarray:
        obs = np.zeros(DELAY + 1, dtype=np.float32)
        obs[min(self.t, DELAY)] = 1.0
        return obs

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.t, self.choice = 0, 0
        return self._obs(), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self.t == 0:
            self.choice = int(action)
        now = self.choice == 0 and self.t == 0
        later = self.choice == 1 and self.t == DELAY
        reward = OFFSET + (1.0 if now else 0.0) + (2.0 if later else 0.0)
        self.t += 1
        return self._obs(), reward, self.t == DELAY + 1, False, {}


def test_now_or_later_pays_what_its_docstring_says() -> None:
    env = NowOrLater()
    for action, rewards in ((0, [11.0] + [10.0] * DELAY), (1, [10.0] * DELAY + [12.0])):
        env.reset(seed=0)
        got = [env.step(action if t == 0 else 0)[1] for t in range(DELAY + 1)]
        assert got == rewards
        assert env.t == DELAY + 1
    discounted = [sum(0.9**t * r for t, r in enumerate(rs)) for rs in ([1.0], [0.0] * DELAY + [2.0])]
    assert discounted[0] > discounted[1] > 0.69


def p_now(model: RPG) -> float:
    """The trained policy's probability of taking the reward now, at the first step."""
    obs = th.zeros(1, 1, DELAY + 1)
    obs[0, 0, 0] = 1.0
    with th.no_grad():
        return float(model.policy.evaluate_episodes(obs, th.zeros(1, 1, 1, dtype=th.long)).log_prob.exp())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rpg_learns_the_discounted_choice_through_a_large_offset(seed: int) -> None:
    model = RPG("GruPolicy", NowOrLater, n_envs=8, n_episodes=16, seed=seed, learning_rate=0.02, gamma=0.9)
    model.learn(20_000)
    assert p_now(model) >= 0.9  # starts near 0.5


LENGTH = 6


class LookWhenTold(gym.Env):
    """
    Timing is all: a flag marks one step of each ``LENGTH``-step episode, drawn at random, and
    only there does the action pay, 1 if it matches a coin drawn afresh at every step. The flag is
    the low-level ``x`` (index 0), the one-hot of that step's coin the costly ``y``.

    An agent that acquires ``y`` on the flagged step and nowhere else scores 1 at a rate of
    ``1 / LENGTH``. A gate blind to the flag, the coin or the fixed period at a rate ``r``, lands
    an acquisition on the flagged step with probability ``r`` (the step is uniform): its expected
    reward is at most ``0.5 + 0.5 r``, however well the rest of the model learns.
    """

    observation_space = gym.spaces.Box(0.0, 1.0, (3,), dtype=np.float32)
    action_space = gym.spaces.Discrete(2)

    def _obs(self) -> np.ndarray:
        self.coin = int(self.np_random.integers(2))
        return np.array([self.t == self.flagged, self.coin == 0, self.coin == 1], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.t, self.flagged = 0, int(self.np_random.integers(LENGTH))
        return self._obs(), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        reward = float(self.t == self.flagged and int(action) == self.coin)
        self.t += 1
        return self._obs(), reward, self.t == LENGTH, False, {}


def test_look_when_told_pays_what_its_docstring_says() -> None:
    env = LookWhenTold()
    obs, _ = env.reset(seed=3)
    flags, paid = [], []
    for _ in range(LENGTH):
        coin = int(np.argmax(obs[1:]))
        flags.append(obs[0])
        obs, reward, terminated, _, _ = env.step(coin)  # the right answer at every step
        paid.append(reward)
    assert terminated
    assert sum(flags) == 1
    assert paid == flags
    env.reset(seed=3)
    assert [env.step(1 - env.coin)[1] for _ in range(LENGTH)] == [0.0] * LENGTH


def train_look_when_told(seed: int, **policy_kwargs: Any) -> dict[str, float]:
    """BONN trained on :class:`LookWhenTold` (lambda 0.1 after 40% of the steps at 0 and 20% rising), then evaluated."""
    model = BONN(
        "BonnPolicy",
        LookWhenTold,
        acquisition_cost=0.1,
        # y free at first, so that the actor learns to use it before the gate learns that it costs.
        cost_delay=0.4,
        cost_warmup=0.2,
        low_level=[0],
        n_envs=8,
        n_episodes=16,
        seed=seed,
        learning_rate=0.02,
        policy_kwargs=policy_kwargs,
    )
    model.learn(24_000)
    return evaluate(model, LookWhenTold, n_eval_episodes=400, seed=seed)


@pytest.mark.parametrize("seed", [0, 1])
def test_bonn_learns_when_to_look_and_beats_the_controls_at_its_own_rate(seed: int) -> None:
    learned = train_look_when_told(seed)
    rate = learned["obs_fraction"]
    assert rate <= 0.4  # starts at 0.5; 1 / LENGTH = 0.17 at best
    assert learned["reward_mean"] >= 0.8  # 0.5 for an agent that never looks
    for gate in ("coin", "periodic"):
        # The controls trained alike, at the learned gate's rate (the periodic gate, which always
        # acquires at step 0, rounds it up over 6 steps: more looking, never less).
        control = train_look_when_told(seed, gate=gate, gate_rate=rate)
        assert control["obs_fraction"] >= rate - 0.05, gate
        # At most 0.5 + 0.5 r in expectation (the docstring), 400 episodes: a standard error of 0.025.
        assert control["reward_mean"] <= 0.5 + 0.5 * control["obs_fraction"] + 0.08, gate
        assert learned["reward_mean"] >= control["reward_mean"] + 0.15, gate


def test_rpg_learns_cartpole() -> None:
    model = RPG("GruPolicy", "CartPole-v0", n_envs=8, seed=0, learning_rate=0.01)
    model.learn(60_000)
    result = evaluate(model, "CartPole-v0", n_eval_episodes=20, seed=0)
    assert result["reward_mean"] >= 150  # a random policy scores about 22


def test_bonn_learns_cartpole_and_cuts_acquisitions() -> None:
    model = BONN("BonnPolicy", "CartPole-v0", acquisition_cost=0.5, n_envs=8, seed=0, learning_rate=0.02, gamma=0.95)
    model.learn(200_000)
    result = evaluate(model, "CartPole-v0", n_eval_episodes=20, seed=0)
    assert result["reward_mean"] >= 120
    assert result["obs_fraction"] <= 0.35  # starts at 0.5

"""evaluate.py's servo power and current: the episode means of info's servo_power_w and
servo_current_a, in the table."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import husky_gym  # noqa: F401
from husky_gym import policies
from husky_gym.evaluation import report, run_episode
from husky_gym.evaluation.stats import summarise


def test_servo_metrics_are_the_episode_means_of_info() -> None:
    env = gym.make("HuskyLabTrot-v0", max_episode_steps=120)
    episode, _ = run_episode(env, policies.make("open-loop", env), seed=3)
    # The same episode stepped by hand.
    env.reset(seed=3)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    power, current = [], []
    truncated = False
    while not truncated:
        _, _, _, truncated, info = env.step(zero)
        power.append(info["servo_power_w"])
        current.append(info["servo_current_a"])
    assert episode.steps == len(power) == 120
    np.testing.assert_allclose(episode.servo_power_w, np.mean(power), rtol=1e-12)
    np.testing.assert_allclose(episode.servo_current_a, np.mean(current), rtol=1e-12)
    # Held by the rope at first: about the drives' idle 1.7 A at 30 V.
    assert 1.6 < episode.servo_current_a < 2.5
    table = report.markdown_table(summarise([episode]))
    assert "servo W" in table and "servo A" in table

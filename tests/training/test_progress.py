"""Training without a progress bar prints a progress line every interval, and at the end."""

from __future__ import annotations

from pathlib import Path

import pytest

from husky_gym.training import sb3 as trainer
from husky_gym.training.driver import TrainArgs, train
from husky_gym.training.progress import ProgressLogCallback

TINY = """
HuskyWalk-v1:
  n_timesteps: 256
  policy: 'MlpPolicy'
  n_steps: 64
  batch_size: 64
  n_epochs: 1
  policy_kwargs: "dict(net_arch=[16])"
"""


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_a_line_every_interval_with_steps_rate_eval_return_and_eta() -> None:
    clock, lines = _Clock(), []
    returns = iter([None, 812.37])
    cb = ProgressLogCallback(1000, interval_s=20.0, eval_return=lambda: next(returns),
                             clock=clock, out=lines.append)
    cb.num_timesteps = 0
    cb._on_training_start()
    assert lines == ["train: step 0 of 1,000; a line every 20 s"]
    cb.num_timesteps = 100
    clock.now += 19.9
    cb._on_step()
    assert len(lines) == 1  # not yet
    clock.now += 0.1
    cb._on_step()
    assert lines[-1] == "train: 100/1,000 steps (10 %), 5 steps/s, 20 s elapsed, ETA 3 min 00 s"
    cb.num_timesteps = 500
    clock.now += 20.0
    cb._on_step()
    assert lines[-1] == ("train: 500/1,000 steps (50 %), 12 steps/s, eval return 812.4, "
                         "40 s elapsed, ETA 40 s")


def test_the_interval_must_be_positive() -> None:
    with pytest.raises(ValueError, match="interval_s must be > 0"):
        ProgressLogCallback(10, interval_s=0)


def test_train_without_the_bar_prints_progress_lines(tmp_path: Path, monkeypatch,
                                                     capsys) -> None:
    hp = tmp_path / "hp.yml"
    hp.write_text(TINY)
    monkeypatch.setattr(trainer, "PROGRESS_INTERVAL_S", 1e-9)
    train(TrainArgs(env="HuskyWalk-v1", algo="ppo", hyperparams=str(hp),
                    run_dir=str(tmp_path / "runs"), eval_freq=128, eval_episodes=1,
                    checkpoint_freq=256, progress_bar=False, verbose=0,
                    env_kwargs={"max_episode_steps": 50}))
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("train:")]
    assert lines[0].startswith("train: step 0 of 256")
    assert any("/256 steps" in line and "ETA" in line and "eval return" in line
               for line in lines)
    assert lines[-1].startswith("train: 256 steps, 256 in")

"""Learning curves from a run folder's TensorBoard logs, merged over resumed event files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from torch.utils.tensorboard import SummaryWriter

from husky_gym.evaluation.curves import has_logs, plot_learning_curves, read_scalars


def _log(run: Path, part: str, points: dict[str, list[tuple[int, float]]]) -> None:
    writer = SummaryWriter(str(run / "tb" / part))
    for tag, series in points.items():
        for step, value in series:
            writer.add_scalar(tag, value, step)
    writer.close()


def test_scalars_merge_over_the_event_files_of_a_resumed_run(tmp_path: Path) -> None:
    run = tmp_path / "ppo" / "HuskyWalk-v1_1"
    assert not has_logs(run)
    _log(run, "ppo_0", {"eval/mean_reward": [(100, 1.0), (200, 2.0), (300, 2.5)],
                        "time/fps": [(100, 900.0)]})
    _log(run, "ppo_1", {"eval/mean_reward": [(300, 3.0), (400, 4.0)]})  # resumed at 300
    assert has_logs(run)
    scalars = read_scalars(run)
    steps, values = scalars["eval/mean_reward"]
    np.testing.assert_array_equal(steps, [100, 200, 300, 400])
    np.testing.assert_allclose(values, [1.0, 2.0, 3.0, 4.0])  # the later file wins step 300
    assert "rollout/ep_rew_mean" not in scalars
    path = plot_learning_curves([run], tmp_path / "out")
    assert path.exists() and path.stat().st_size > 10_000


def test_a_folder_without_logs_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no TensorBoard logs"):
        read_scalars(tmp_path)

"""The env's public edges: info keys on every ending, the previous action it observes, rendering
options, numeric kwargs of any numeric type, and what ``gym.make`` imports."""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401  (registers the ids)
from husky_gym.envs import ENV_IDS, LATEST_IDS
from husky_gym.envs.config import EnvConfig
from husky_gym.robot.params import ThrusterParams

DIVERGING = {"thrust_gain_range": (1e6, 1e6)}  # 20 MN per EDF: the state blows up


def _steps_until_end(env: gym.Env, action: np.ndarray, limit: int = 200):
    env.reset(seed=0)
    for _ in range(limit):
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return obs, reward, terminated, info
    raise AssertionError("the episode did not end")


@pytest.mark.parametrize("kwargs", [DIVERGING, {"max_roll": 1e-4}, {}],
                         ids=["physics_diverged", "roll_limit", "running"])
def test_every_info_has_every_key_however_the_step_ends(kwargs: dict) -> None:
    env = gym.make("HuskyNarrowPath-v1", **kwargs)
    _, reset_info = env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    if kwargs:
        obs, reward, terminated, info = _steps_until_end(env, zero)
        assert terminated and info["failure"] in ("physics_diverged", "roll_limit")
    else:
        obs, reward, terminated, _, info = env.step(zero)
        assert not terminated and info["failure"] is None
    assert info.keys() == reset_info.keys()
    assert np.isfinite(obs).all() and np.isfinite(reward)
    for key, value in info.items():
        if key != "failure":
            assert np.isfinite(value).all(), key


def test_the_readme_loop_runs_to_a_diverged_end() -> None:
    env = gym.make("HuskyNarrowPath-v1", **DIVERGING)
    env.reset(seed=0)
    for _ in range(200):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        line = f"x = {info['x_position']:.2f} m, roll = {info['roll']:.3f} rad"
        if terminated or truncated:
            break
    assert info["failure"] == "physics_diverged" and line


@pytest.mark.parametrize("env_id", sorted(LATEST_IDS))
def test_observed_previous_action_is_the_action_just_applied(env_id: str) -> None:
    env = gym.make(env_id)
    layout = env.unwrapped.layout
    obs, _ = env.reset(seed=0)
    assert np.array_equal(layout.group(obs, "previous_action"), np.zeros(env.action_space.shape))
    for value in (0.1, 0.2, 0.3):
        action = np.full(env.action_space.shape, value, dtype=np.float32)
        obs, *_ = env.step(action)
        assert np.allclose(layout.group(obs, "previous_action"), np.float64(action[0]),
                           atol=0.0), value


def test_previous_action_of_the_released_ids_is_as_released() -> None:
    env = gym.make("HuskyNarrowPath-v0")
    layout = env.unwrapped.layout
    env.reset(seed=0)
    seen = []
    for value in (0.1, 0.2, 0.3):
        obs, *_ = env.step(np.full(env.action_space.shape, value, dtype=np.float32))
        seen.append(float(layout.group(obs, "previous_action")[0]))
    assert seen == [0.0, np.float64(np.float32(0.1)), np.float64(np.float32(0.2))]


def test_each_released_id_has_a_newer_version_with_the_same_task() -> None:
    for env_id in ENV_IDS:
        assert env_id in LATEST_IDS or any(
            ENV_IDS[new] == {k: v for k, v in ENV_IDS[env_id].items()
                             if k != "previous_action_delay"}
            for new in LATEST_IDS) or env_id == "HuskyNarrowPathPush-v0", env_id


_NO_DISPLAY = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}


def _run(code: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("backend", ["egl", None])
def test_human_rendering_without_a_display_is_a_clear_error(backend: str | None) -> None:
    env = dict(_NO_DISPLAY)
    env.pop("MUJOCO_GL", None)
    if backend:
        env["MUJOCO_GL"] = backend
    code = ("import gymnasium as gym, husky_gym\n"
            "try:\n"
            "    gym.make('HuskyNarrowPath-v1', render_mode='human').reset()\n"
            "except ValueError as err:\n"
            "    print('ERROR', err)\n")
    out = _run(code, env)
    assert out.returncode == 0, out.stderr[-2000:]  # no SIGABRT
    assert "ERROR" in out.stdout and "render_mode" in out.stdout and "display" in out.stdout


def test_gymnasium_checker_with_its_defaults_passes_without_a_display() -> None:
    env = dict(_NO_DISPLAY, MUJOCO_GL="egl")
    code = ("import warnings, gymnasium as gym, husky_gym\n"
            "from gymnasium.utils.env_checker import check_env\n"
            "env = gym.make('HuskyNarrowPath-v1')\n"
            "warnings.simplefilter('error')\n"
            "check_env(env.unwrapped)\n"
            "print('OK', env.unwrapped.metadata['render_modes'])\n")
    out = _run(code, env)
    assert out.returncode == 0 and "OK" in out.stdout, out.stderr[-2000:]
    assert "'human'" not in out.stdout


def test_an_unknown_camera_is_an_error_naming_the_cameras() -> None:
    with pytest.raises(ValueError, match=r"camera_name.*'track'"):
        gym.make("HuskyWalk-v1", render_mode="rgb_array", camera_name="nope")


def test_frames_larger_than_the_default_buffer_are_rendered_whole() -> None:
    env = gym.make("HuskyWalk-v1", render_mode="rgb_array", width=2400, height=1200)
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (1200, 2400, 3)
    # The picture reaches the far corner: the sky is not the black of an unrendered buffer.
    assert frame[-50:, -50:].max() > 0 and frame[:50, -50:].max() > 0


def test_render_size_has_a_named_limit() -> None:
    with pytest.raises(ValueError, match="width"):
        EnvConfig(width=100_000)


def test_bias_thrust_is_bounded_by_the_edfs() -> None:
    max_n = ThrusterParams().max_thrust_n
    EnvConfig(bias_thrust=max_n)
    with pytest.raises(ValueError, match=rf"bias_thrust.*\[0.0, {max_n}\]"):
        EnvConfig(bias_thrust=30.0)


def test_numpy_scalars_and_arrays_are_accepted_as_python_numbers() -> None:
    cfg = EnvConfig.from_kwargs(frame_skip=np.int64(5), beam_width=np.float32(0.1),
                                scene="beam", wrench_scale=np.array([20.0, 6.0, 3.0]),
                                friction_range=[np.float64(0.9), 1.1], action_latency=np.int32(1),
                                speed_action=np.bool_(True), bias_thrust=5)
    assert type(cfg.frame_skip) is int and type(cfg.action_latency) is int
    assert type(cfg.beam_width) is float and type(cfg.bias_thrust) is float
    assert type(cfg.speed_action) is bool
    assert cfg.wrench_scale == (20.0, 6.0, 3.0) and all(type(v) is float for v in cfg.wrench_scale)
    assert cfg.friction_range == (0.9, 1.1)
    env = gym.make("HuskyNarrowPath-v1", frame_skip=np.int64(5), beam_width=np.float32(0.1))
    env.reset(seed=0)
    env.step(env.action_space.sample())


@pytest.mark.parametrize("kwargs, message", [
    ({"wrench_scale": 1.0}, r"wrench_scale must be 3 numbers"),
    ({"residual_scale": "0.01"}, r"residual_scale must be 3 numbers"),
    ({"friction_range": 1.0}, r"friction_range must be a pair"),
    ({"frame_skip": 5.0}, r"frame_skip must be an integer"),
    ({"frame_skip": np.float64(5)}, r"frame_skip must be an integer"),
    ({"beam_width": "0.1"}, r"beam_width must be a finite number"),
    ({"beam_width": np.nan}, r"beam_width must be a finite number"),
    ({"speed_action": 1}, r"speed_action must be True or False"),
    ({"width": True}, r"width must be an integer"),
])
def test_wrong_types_are_errors_naming_the_parameter(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        EnvConfig.from_kwargs(**kwargs)


def test_make_without_the_mpc_base_does_not_load_the_qp_solver() -> None:
    # scipy.sparse, not scipy: numba's import checks the version of an installed scipy.
    code = ("import sys, gymnasium as gym, husky_gym\n"
            "env = gym.make('HuskyNarrowPath-v1')\n"
            "env.reset(seed=0); env.step(env.action_space.sample())\n"
            "print(sorted(m for m in ('osqp', 'scipy.sparse', 'daqp') if m in sys.modules))\n")
    out = _run(code, dict(os.environ))
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "[]"



def test_the_pid_base_idles_at_the_env_bias_thrust() -> None:
    """At zero roll error the PID under ``base_thrust="pid"`` commands the env's bias per EDF
    (it used to keep its own 5 N whatever ``bias_thrust`` said)."""
    env = gym.make("HuskyNarrowPath-v1", base_thrust="pid", bias_thrust=8.0)
    controller = env.unwrapped.batch.controller
    controller.reset()
    level = controller.command(np.zeros(1), np.zeros(1))
    assert np.array_equal(level, np.full((1, 4), 8.0))

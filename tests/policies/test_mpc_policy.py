"""The linear MPC on the thrusters behind the policy interface."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401
from husky_gym.control.mpc import MPCParams
from husky_gym.policies.mpc import MPCPolicy

# Physics is expensive; one env of each kind for the whole module.
_ENVS: dict[str, gym.Env] = {}


def _env(env_id: str = "HuskyNarrowPath-v0", **kwargs) -> gym.Env:
    key = env_id + repr(sorted(kwargs.items()))
    if key not in _ENVS:
        _ENVS[key] = gym.make(env_id, **kwargs)
    return _ENVS[key]


def _at_rest(env: gym.Env, policy: MPCPolicy, roll_error: float = 0.0):
    """An observation and info at the level attitude, EDFs at the bias, given roll error."""
    obs, info = env.reset(seed=0)
    base = env.unwrapped
    s = base.layout.slices
    obs = obs.copy()
    obs[s["roll_pitch"]] = 0.0
    obs[s["angular_velocity"]] = 0.0
    obs[s["thrust"]] = base.config.bias_thrust / base.max_thrust
    info = dict(info, roll_error=roll_error, roll_error_rate=0.0)
    policy.reset(0)
    return obs, info


def test_acts_inside_the_action_space_and_reports_diagnostics() -> None:
    env = _env("HuskyNarrowPathPush-v0")
    policy = MPCPolicy(env)
    assert policy.name == "mpc"
    obs, info = env.reset(seed=0)
    policy.reset(0)
    assert policy.diagnostics is None
    for _ in range(30):
        action = policy.act(obs, info)
        assert env.action_space.contains(action)
        assert np.all(action[3:] == 0.0)  # the foot residuals are left alone
        obs, _, terminated, _, info = env.step(action)
        assert not terminated
    d = policy.diagnostics
    assert d.status == "solved" and not d.fallback_used and d.solve_time_s > 0
    assert policy.fallbacks == policy.episode_fallbacks == 0


@pytest.mark.parametrize("inputs", ["edf", "wrench"])
def test_zero_error_gives_the_zero_action(inputs: str) -> None:
    env = _env(action_mode="wrench")
    policy = MPCPolicy(env, inputs=inputs)
    obs, info = _at_rest(env, policy)
    action = policy.act(obs, info)
    np.testing.assert_allclose(action, 0.0, atol=2e-3)


@pytest.mark.parametrize("inputs", ["edf", "wrench"])
def test_positive_roll_error_raises_the_right_side_thrust(inputs: str) -> None:
    env = _env(action_mode="wrench")
    policy = MPCPolicy(env, inputs=inputs)
    obs, info = _at_rest(env, policy, roll_error=0.05)
    action = policy.act(obs, info)
    assert action[1] < -0.05  # negative roll torque: right side (-y) up
    base = env.unwrapped
    bias = base.allocation.wrench(np.full(4, base.config.bias_thrust))
    wrench = bias + action.astype(float) * np.asarray(base.config.wrench_scale)
    fr, fl, br, bl = base.allocation.allocate(wrench)
    assert fr > fl and br > bl  # FR, BR sit on the right


@pytest.mark.parametrize("seed", [0, 1])
def test_mpc_walks_five_seconds_on_the_beam(seed: int) -> None:
    env = _env()
    policy = MPCPolicy(env)
    obs, info = env.reset(seed=seed)
    policy.reset(seed)
    for _ in range(500):
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        assert not terminated, info.get("failure")
        assert abs(info["roll"]) < np.radians(5)
    assert policy.episode_fallbacks == 0


def test_model_switches() -> None:
    env = _env(action_mode="wrench")
    with_pendulum = MPCPolicy(env).controller
    free = MPCPolicy(env, pendulum=False, model_lag=False).controller
    dt = with_pendulum.params.dt_s
    # Gravity topples the roll: phi_ddot = m g h / I_s phi (~17.3 1/s^2 for the default robot).
    assert with_pendulum.pendulum_pole() == pytest.approx(4.16, abs=0.05)
    assert with_pendulum.continuous_a[2, 0] == pytest.approx(
        with_pendulum.pendulum_pole() ** 2, rel=1e-9)
    assert free.continuous_a[2, 0] == pytest.approx(0.0, abs=1e-6)
    assert with_pendulum.a.shape == (8, 8) and free.a.shape == (4, 4)
    # The lag states decay with the env's 60 ms EDF time constant over one step.
    assert with_pendulum.a[4, 4] == pytest.approx(np.exp(-dt / 0.06), rel=1e-9)
    # The terminal weight is the Riccati cost-to-go: symmetric positive semi-definite.
    p = np.array(with_pendulum.params.terminal)
    assert np.allclose(p, p.T) and np.linalg.eigvalsh(p).min() > -1e-9


def test_bad_configurations_raise() -> None:
    with pytest.raises(ValueError, match="action_mode"):
        MPCPolicy(_env(action_mode="residual"))
    with pytest.raises(ValueError, match="base_thrust"):
        MPCPolicy(_env(base_thrust="pid"))
    with pytest.raises(ValueError, match="Husky"):
        MPCPolicy(gym.make("CartPole-v1"))
    env = _env(action_mode="wrench")
    with pytest.raises(ValueError, match="inputs"):
        MPCPolicy(env, inputs="thrust")
    with pytest.raises(ValueError, match="discretization"):
        MPCPolicy(env, discretization="rk4")
    with pytest.raises(ValueError, match="attitude states"):
        MPCPolicy(env, MPCParams(q=(1.0, 1.0), r=(1.0, 1.0, 1.0), u_min=(0, -1, -1),
                                 u_max=(80, 1, 1)))
    with pytest.raises(ValueError, match="bias"):
        MPCPolicy(env, MPCParams(u_min=(30.0, -6.0, -4.8), u_max=(80.0, 6.0, 4.8)),
                  inputs="wrench")


@pytest.mark.parametrize("discretization", ["euler", "zoh"])
def test_relinearizing_mpc_balances_and_reports_its_timing(discretization: str) -> None:
    env = _env("HuskyNarrowPathPush-v0")
    policy = MPCPolicy(env, relinearize=True, discretization=discretization)
    fixed = MPCPolicy(env).controller
    obs, info = env.reset(seed=0)
    policy.reset(0)
    for _ in range(300):
        obs, _, terminated, _, info = env.step(policy.act(obs, info))
        assert not terminated, info.get("failure")
    c = policy.controller
    assert c.timing.linearize_s > 0 and c.timing.qp_s > 0
    assert c.timing.total_s >= c.timing.linearize_s + c.timing.qp_s
    # The model moved with the state, and stays close to the fixed one near level.
    assert c.a.shape == (1, 8, 8) and fixed.a.shape == (8, 8)  # per robot / shared
    assert not np.array_equal(c.a[0], fixed.a)
    tol = 0.05 if discretization == "zoh" else 0.2
    np.testing.assert_allclose(c.a[0], fixed.a, atol=tol)


def test_relinearized_model_is_exact_at_level_and_bias() -> None:
    """About the level attitude and the bias thrust, relinearising gives the built model."""
    env = _env("HuskyNarrowPathPush-v0")
    c = MPCPolicy(env, relinearize=True).controller
    fixed = MPCPolicy(env).controller
    c.reset()
    z = c.state(0.0, 0.0, 0.0, 0.0, c.bias_forces)
    a, b, cc = c._relinearized(z[0])
    np.testing.assert_allclose(a, fixed.a, atol=1e-6)
    np.testing.assert_allclose(b, fixed.b, atol=1e-6)
    np.testing.assert_allclose(cc, fixed.c, atol=1e-6)

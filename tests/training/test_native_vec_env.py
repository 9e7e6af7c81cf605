"""The native vector env trains exactly as SB3's DummyVecEnv of single envs does."""

from __future__ import annotations

import numpy as np
import torch

from husky_gym.training.sb3 import make_envs as _make_envs


def _train(vec_env: str) -> tuple[np.ndarray, list[float]]:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    env = VecNormalize(_make_envs("HuskyNarrowPath-v1", vec_env, 3, {"max_roll": 0.05}, 7))
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=48, n_epochs=2, seed=7,
                policy_kwargs={"net_arch": [16]})
    model.learn(192)
    params = torch.nn.utils.parameters_to_vector(model.policy.parameters()).detach().numpy()
    returns = [e["r"] for e in model.ep_info_buffer]
    env.close()
    return params, returns


def test_native_and_dummy_vec_envs_train_the_same_model() -> None:
    native, native_returns = _train("native")
    dummy, dummy_returns = _train("dummy")
    # The same episodes in order (VecMonitor sums returns in float32, Monitor in float64).
    assert native_returns and len(native_returns) == len(dummy_returns)
    np.testing.assert_allclose(native_returns, dummy_returns, rtol=1e-5)
    np.testing.assert_array_equal(native, dummy)

"""Gymnasium environments of the Husky Carbon and their registration.

Registering imports only Gymnasium's registry; MuJoCo loads when an env is made.
"""

from __future__ import annotations

import gymnasium as gym

CONTROL_HZ = 100  # default frame_skip 5 x 2 ms
EPISODE_S = 10.0
# A lateral push every 2-4 s, 20-30 N for 0.1-0.2 s: sized to a 4.4 kg robot on a 0.1 m beam.
PUSHES = {"push_magnitude": (20.0, 30.0), "push_duration": (0.1, 0.2),
          "push_interval": (2.0, 4.0)}

ENV_IDS: dict[str, dict] = {
    "HuskyWalk-v0": {"scene": "flat"},
    "HuskyNarrowPath-v0": {"scene": "beam"},
    "HuskyNarrowPathPush-v0": {"scene": "beam", **PUSHES},
}


def register_envs() -> None:
    for env_id, kwargs in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="husky_gym.envs.husky_env:HuskyEnv",
            max_episode_steps=int(EPISODE_S * CONTROL_HZ),
            kwargs=dict(kwargs),
        )


__all__ = ["ENV_IDS", "register_envs"]

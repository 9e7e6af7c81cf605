"""Gymnasium environments of the Husky Carbon and their registration.

Registering imports only Gymnasium's registry; MuJoCo loads when an env is made.
"""

from __future__ import annotations

import gymnasium as gym

from husky_gym.robot.params import EDF_DRAG_TORQUE_PER_THRUST_M

CONTROL_HZ = 100  # default frame_skip 5 x 2 ms
EPISODE_S = 10.0
# Lateral pushes at the trunk every 2-4 s. v1: 8-12 N for 0.1 s (0.8-1.2 N s), around the
# impulse (~1 N s) at which the roll PID survives about half the time. v0: 20-30 N for 0.1-0.2 s,
# the thesis-sized pushes that carry every controller measured off the beam (docs: Results).
PUSHES = {"push_magnitude": (8.0, 12.0), "push_duration": (0.1, 0.1),
          "push_interval": (2.0, 4.0)}
PUSHES_V0 = {"push_magnitude": (20.0, 30.0), "push_duration": (0.1, 0.2),
             "push_interval": (2.0, 4.0)}

LAB_ROPE = {"rope_fraction": 0.3, "rope_lowering_s": 3.0, "rope_stiffness": 2000.0}
# The EDFs' rotor drag (assumed size), so the Stabilize base and the action's Mz can yaw.
LAB_YAW = {"edf_drag_torque": EDF_DRAG_TORQUE_PER_THRUST_M, "wrench_axes": "Fz Mx My Mz"}

# The ids as released observed in ``previous_action`` the action of the step before the last
# (``previous_action_delay=1``); their newer versions observe the action just applied.
_RELEASED = {"previous_action_delay": 1}
ENV_IDS: dict[str, dict] = {
    "HuskyWalk-v0": {"scene": "flat", **_RELEASED},
    "HuskyNarrowPath-v0": {"scene": "beam", **_RELEASED},
    "HuskyNarrowPathPush-v0": {"scene": "beam", **PUSHES_V0, **_RELEASED},
    "HuskyNarrowPathPush-v1": {"scene": "beam", **PUSHES, **_RELEASED},
    "HuskyWalk-v1": {"scene": "flat"},
    "HuskyNarrowPath-v1": {"scene": "beam"},
    "HuskyNarrowPathPush-v2": {"scene": "beam", **PUSHES},
    # Half the beam: a 0.05 m path, the narrow trot with its feet on the line, starting from a
    # 3 cm stance (the hips are 9 cm apart).
    "HuskyLine-v0": {"scene": "beam", "beam_width": 0.05, "stance_width": 0.03},
    # The beam at a commanded speed: 0.1-0.4 m/s, drawn again every 4-8 s and observed; the
    # reward tracks it and the last action entry moves the gait's clock (1 + a times nominal).
    "HuskyNarrowPathSpeed-v0": {"scene": "beam", "speed_action": True,
                                "speed_command": (0.1, 0.4), "speed_command_interval": (4.0, 8.0),
                                "forward_reward_weight": 0.0, "tracking_reward_weight": 1.0},
    # The lab's set-up (thesis ch. 6): flat floor, cross feet, the trot of fig. 6.4 (0.1 m
    # steps, 0.5 s cycle), the EDFs under the Pixhawk's Stabilize, and the support rope
    # lowering the robot from its whole weight to 30 % of it over the first 3 s; the gait in
    # the thesis firmware's 5-point Bezier convention; rotor drag gives the EDFs yaw authority.
    "HuskyLabTrot-v0": {"scene": "flat", "feet": "cross", "gait": "trot", "gait_curve": "thesis",
                        "base_thrust": "stabilize", **LAB_ROPE, **LAB_YAW},
}
# The newest version of each task; HuskyNarrowPathPush-v0's pushes live on only as released.
LATEST_IDS = ("HuskyWalk-v1", "HuskyNarrowPath-v1", "HuskyNarrowPathPush-v2", "HuskyLine-v0",
              "HuskyNarrowPathSpeed-v0", "HuskyLabTrot-v0")


def register_envs() -> None:
    for env_id, kwargs in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="husky_gym.envs.husky_env:HuskyEnv",
            vector_entry_point="husky_gym.envs.vector_env:HuskyVectorEnv",
            max_episode_steps=int(EPISODE_S * CONTROL_HZ),
            kwargs=dict(kwargs),
        )


__all__ = ["ENV_IDS", "LATEST_IDS", "register_envs"]

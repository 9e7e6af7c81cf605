#!/usr/bin/env python
"""Train PPO or SAC on a Husky environment; every flag: docs/training.md (or --help).

    python train.py --algo ppo --env HuskyNarrowPath-v1 --timesteps 100000
    python train.py --resume runs/ppo/HuskyNarrowPath-v1_1      # continue it as recorded

Ctrl-C saves at the end of the current rollout, prints the resume command and exits with 130.
"""

from husky_gym.training.driver import main

if __name__ == "__main__":
    main()

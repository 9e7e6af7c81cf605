#!/usr/bin/env python
"""Train PPO or SAC on a Husky environment; see husky_gym/training/trainer.py and the README.

    python train.py --algo ppo --env HuskyNarrowPath-v0 --timesteps 100000
"""

from husky_gym.training.trainer import main

if __name__ == "__main__":
    main()

#!/usr/bin/env python
"""Evaluate policies side by side on identical seeded episodes; every flag: docs/training.md.

    python evaluate.py --policies open-loop pid runs/ppo/HuskyNarrowPath-v1_1 \
        --envs HuskyNarrowPath-v1 --episodes 20 --out results/eval
"""

from husky_gym.evaluation.cli import main

if __name__ == "__main__":
    main()

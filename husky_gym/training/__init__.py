"""Training: one driver (``driver``: train.py's command line, plan, resume, run folder,
signals) with backends behind one interface (``backend``; ``sb3`` for stable-baselines3 and
SBX, ``rllib`` for Ray RLlib), hyperparameter files (``hyperparams``), callbacks, progress
lines, shipping a run as an agent (``ship``) and hyperparameter search (``tune``)."""

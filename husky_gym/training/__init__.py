"""What train.py and evaluate.py do: hyperparameters, run folders, callbacks, evaluation."""

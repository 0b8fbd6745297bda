"""The names of the files in a run's folder, apart from the modules that read and write them:
these import nothing, so a command can look into a folder before it imports torch."""

CHECKPOINT_NAME = "checkpoint.pt"
PREVIOUS_NAME = "checkpoint.prev.pt"
MODEL_NAME = "model.pt"
BEST_NAME = "best.pt"
CONFIG_NAME = "config.json"
METRICS_NAME = "metrics.csv"
CURVE_NAME = "learning_curve.png"
TENSORBOARD_DIR = "tensorboard"

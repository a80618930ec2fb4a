"""What omnijump learns from its offline dataset: the feasibility classifier, warm starts."""

from omnijump.learn.jfc import JFC, Metrics, TrainReport, evaluate, train_jfc
from omnijump.learn.warmstart import WarmStartModel, train_warmstart

__all__ = [
    "JFC",
    "Metrics",
    "TrainReport",
    "WarmStartModel",
    "evaluate",
    "train_jfc",
    "train_warmstart",
]

"""Training loops: the controller's DAgger on TorchRL collectors (and, later, the planner)."""

from topovln.train.checkpoint import load_checkpoint, load_controller, save_controller
from topovln.train.controller import DaggerConfig, TrainResult, train_controller
from topovln.train.rollouts import EpisodeResult, Trace, run_episodes
from topovln.train.samples import frames_to_samples, make_buffer, sample_inputs

__all__ = [
    "DaggerConfig",
    "EpisodeResult",
    "Trace",
    "TrainResult",
    "frames_to_samples",
    "load_checkpoint",
    "load_controller",
    "make_buffer",
    "run_episodes",
    "sample_inputs",
    "save_controller",
    "train_controller",
]

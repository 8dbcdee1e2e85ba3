"""Training loops: the controller's DAgger on TorchRL collectors, and the planner's teacher-forced
training (topovln.train.planner)."""

from topovln.data.source import DatasetMaps
from topovln.modules.planner.checkpoint import load_planner
from topovln.train.checkpoint import load_checkpoint, load_controller, save_controller
from topovln.train.controller import DaggerConfig, train_controller
from topovln.train.dagger import DaggerSchedule, DaggerTask, TrainResult, run_dagger
from topovln.train.planner import PlannerTrainConfig, train_planner
from topovln.train.planner_data import PlannerData, load_planner_data
from topovln.train.rollouts import EpisodeResult, Trace, run_episodes
from topovln.train.samples import frames_to_samples, make_buffer, sample_inputs

__all__ = [
    "DaggerConfig",
    "DaggerSchedule",
    "DaggerTask",
    "DatasetMaps",
    "EpisodeResult",
    "PlannerData",
    "PlannerTrainConfig",
    "Trace",
    "TrainResult",
    "frames_to_samples",
    "load_checkpoint",
    "load_controller",
    "load_planner",
    "load_planner_data",
    "make_buffer",
    "run_dagger",
    "run_episodes",
    "sample_inputs",
    "save_controller",
    "train_controller",
    "train_planner",
]

"""The paper's hierarchical controller: C_high (encoder + heads), the stubbornness bias, C_low."""

from topovln.modules.controller.bias import StubbornnessBias
from topovln.modules.controller.config import PRESETS, ControllerConfig, check_rotation_ensemble
from topovln.modules.controller.encoder import PanoramaEncoder, panorama_input
from topovln.modules.controller.ensemble import RotationEnsemble, ensembled
from topovln.modules.controller.heads import HighLevelController
from topovln.modules.controller.loss import (
    ControllerLoss,
    mirror_panoramas,
    mirror_sample,
    rotate_panoramas,
    rotate_sample,
)
from topovln.modules.controller.low_level import (
    LOW_LEVEL_CONTROLLERS,
    ClearanceController,
    ClearanceMemoryController,
    ClearanceMovedMemoryController,
    FacingController,
    LowLevelController,
    build_low_level,
    check_low_level,
)

__all__ = [
    "LOW_LEVEL_CONTROLLERS",
    "PRESETS",
    "ClearanceController",
    "ClearanceMemoryController",
    "ClearanceMovedMemoryController",
    "ControllerConfig",
    "ControllerLoss",
    "FacingController",
    "HighLevelController",
    "LowLevelController",
    "PanoramaEncoder",
    "RotationEnsemble",
    "StubbornnessBias",
    "build_low_level",
    "check_low_level",
    "check_rotation_ensemble",
    "ensembled",
    "mirror_panoramas",
    "mirror_sample",
    "panorama_input",
    "rotate_panoramas",
    "rotate_sample",
]

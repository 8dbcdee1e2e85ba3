"""End-to-end VLN agents after VLN-CE (Seq2Seq, CMA): observations and instruction straight to
actions, no map; trained by the same DAgger loop as the controller (``topovln.train.e2e``)."""

from topovln.modules.e2e.checkpoint import load_e2e, save_e2e
from topovln.modules.e2e.config import E2E_VARIANTS, N_ACTIONS, E2EConfig
from topovln.modules.e2e.loss import E2ELoss, inflection_weights
from topovln.modules.e2e.models import CMAAgent, Seq2SeqAgent, build_e2e_model
from topovln.modules.e2e.view import egocentric_view

__all__ = [
    "CMAAgent",
    "E2EConfig",
    "E2ELoss",
    "E2E_VARIANTS",
    "N_ACTIONS",
    "Seq2SeqAgent",
    "build_e2e_model",
    "egocentric_view",
    "inflection_weights",
    "load_e2e",
    "save_e2e",
]

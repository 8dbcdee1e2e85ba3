"""Device fields: "auto" resolves to CUDA only where it exists; bad names fail at the config."""

import pytest
import torch

from topovln.devices import resolve_device
from topovln.evaluate.controller import ControllerEvalConfig
from topovln.evaluate.planner import PlannerEvalConfig
from topovln.evaluate.vln import VLNEvalConfig
from topovln.train.e2e import E2EDaggerConfig
from topovln.train.planner import PlannerTrainConfig


def test_auto_is_cuda_exactly_when_available():
    expected = "cuda" if torch.cuda.is_available() else "cpu"
    assert resolve_device("auto").type == expected
    assert resolve_device("cpu") == torch.device("cpu")


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA")
def test_cuda_without_a_gpu_is_a_clear_error():
    with pytest.raises(ValueError, match="device='cuda:1': this machine has no CUDA device"):
        resolve_device("cuda:1")


@pytest.mark.parametrize(
    "make",
    [
        lambda d: PlannerTrainConfig(device=d),
        lambda d: PlannerEvalConfig(device=d),
        lambda d: VLNEvalConfig(device=d),
        lambda d: ControllerEvalConfig(device=d),
        lambda d: E2EDaggerConfig(device=d),
    ],
)
def test_every_loop_validates_its_device(make):
    assert make("auto").device == "auto"
    with pytest.raises(ValueError, match=r"\.device='gpu0': expected 'auto' or a torch device"):
        make("gpu0")

"""Device fields: "auto" resolves to CUDA only where it exists; bad names fail at the config.
The host facts and the weights digest that tell whether two runs computed alike."""

import pytest
import torch

from topovln.devices import host_info, resolve_device, weights_digest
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


def test_weights_digest_tells_weights_apart_and_ignores_order():
    w = {"a": torch.arange(4.0), "b": torch.ones(2, 2), "n": torch.tensor(3)}
    same = {"n": torch.tensor(3), "b": torch.ones(2, 2), "a": torch.arange(4.0)}
    assert weights_digest(w) == weights_digest(same)
    nudged = {**w, "a": torch.arange(4.0) + torch.tensor([1e-7, 0.0, 0.0, 0.0])}
    renamed = {"c" if k == "b" else k: v for k, v in w.items()}
    reshaped = {**w, "b": torch.ones(4)}
    recast = {**w, "a": torch.arange(4.0, dtype=torch.float64)}
    digests = {weights_digest(d) for d in (w, nudged, renamed, reshaped, recast)}
    assert len(digests) == 5 and all(len(d) == 16 for d in digests)


def test_host_info_names_what_decides_float_results():
    info = host_info()
    assert info["torch"] == torch.__version__ and info["threads"] == torch.get_num_threads()
    assert info["cpu"] and info["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert ("cuda" in info) == torch.cuda.is_available()

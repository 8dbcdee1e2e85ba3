"""DAgger collection on Ray (TorchRL's RayCollector) against the local backend, and a Ray worker
killed mid-collection."""

from __future__ import annotations

from dataclasses import replace

import pytest
import ray
import torch

from topovln import keys
from topovln.collectors import CollectorBackend, CollectorWorkerLost
from topovln.errors import RecipeError
from topovln.recipes import load_recipe
from topovln.train import load_checkpoint, train_controller
from topovln.train.controller import ControllerTask, DaggerConfig
from topovln.train.dagger import run_dagger


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray instance of 2 CPUs, no dashboard, shut down after the module's tests."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def two_workers(tiny: DaggerConfig, backend: str) -> DaggerConfig:
    """The tiny DAgger on 2 collector workers (one env each) of ``backend``, offline stage and
    one DAgger iteration: beta 0.75, so the learner's weights shipped to the workers act."""
    return replace(
        tiny,
        workers=2,
        envs_per_worker=1,
        collector=CollectorBackend(backend=backend, worker_memory_gb=0.5),
    )


# Slow: a local Ray instance beside the local collector (40-126 s here); on 2 cores loaded by
# other jobs the actors' start-up once outlasted TorchRL's 60 s weight-sync rendezvous (CI run,
# 2026-12-17), which open_collector now waits out before the first push.
@pytest.mark.slow
def test_ray_collects_the_frames_and_labels_of_the_local_backend(
    tiny_dagger, tmp_path, local_ray, stored_buffer
):
    results = {}
    for backend in ("local", "ray"):
        cfg = two_workers(tiny_dagger, backend)
        result = train_controller(cfg, tmp_path / backend, seed=0)
        _, samples = stored_buffer(tmp_path / backend, cfg)
        results[backend] = (result.history, samples)
    (local, local_samples), (on_ray, ray_samples) = results["local"], results["ray"]
    # Both backends stack the workers' batches in worker order and every worker seeds its envs
    # and DAgger draws from its own seed, so the runs are identical, frame for frame.
    assert [r["frames"] for r in on_ray] == [r["frames"] for r in local]
    assert [r["iteration"] for r in on_ray] == [0, 1]
    for key in ("phi", "rho", "kind", "scene", "subgoal", "iteration", ("o_curr", "rgb")):
        assert torch.equal(ray_samples[key], local_samples[key]), key
    labels = torch.bincount(ray_samples["phi"], minlength=24)
    assert labels.count_nonzero() > 1  # a real distribution, not one repeated label
    assert torch.equal(labels, torch.bincount(local_samples["phi"], minlength=24))


@pytest.mark.parametrize("backend", ["local", pytest.param("ray", marks=pytest.mark.slow)])
def test_sent_weights_reach_the_collector_workers(tiny_dagger, backend, request):
    """After send_weights, the workers act with the learner's new weights (here all zero, so
    C_high's logits in the collected frames are exactly zero)."""
    if backend == "ray":
        request.getfixturevalue("local_ray")
    task = ControllerTask(two_workers(tiny_dagger, backend))
    torch.manual_seed(0)
    model = task.make_model().eval()
    collector = task.open_collection(model, [1, 2, 3])
    try:
        batches = iter(collector)
        task.start_iteration(1, 0.0)  # beta 0: the learner acts on every step
        assert next(batches)[keys.CTRL_PHI_LOGITS].abs().max() > 0
        with torch.no_grad():
            for p in model.parameters():
                p.zero_()
        task.start_iteration(1, 0.0)
        next(batches)  # a batch may have been under way when the weights were sent
        assert next(batches)[keys.CTRL_PHI_LOGITS].abs().max() == 0
    finally:
        collector.shutdown()


@pytest.mark.slow  # two Ray runs (killed, then resumed): minutes on two shared cores
def test_a_killed_ray_worker_stops_the_run_with_its_samples_saved(
    tiny_dagger, tmp_path, local_ray, stored_buffer
):
    cfg = two_workers(tiny_dagger, "ray")
    batches = []

    class KilledInIteration1(ControllerTask):
        """Kills collector worker 1 after the first batch of iteration 1."""

        def to_samples(self, batch, iteration):
            if iteration == 1:
                batches.append(batch)
                if len(batches) == 1:
                    ray.kill(self._collector_parts[0].remote_collectors[1])
            return super().to_samples(batch, iteration)

    with pytest.raises(CollectorWorkerLost) as lost:
        run_dagger(KilledInIteration1(cfg), tmp_path, seed=0)
    message = str(lost.value)
    assert "\n" not in message and "iteration 1 stopped: a collector worker died" in message
    assert f"resume: {tmp_path}" in message
    state = load_checkpoint(tmp_path)
    assert state["iteration"] == 1 and state["buffer_len"] == cfg.offline_samples
    # The first batch of iteration 1 was aggregated before the kill: it is on disk.
    buffer, samples = stored_buffer(tmp_path, cfg)
    assert len(buffer) > cfg.offline_samples
    assert f"the {len(buffer)} samples collected so far" in message
    assert (samples["iteration"][cfg.offline_samples :] == 1).all()

    # Resuming keeps them and finishes the run.
    result = train_controller(cfg, tmp_path, seed=0)
    assert [r["iteration"] for r in result.history] == [0, 1]
    assert result.buffer_len == cfg.buffer_size


def test_backend_and_ray_settings_are_validated(tiny_dagger, monkeypatch):
    import topovln.jobs.controller  # noqa: F401 (registers controller_dagger)

    recipe = "recipes/controller_dagger.yaml"
    with pytest.raises(
        RecipeError, match=r"collector.backend: 'slurm' is not one of 'local', 'ray'"
    ):
        load_recipe(recipe, ["collector.backend=slurm"])
    assert load_recipe(recipe, ["collector.backend=ray"]).config.collector.backend == "ray"
    with pytest.raises(ValueError, match=r"CollectorBackend.backend='slurm': expected one of"):
        CollectorBackend(backend="slurm")
    with pytest.raises(ValueError, match="collector.backend='ray' needs workers >= 1"):
        replace(tiny_dagger, collector=CollectorBackend(backend="ray"))
    monkeypatch.setenv("RAY_ADDRESS", "10.0.0.1:6379")
    assert CollectorBackend(backend="ray").ray_init_config()["address"] == "10.0.0.1:6379"
    assert CollectorBackend(ray_address="auto").address() == "auto"
    with pytest.raises(ValueError, match="ray_num_cpus=2: only for a Ray started here"):
        CollectorBackend(backend="ray", ray_num_cpus=2).ray_init_config()
    monkeypatch.delenv("RAY_ADDRESS")
    config = CollectorBackend(backend="ray", ray_num_cpus=2).ray_init_config()
    assert config["address"] is None and config["num_cpus"] == 2
    assert config["include_dashboard"] is False

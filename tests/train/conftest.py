"""A tiny DAgger setup: house 3 (four rooms), 16 x 48 panoramas, a narrow C_high, in-process
collection. Maps are built once per session in pytest's temporary folder."""

from __future__ import annotations

import pytest

from topovln.envs import NavEnvConfig
from topovln.envs.plan_follow import PlanFollowConfig
from topovln.maps import ExplorationConfig, MapsConfig
from topovln.modules.controller import ControllerConfig
from topovln.sim import PanoramaConfig, SimConfig
from topovln.train import DaggerConfig


@pytest.fixture(scope="session")
def tiny_dagger(tmp_path_factory) -> DaggerConfig:
    env = PlanFollowConfig(
        nav=NavEnvConfig(sim=SimConfig(pano=PanoramaConfig(height=16, width=48)), max_steps=60),
        map_pano=PanoramaConfig(height=32, width=96),
        maps_dir=str(tmp_path_factory.getbasetemp() / "plan-follow-maps"),
        maps=MapsConfig(
            exploration=ExplorationConfig(n_trajectories=4, waypoints_per_trajectory=3)
        ),
        min_hops=1,
    )
    controller = ControllerConfig.preset(
        "cpu",
        pano_height=16,
        pano_width=48,
        conv_channels=(8, 8, 8, 8),
        embed_dim=32,
        classifier_hidden=(32,),
        regressor_hidden=(32,),
    )
    return DaggerConfig(
        controller=controller,
        env=env,
        train_scenes=(3,),
        eval_scenes=(3,),
        workers=0,
        envs_per_worker=2,
        frames_per_batch=40,
        offline_samples=60,
        iterations=1,
        samples_per_iteration=40,
        offline_epochs=1,
        epochs=1,
        batch_size=16,
        buffer_size=80,
        eval_episodes=1,
        fresh_samples=20,
        torch_threads=1,
    )


@pytest.fixture
def killed_in_iteration_1(monkeypatch, fail_on_second_call):
    """Makes the DAgger loop's training step raise in iteration 1 (after its collection);
    ``undo()`` restores it."""
    import topovln.train.dagger as dagger

    fail_on_second_call(dagger, "train_epochs", "killed")
    return monkeypatch


@pytest.fixture
def stored_buffer():
    """``stored_buffer(state_dir, config) -> (buffer, samples)``: a DAgger run's on-disk buffer
    reopened, and every sample it holds."""
    from topovln.train import make_buffer

    def read(state_dir, config):
        buffer = make_buffer(state_dir / "buffer", config.buffer_size, config.batch_size)
        buffer.loads(state_dir / "buffer")
        return buffer, buffer.storage[: len(buffer)].to_tensordict()

    return read

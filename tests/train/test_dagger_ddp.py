"""C_high's DAgger run under `torchrun --nproc_per_node 2` (gloo): rank 0 collects, evaluates and
writes; both ranks train on shares of rank 0's batches; the result loads in one process."""

from __future__ import annotations

from dataclasses import fields

import pytest
import torch

from topovln.jobs.controller import ControllerDaggerJob
from topovln.recipes import Recipe, TrackingConfig, dump_recipe
from topovln.train import load_checkpoint, load_controller
from topovln.train.controller import DaggerConfig


@pytest.mark.slow  # about a minute on 2 cores: SAPIEN renders the collection on rank 0
def test_two_ranks_train_c_high_on_rank_0s_samples(tiny_dagger, torchrun, tmp_path):
    cfg = ControllerDaggerJob(
        **{f.name: getattr(tiny_dagger, f.name) for f in fields(DaggerConfig)}
    )
    recipe = Recipe(
        "controller_dagger",
        "dagger2",
        cfg,
        tracking=TrackingConfig(backends=["csv"]),
        runs_dir=str(tmp_path / "runs"),
    )
    path = tmp_path / "dagger2.yaml"
    path.write_text(dump_recipe(recipe))
    torchrun("-m", "topovln", "run", str(path), cwd=tmp_path)
    (run,) = (tmp_path / "runs").glob("dagger2-*")
    state = load_checkpoint(run)
    history = state["history"]
    assert [r["iteration"] for r in history] == [0, 1]
    # The steps of one process: every sample of the buffer once per epoch, in batches of 16.
    assert [r["train_steps"] for r in history] == [60 // 16, 80 // 16]
    assert all(torch.isfinite(torch.tensor(r["train_loss"])) for r in history)
    assert len(state["rng_ranks"]) == 2
    assert not torch.equal(state["rng_ranks"][0]["loss_rng"], state["rng_ranks"][1]["loss_rng"])
    config, c_high = load_controller(run / "controller.pt")  # rank 0's file, in one process
    assert config == tiny_dagger.controller and not c_high.training

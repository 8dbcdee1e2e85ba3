"""The DAgger loop: schedule, tracking records, checkpoints, and resuming a killed run."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch
from tensordict import TensorDict

from topovln.modules.controller import HighLevelController
from topovln.train import load_checkpoint, load_controller, train_controller
from topovln.train.controller import ControllerTask, DaggerConfig, accuracy, expert_samples
from topovln.train.dagger import DaggerSchedule, train_epochs
from topovln.train.panoramas import PanoramaTable
from topovln.train.samples import make_buffer


def test_a_run_killed_mid_iteration_resumes_without_losing_data(
    tiny_dagger, tmp_path, killed_in_iteration_1, stored_buffer
):
    cfg = tiny_dagger
    with pytest.raises(RuntimeError, match="killed"):
        train_controller(cfg, tmp_path, seed=0)
    killed_in_iteration_1.undo()

    state = load_checkpoint(tmp_path)
    assert state["iteration"] == 1 and state["buffer_len"] == cfg.offline_samples
    assert state["offered"] == cfg.offline_samples
    assert [r["iteration"] for r in state["history"]] == [0]
    _, before = stored_buffer(tmp_path, cfg)
    assert len(before) == cfg.offline_samples

    seen = []
    result = train_controller(cfg, tmp_path, seed=0, on_iteration=lambda r, h: seen.append(r))
    assert [r["iteration"] for r in result.history] == [0, 1]
    assert [r["beta"] for r in result.history] == [1.0, 0.75]
    assert result.history[0] == state["history"][0]
    assert [r["iteration"] for r in seen] == [1]
    # 60 + 40 samples offered to 80 slots: the last 20 went through the reservoir, so both
    # iterations keep a share and the offline samples still there are intact.
    assert result.buffer_len == cfg.buffer_size
    assert result.history[1]["offered"] == cfg.offline_samples + cfg.samples_per_iteration
    _, after = stored_buffer(tmp_path, cfg)
    its = after["iteration"]
    assert (its[cfg.offline_samples :] == 1).all()  # appended while there was room
    assert 0 < int((its == 0).sum()) < cfg.offline_samples
    shares = result.history[1]
    assert shares["buffer_share_it0"] + shares["buffer_share_it1"] == pytest.approx(1.0)
    assert shares["buffer_share_it0"] == pytest.approx(float((its == 0).float().mean()))
    intact = (before["iteration"] == 0) & (its[: cfg.offline_samples] == 0)
    assert intact.any()
    for key in ("phi", "rho", ("o_curr", "rgb"), "o_k_row"):
        assert torch.equal(after[: cfg.offline_samples][intact][key], before[intact][key])
    # Every sample's plan panoramas are in the table, each stored once.
    table = PanoramaTable(tmp_path / "buffer" / "panoramas")
    rows = torch.cat([after["o_prev_row"], after["o_k_row"]])
    assert int(rows.max()) < len(table) == result.history[1]["panorama_rows"]
    assert len(table) < len(after)  # fewer rows than samples, let alone 2 a sample
    assert load_checkpoint(tmp_path)["iteration"] == 2

    record = result.history[1]
    for key in (
        "frames",
        "collect_fps",
        "train_loss",
        "train_phi_accuracy",
        "train_rho_abs_error",
        "train_samples_per_s",
        "fresh_phi_accuracy",
        "eval_success",
        "eval_success_pointgoal",
        "eval_success_ag",
        "eval_success_predefined",
        "buffer_len",
        "sample_bytes",
        "panorama_bytes",
    ):
        assert key in record, key
    assert record["samples"] == cfg.samples_per_iteration
    assert record["sample_bytes"] < record["stored_bytes_per_sample"] < 2 * record["sample_bytes"]
    config, c_high = load_controller(result.model_path)
    assert config == cfg.controller and not c_high.training
    # Nothing left to do: a finished run resumes to no further iteration.
    assert train_controller(cfg, tmp_path, seed=0).history == result.history


def test_heldout_houses_are_scored_on_the_same_expert_samples(tiny_dagger):
    # House 3's maps are built for the session; here it is the held-out house.
    cfg = replace(tiny_dagger, train_scenes=(4,), heldout_scenes=(3,), heldout_samples=24)
    task, model = ControllerTask(cfg), HighLevelController(cfg.controller).eval()
    try:
        record = task.evaluate(model, seed=7)
    finally:
        task.close()
    first = expert_samples(cfg, (3,), 24, seed=7)
    again = expert_samples(cfg, (3,), 24, seed=7)
    assert len(first) == 24 and (first["scene"] == 3).all() and (first["phi"] >= 0).all()
    for key in ("phi", "rho", ("o_prev", "rgb"), ("o_k", "depth"), ("o_curr", "rgb")):
        assert torch.equal(first[key], again[key]), key
    assert record["heldout_phi_accuracy"] == accuracy(model, first, "x")["x_phi_accuracy"]
    assert 0 <= record["heldout_phi_accuracy"] <= record["heldout_phi_within1"] <= 1
    with pytest.raises(ValueError, match=r"houses \[3\] are also train_scenes"):
        replace(tiny_dagger, heldout_scenes=(3, 5))


def test_a_buffer_with_inline_plan_panoramas_is_refused(tiny_dagger, tmp_path):
    (tmp_path / "buffer" / "storage" / "o_prev").mkdir(parents=True)  # the earlier format
    with pytest.raises(ValueError, match="plan panoramas inline.*start a new run"):
        train_controller(tiny_dagger, tmp_path, seed=0)


def test_an_unknown_device_is_an_error(tiny_dagger):
    with pytest.raises(ValueError, match="DaggerConfig.device='gpu0': expected 'auto'"):
        replace(tiny_dagger, device="gpu0")


def test_more_train_houses_than_collector_envs_is_an_error():
    base = DaggerConfig.preset("cpu")  # 2 workers x 3 envs
    assert replace(base, train_scenes=tuple(range(6))).train_scenes == tuple(range(6))
    with pytest.raises(ValueError, match="12 houses but .* = 6 collector envs.*6 houses would"):
        replace(base, train_scenes=tuple(range(12)))
    paper = DaggerConfig.preset("paper")
    assert len(paper.train_scenes) <= paper.workers * paper.envs_per_worker


def test_a_controller_rig_other_than_the_envs_is_an_error():
    base = DaggerConfig.preset("cpu")
    taller = replace(base.controller, camera_height=base.controller.camera_height + 0.5)
    with pytest.raises(ValueError, match=r"controller.camera_height=1.75 differs from env.nav.sim"):
        replace(base, controller=taller)
    wider = replace(base.controller, body_radius=0.3)
    with pytest.raises(ValueError, match=r"body_radius=0.3 differs from env.nav.agent_radius"):
        replace(base, controller=wider)


@pytest.mark.parametrize("schedule", ["constant", "linear"])
def test_each_training_phase_runs_at_the_scheduled_learning_rate(tmp_path, schedule):
    learner = torch.nn.Linear(2, 1)
    # A resumed optimiser carries the rate it last had; the schedule's rate replaces it.
    optimiser = torch.optim.AdamW(learner.parameters(), lr=0.5)
    seen = []

    class Loss(torch.nn.Module):
        def forward(self, batch):
            seen.append(optimiser.param_groups[0]["lr"])
            return TensorDict(loss=learner(batch["x"]).pow(2).mean())

    buffer = make_buffer(tmp_path / "buffer", max_size=16, batch_size=4)
    buffer.extend(TensorDict(x=torch.ones(16, 2), batch_size=[16]))
    schedule_cfg = DaggerSchedule(lr=0.01, lr_schedule=schedule)
    train_epochs(learner, Loss(), optimiser, buffer, epochs=2, schedule=schedule_cfg)
    steps = 2 * 16 // 4
    decay = [1 - s / steps for s in range(steps)] if schedule == "linear" else [1.0] * steps
    assert seen == pytest.approx([0.01 * d for d in decay])


def test_an_unknown_learning_rate_schedule_is_an_error():
    with pytest.raises(ValueError, match="lr_schedule='cosine': expected one of"):
        DaggerSchedule(lr_schedule="cosine")


def test_a_learner_trains_on_an_earlier_runs_buffer_without_collecting(
    tiny_dagger, tmp_path, stored_buffer
):
    source = replace(tiny_dagger, iterations=0)
    train_controller(source, tmp_path / "source", seed=0)
    _, samples = stored_buffer(tmp_path / "source", source)
    wider = replace(source.controller, conv_channels=(16, 16, 16, 16), embed_dim=48)
    cfg = replace(source, controller=wider, buffer_from=str(tmp_path / "source"))

    result = train_controller(cfg, tmp_path / "wide", seed=0)
    record = result.history[0]
    assert record["samples"] == record["frames"] == 0 and record["collect_fps"] == 0.0
    assert result.buffer_len == len(samples) and record["offered"] == source.offline_samples
    assert record["buffer_share_it0"] == 1.0 and record["train_steps"] > 0
    _, copied = stored_buffer(tmp_path / "wide", cfg)
    for key in ("phi", "rho", ("o_curr", "rgb"), "o_prev_row", "o_k_row", "iteration"):
        assert torch.equal(copied[key], samples[key]), key
    config, _ = load_controller(result.model_path)
    assert config.conv_channels == (16, 16, 16, 16)
    _, untouched = stored_buffer(tmp_path / "source", source)
    assert torch.equal(untouched["phi"], samples["phi"])

    with pytest.raises(ValueError, match="buffer_from=.*iterations=0 \\(got 1\\)"):
        replace(cfg, iterations=1)
    with pytest.raises(FileNotFoundError, match="buffer_from: .*nowhere.*checkpoint.pt"):
        train_controller(replace(cfg, buffer_from=str(tmp_path / "nowhere")), tmp_path / "a")
    with pytest.raises(ValueError, match=r"holds 60 samples, more than buffer_size=32"):
        train_controller(replace(cfg, buffer_size=32), tmp_path / "b")
    sim = cfg.env.nav.sim
    larger = replace(sim, pano=replace(sim.pano, height=32, width=96))
    env = replace(cfg.env, nav=replace(cfg.env.nav, sim=larger))
    controller = replace(wider, pano_height=32, pano_width=96)
    with pytest.raises(ValueError, match=r"panoramas are 16 x 48, this controller reads 32 x 96"):
        train_controller(replace(cfg, env=env, controller=controller), tmp_path / "c")

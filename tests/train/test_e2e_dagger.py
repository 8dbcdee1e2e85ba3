"""The end-to-end agents' DAgger on the tiny real dataset: the same loop as the controller's
(collector, on-disk buffer, checkpoints), whole episodes as samples, and a killed run that
resumes with no lost data."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch

from topovln.modules.e2e import load_e2e
from topovln.train import load_checkpoint
from topovln.train.e2e import E2EDaggerConfig, train_e2e


@pytest.fixture(scope="module")
def tiny_e2e(vln_setup, make_tiny_e2e_config) -> E2EDaggerConfig:
    return E2EDaggerConfig(
        agent=make_tiny_e2e_config(0, variant="cma"),
        dataset=str(vln_setup["data"]),
        maps_cache=vln_setup["maps"],
        max_steps=30,
        eval_max_steps=30,
        workers=0,
        frames_per_batch=30,
        offline_samples=3,
        iterations=1,
        samples_per_iteration=2,
        buffer_size=4,
        batch_size=2,
        offline_epochs=1,
        epochs=1,
        eval_episodes=1,
        eval_workers=0,
        fresh_samples=1,
    )


def test_a_killed_run_resumes_without_losing_episodes(
    tiny_e2e, tmp_path, killed_in_iteration_1, stored_buffer
):
    cfg = tiny_e2e
    with pytest.raises(RuntimeError, match="killed"):
        train_e2e(cfg, tmp_path, seed=0)
    killed_in_iteration_1.undo()

    state = load_checkpoint(tmp_path)
    assert state["iteration"] == 1 and state["buffer_len"] == cfg.offline_samples
    _, before = stored_buffer(tmp_path, cfg)
    assert (before["iteration"] == 0).all() and len(before) == cfg.offline_samples
    # Whole episodes: every stored one starts from the reset state and ends where its mask does.
    assert (before["prev_action"][:, 0] == -1).all()
    # beta = 1: the action taken is the expert's, so each step's previous action is the
    # expert's label one step earlier (never the step's own label).
    valid = before["mask"][:, 1:]
    assert torch.equal(before["prev_action"][:, 1:][valid], before["expert"][:, :-1][valid])
    lengths = before["mask"].sum(-1)
    assert torch.equal(lengths, before["length"]) and (lengths >= 1).all()
    assert (before["expert"][before["mask"]] >= 0).all()
    assert (before["expert"][~before["mask"]] == -1).all()
    assert before["view", "rgb"].dtype == torch.uint8
    assert before["view", "depth"].dtype == torch.float16

    result = train_e2e(cfg, tmp_path, seed=0)
    assert [r["iteration"] for r in result.history] == [0, 1]
    assert [r["beta"] for r in result.history] == [1.0, 0.75]
    assert result.history[0] == state["history"][0]
    # 3 + 2 episodes offered to 4 slots: one appended, one through the reservoir.
    assert result.buffer_len == cfg.buffer_size
    assert result.history[1]["offered"] == cfg.offline_samples + cfg.samples_per_iteration
    buffer, after = stored_buffer(tmp_path, cfg)
    its = after["iteration"]
    assert int(its[cfg.offline_samples]) == 1 and 2 <= int((its == 0).sum()) <= 3
    intact = its[: cfg.offline_samples] == 0
    assert torch.equal(after["expert"][: cfg.offline_samples][intact], before["expert"][intact])
    # Every iteration's episodes, the offline expert's included, are still sampled.
    drawn = torch.cat([buffer.sample()["iteration"] for _ in range(10)])
    assert set(drawn.tolist()) == {0, 1}
    for key in (
        "collect_fps",
        "sample_bytes",
        "train_loss",
        "train_accuracy",
        "eval_success",
        "fresh_action_accuracy",
        "buffer_share_it0",
        "buffer_share_it1",
    ):
        assert key in result.history[1], key
    config, model, meta = load_e2e(result.model_path)
    assert config == replace(cfg.agent, vocab_size=config.vocab_size)
    assert config.vocab_size > 1 and meta["vocab_digest"] and not model.training
    assert train_e2e(cfg, tmp_path, seed=0).history == result.history


def test_model_selection_never_uses_val_unseen(tiny_e2e):
    with pytest.raises(ValueError, match="eval_split='val_unseen'"):
        replace(tiny_e2e, eval_split="val_unseen")

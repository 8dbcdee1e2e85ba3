"""Planner training under `torchrun --nproc_per_node 2` (gloo, CPU) against one process: the
data-parallel pieces exactly (float64, tests/train/ddp_check.py), one epoch of the tiny planner
through `topovln run` (per-step losses, validation, rank 0's checkpoint loaded in one process),
resuming a checkpoint on two ranks (slow), and the one-line errors of a distributed launch."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from topovln.cli import main
from topovln.errors import TopovlnError
from topovln.modules.planner.checkpoint import load_planner, read_planner_checkpoint
from topovln.recipes import load_recipe
from topovln.tracking import Run, run_recipe
from topovln.train.planner_synthetic import TINY_PLANNER

ROOT = Path(__file__).resolve().parents[2]
# Per-step loss gaps of two ranks against one process. The float32 planner amplifies summation
# order through AdamW's early sign-like updates, so the gap grows with the steps and with the
# machine's kernels: at most 1.1e-3 on one 2-core machine, 2e-4 at step 2 and 8.4e-3 at step 5 on
# another (where ranks that skip the gradient all-reduce gave 2.2e-2 at step 2 and 4.7e-2 to
# 1.1e-1 after). Step 2, one update after one all-reduce, separates the two by 100x.
STEP2_TOLERANCE = 2e-3
LOSS_TOLERANCE = 2e-2


def relative(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((a - b).abs().max() / b.abs().max())


def losses(run_dir: Path) -> dict[int, float]:
    text = (run_dir / "csv" / "scalars" / "train" / "loss.csv").read_text()
    return {int(s): float(v) for s, v in (line.split(",") for line in text.split())}


@pytest.fixture(scope="module")
def recipe(planner_recipe) -> Path:
    return planner_recipe(
        "one",
        seed=0,
        map_kind="both",
        epochs=1,
        # 26 samples: batches of 5 (the last of 6) split 3 + 2 (3 + 3) over two ranks
        batch_size=5,
        lr=3e-4,
        bucket_pool=2,
        prefixes_per_path=2,
        # dropout masks are drawn per rank: no step-by-step comparison with them
        planner={**TINY_PLANNER, "dropout": 0.0},
    )


def test_ddp_pieces_match_one_process_exactly(torchrun, tmp_path):
    torchrun(
        str(ROOT / "tests" / "train" / "ddp_check.py"), str(tmp_path / "out.json"), cwd=tmp_path
    )
    result = json.loads((tmp_path / "out.json").read_text())
    assert result["shards_cover_once"] and result["broadcast"] == 0
    assert result["batchnorm_max_gap"] < 1e-12  # float64: outputs, gradients, running stats
    assert result["means_max_gap"] < 1e-12  # uneven shards, two means over different counts


def test_two_ranks_train_the_planner_like_one_process(recipe, torchrun, tmp_path):
    runs = Path(load_recipe(recipe).runs_dir)
    assert main(["run", str(recipe)]) == 0
    (one,) = runs.glob("one-*")
    # checkpoints inside the epoch too: every rank gathers its RNG state at steps 2 and 4
    args = ["run", str(recipe), "name=two", "checkpoint_every=2"]
    done = torchrun("-m", "topovln", *args, cwd=tmp_path)
    (two,) = runs.glob("two-*")  # rank 1 made no run directory of its own
    printed = [line for line in done.stdout.splitlines() if line.startswith(f"{two}:")]
    assert len(printed) == 1  # and printed nothing

    a, b = losses(one), losses(two)
    assert sorted(a) == sorted(b) == list(range(1, 6))  # the same 5 global batches
    assert abs(a[1] - b[1]) < 1e-5  # the same weights see the same first batch
    assert abs(a[2] - b[2]) < STEP2_TOLERANCE  # one update from the all-reduced gradients
    assert max(abs(a[s] - b[s]) for s in a) < LOSS_TOLERANCE
    summary = json.loads((two / "summary.json").read_text())
    assert summary["ranks"] == 2 and summary["train_samples"] == 26
    first = json.loads((one / "summary.json").read_text())
    assert abs(summary["final_val_loss"] - first["final_val_loss"]) < LOSS_TOLERANCE

    # Rank 0's checkpoint is a plain one-process checkpoint.
    model, pcfg, _, meta = load_planner(two / "checkpoints" / "last.pt")
    assert pcfg.variant == "cmtp" and meta["map_kind"] == "both" and not model.training
    state = read_planner_checkpoint(two / "checkpoints" / "last.pt")
    assert len(state["torch_rng_ranks"]) == 2 and state["epoch"] == 0
    reference = read_planner_checkpoint(one / "checkpoints" / "last.pt")["model"]
    assert state["model"].keys() == reference.keys()
    weights = [k for k in reference if "running" not in k and "num_batches" not in k]
    assert max(float((state["model"][k] - reference[k]).abs().max()) for k in weights) < 5e-3
    # BatchNorm's running statistics saw the global batches: measured 3.0 % apart at most
    # (one process with reversed rows: 3.3 %; ranks with their own statistics: 19 %).
    stats = [k for k in reference if "running" in k]
    assert max(relative(state["model"][k], reference[k]) for k in stats) < 0.1


def test_a_one_process_job_refuses_torchrun(monkeypatch, tmp_path):
    monkeypatch.setenv("WORLD_SIZE", "2")
    recipe = load_recipe(ROOT / "recipes" / "quickstart.yaml", [f"runs_dir={tmp_path}"])
    with pytest.raises(TopovlnError, match="job 'quickstart' runs as one process"):
        run_recipe(recipe)
    assert not list(tmp_path.iterdir())


def test_batches_too_small_for_the_ranks(recipe, monkeypatch):
    from topovln.jobs.planner import run_planner_train

    monkeypatch.setenv("WORLD_SIZE", "4")
    small = load_recipe(recipe, ["batch_size=6"])
    with pytest.raises(ValueError, match="batch_size=6: 4 ranks need >= 2 samples each"):
        run_planner_train(small, Run.follower(Path("unused")))


def test_a_follower_run_writes_nothing(tmp_path):
    run = Run.follower(tmp_path / "run")
    run.log_scalars({"loss": 1.0}, step=1)
    run.log_image("map", np.zeros((4, 4, 3), np.uint8), step=0)
    run.stage("eval").summary({"sr": 0.5})
    run.summary({"sr": 0.5})
    run.close()
    assert not (tmp_path / "run").exists()
    assert torch.distributed.is_initialized() is False


@pytest.mark.slow  # about 50 s on 2 cores; the default run loads rank 0's checkpoint above
def test_two_ranks_resume_a_checkpoint(recipe, torchrun, tmp_path):
    runs = Path(load_recipe(recipe).runs_dir)
    assert main(["run", str(recipe), "name=first", "planner.dropout=0.1"]) == 0
    (first,) = runs.glob("first-*")
    resume = f"resume={first}/checkpoints/last.pt"
    args = ["run", str(recipe), "name=resumed", "planner.dropout=0.1", "epochs=2", resume]
    torchrun("-m", "topovln", *args, cwd=tmp_path)
    (resumed,) = runs.glob("resumed-*")
    state = read_planner_checkpoint(resumed / "checkpoints" / "last.pt")
    assert state["epoch"] == 1 and len(state["history"]) == 2
    assert (
        state["history"][0] == read_planner_checkpoint(first / "checkpoints/last.pt")["history"][0]
    )
    assert sorted(losses(resumed)) == list(range(6, 11))  # epoch 1's five steps only
    # Each rank's dropout stream is saved, and differs between the ranks.
    one, two = state["torch_rng_ranks"]
    assert not torch.equal(one, two) and torch.equal(one, state["torch_rng"])

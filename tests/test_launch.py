"""`topovln launch`: which earlier attempt a requeued job resumes, a crashed attempt continued,
and a real submitit job (local executor) preempted after its first epoch and requeued."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest
import yaml

from topovln.commands.launch import (
    RecipeTask,
    attempts,
    finished,
    resume_override,
    run_attempt,
)
from topovln.errors import TopovlnError
from topovln.recipes import load_recipe


@pytest.fixture(scope="module")
def recipe(planner_recipe) -> Path:
    return planner_recipe("launched", epochs=2, batch_size=8)


def make_run(runs: Path, name: str, *files: str) -> Path:
    run = runs / name
    for f in files:
        (run / f).parent.mkdir(parents=True, exist_ok=True)
        (run / f).write_text("{}")
    run.mkdir(parents=True, exist_ok=True)
    return run


def test_the_newest_attempt_with_a_checkpoint_is_resumed(tmp_path):
    runs, name = tmp_path / "runs", "planner_cmtp-j42"
    assert resume_override("planner_train", runs, name) is None
    a = make_run(runs, f"{name}-20261217-010000", "checkpoints/last.pt")
    b = make_run(runs, f"{name}-20261217-020000", "checkpoints/last.pt")
    make_run(runs, f"{name}-20261217-030000")  # requeued again before its first epoch ended
    make_run(runs, "planner_cmtp-j421-20261217-040000", "checkpoints/last.pt")  # another job
    assert [r.name[-6:] for r in attempts(runs, name)] == ["010000", "020000", "030000"]
    assert resume_override("planner_train", runs, name) == f"resume={b}/checkpoints/last.pt"
    # DAgger state stays in the first run directory, which every resumed attempt writes.
    make_run(runs, "dagger-j7-20261217-010000", "checkpoint.pt")
    make_run(runs, "dagger-j7-20261217-020000", "controller.pt")
    assert resume_override("controller_dagger", runs, "dagger-j7") == (
        f"resume={runs}/dagger-j7-20261217-010000"
    )
    assert resume_override("vln_eval", runs, name) is None  # no resume: a fresh start
    assert finished(runs, name) is None
    (a / "summary.json").write_text('{"sr": 0.5}')
    assert finished(runs, name) == (a, {"sr": 0.5})


def test_a_crashed_attempt_is_continued_then_returned(recipe, fail_on_second_call):
    import topovln.train.planner as planner

    calls = fail_on_second_call(planner, "validate", "preempted")  # crashes in epoch 1
    with pytest.raises(RuntimeError, match="preempted"):
        run_attempt(str(recipe), ["seed=1"], "j1")
    runs = Path(load_recipe(recipe).runs_dir)
    (first,) = attempts(runs, "launched-j1")
    second, summary = run_attempt(str(recipe), ["seed=1"], "j1")
    assert yaml.safe_load((second / "recipe.yaml").read_text())["resume"] == str(
        first / "checkpoints" / "last.pt"
    )
    assert summary["final_epoch_s"] > 0 and len(calls) == 3  # epoch 1 only, not epoch 0 again
    again = run_attempt(str(recipe), ["seed=1"], "j1")  # a finished job is not rerun
    assert again == (second, json.loads((second / "summary.json").read_text()))
    assert len(calls) == 3 and len(attempts(runs, "launched-j1")) == 2


def children(pid: int) -> list[int]:
    """Processes whose parent is `pid` (Linux /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_a_preempted_submitit_job_is_requeued_and_resumes(recipe, tmp_path):
    import submitit

    task = RecipeTask(str(recipe), ["epochs=12", "name=preempted"])
    assert isinstance(task.checkpoint(), submitit.helpers.DelayedSubmission)
    executor = submitit.AutoExecutor(folder=tmp_path / "jobs", cluster="local")
    executor.update_parameters(timeout_min=10, tasks_per_node=1)
    job = executor.submit(task)
    runs = Path(load_recipe(recipe).runs_dir)
    deadline = time.time() + 120
    while not list(runs.glob(f"preempted-j{job.job_id}-*/checkpoints/last.pt")):
        assert time.time() < deadline and job.state in ("RUNNING", "PENDING"), job.stderr()
        time.sleep(0.05)
    for pid in children(int(job.job_id)):  # the tasks under submitit's local controller
        os.kill(pid, signal.SIGUSR2)  # what Slurm sends before a preemption or the time limit
    result = job.result()
    first, second = attempts(runs, f"preempted-j{job.job_id}")
    assert result["run_dir"] == str(second)
    assert yaml.safe_load((second / "recipe.yaml").read_text())["resume"] == str(
        first / "checkpoints" / "last.pt"
    )
    state = json.loads((second / "summary.json").read_text())
    assert state["chosen_epoch"] == 11 and "Caught signal SIGUSR2" in job.stderr()


def test_the_slurm_job_asks_one_task_per_gpu_and_the_preemption_signal(tmp_path, monkeypatch):
    import argparse

    from topovln.commands.launch import add, executor

    parser = argparse.ArgumentParser()
    add(parser)
    argv = ["slurm", "recipes/planner_cmtp.yaml", "--nodes", "2", "--gpus-per-node", "4"]
    argv += ["--partition", "gpu", "--time", "720", "--slurm", "constraint=a100"]
    args = parser.parse_args([*argv, "--folder", str(tmp_path / "jobs")])
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(TopovlnError, match='topovln launch slurm: Could not detect "srun"'):
        executor(args, distributed=True)
    (tmp_path / "srun").write_text("#!/bin/sh\nexit 1\n")
    (tmp_path / "srun").chmod(0o755)  # submitit only looks for srun before it submits
    script = executor(args, distributed=True)._executor._make_submission_file_text("CMD", "x")
    for line in ("nodes=2", "ntasks-per-node=4", "gpus-per-node=4", "partition=gpu"):
        assert f"#SBATCH --{line}\n" in script
    assert "#SBATCH --signal=USR2@120\n" in script and "#SBATCH --constraint=a100\n" in script
    with pytest.raises(TopovlnError, match="runs as one process; use --nodes 1"):
        executor(args, distributed=False)


def test_launch_errors_are_one_line(capsys):
    from topovln.cli import main

    argv = ["launch", "local", "recipes/quickstart.yaml", "--tasks-per-node", "2"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "topovln: error: recipes/quickstart.yaml: its job runs as one process; "
        "use --nodes 1 and --tasks-per-node 1"
    ]
    assert main(["launch", "local", "recipes/quickstart.yaml", "nope=1"]) == 2
    assert "nope" in capsys.readouterr().err


def test_the_ray_cluster_template_is_valid_bash():
    import subprocess

    template = Path(__file__).resolve().parents[1] / "scripts" / "slurm" / "ray_cpu_nodes.sbatch"
    assert subprocess.run(["bash", "-n", str(template)]).returncode == 0

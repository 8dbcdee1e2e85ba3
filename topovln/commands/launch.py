"""`topovln launch slurm|local RECIPE [key=value ...]`: a recipe as a submitit job (Slurm, or
local processes), one task per GPU, the tasks forming the torch.distributed job that
`topovln run` forms under torchrun (submitit exports RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR,
MASTER_PORT).

Requeue on preemption or timeout: the task is submitit-checkpointable, so Slurm's warning
signal requeues it with the same arguments. Every attempt names its run `<name>-j<job id>` and,
before it starts, looks for an earlier attempt of the same job: a finished one (summary.json) is
returned as it is; otherwise the newest one with a checkpoint is resumed through the job's own
resume key (`resume=<run>/checkpoints/last.pt` for planner_train, `resume=<run>` for the DAgger
jobs). Other jobs restart from scratch.

Example:
    topovln launch slurm recipes/planner_cmtp.yaml --nodes 2 --gpus-per-node 4 \\
        --partition gpu --time 720 threads=8
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from topovln.errors import TopovlnError

# Job -> (file that marks a resumable attempt, relative to its run directory; the value of the
# job's `resume` key for such a run directory).
RESUMES: dict[str, tuple[str, Callable[[Path], str]]] = {
    "planner_train": ("checkpoints/last.pt", lambda run: str(run / "checkpoints" / "last.pt")),
    "controller_dagger": ("checkpoint.pt", str),
    "e2e_dagger": ("checkpoint.pt", str),
}


def attempts(runs_dir: Path, name: str) -> list[Path]:
    """Run directories of a launched job's attempts (`<name>-<time>[-N]`), oldest first."""
    return sorted(runs_dir.glob(f"{name}-*"))


def resume_override(job: str, runs_dir: Path, name: str) -> str | None:
    """The override that makes a new attempt of job `job` (runs named `name`) continue the
    newest earlier attempt with a checkpoint; None when there is none or the job cannot resume.

    Example:
        >>> resume_override("planner_train", Path("runs"), "planner_cmtp-j4242")  # doctest: +SKIP
        'resume=runs/planner_cmtp-j4242-20261217-031500/checkpoints/last.pt'
    """
    if job not in RESUMES:
        return None
    marker, value = RESUMES[job]
    resumable = [run for run in attempts(runs_dir, name) if (run / marker).is_file()]
    return f"resume={value(resumable[-1])}" if resumable else None


def finished(runs_dir: Path, name: str) -> tuple[Path, dict[str, Any]] | None:
    """The attempt that already finished (it wrote summary.json) and its summary, if any."""
    for run in reversed(attempts(runs_dir, name)):
        if (run / "summary.json").is_file():
            return run, json.loads((run / "summary.json").read_text())
    return None


def run_attempt(recipe: str, overrides: Sequence[str], tag: str) -> tuple[Path, dict[str, Any]]:
    """Run (or continue, or return the finished) attempt of `recipe` tagged `tag`: its runs
    are named `<name>-<tag>`; returns (run directory, summary). All ranks decide alike: they
    read the same run directories before any of them starts a new one."""
    from topovln.recipes import load_recipe
    from topovln.tracking import run_recipe

    base = load_recipe(recipe, overrides)
    name = f"{base.name}-{tag}"
    runs_dir = Path(base.runs_dir)
    done = finished(runs_dir, name)
    if done is not None:
        return done
    extra = [f"name={name}"]
    resume = resume_override(base.job, runs_dir, name)
    if resume is not None:
        extra.append(resume)
    return run_recipe(load_recipe(recipe, [*overrides, *extra]))


class RecipeTask:
    """The submitted callable: one attempt of a recipe in a submitit job (see the module
    docstring); `checkpoint` makes submitit requeue it unchanged on preemption or timeout."""

    def __init__(self, recipe: str, overrides: Sequence[str]) -> None:
        self.recipe = str(Path(recipe).resolve())
        self.overrides = list(overrides)

    def __call__(self) -> dict[str, Any]:
        import submitit

        job = submitit.JobEnvironment()
        submitit.helpers.TorchDistributedEnvironment().export(set_cuda_visible_devices=False)
        run_dir, summary = run_attempt(self.recipe, self.overrides, f"j{job.job_id}")
        return {"run_dir": str(run_dir), **summary}

    def checkpoint(self) -> Any:
        import submitit

        return submitit.helpers.DelayedSubmission(RecipeTask(self.recipe, self.overrides))


def executor(args: argparse.Namespace, distributed: bool) -> Any:
    """The submitit executor for the command's options; a job that is not `distributed` (see
    `register_job`) gets one task on one node."""
    import submitit

    tasks = args.tasks_per_node or (max(args.gpus_per_node, 1) if distributed else 1)
    if not distributed and (tasks > 1 or args.nodes > 1):
        raise TopovlnError(
            f"{args.recipe}: its job runs as one process; use --nodes 1 and --tasks-per-node 1"
        )
    params: dict[str, Any] = dict(
        nodes=args.nodes,
        tasks_per_node=tasks,
        cpus_per_task=args.cpus_per_task,
        timeout_min=args.time,
        name=Path(args.recipe).stem,
    )
    if args.gpus_per_node:
        params["gpus_per_node"] = args.gpus_per_node
    if args.mem_gb:
        params["mem_gb"] = args.mem_gb
    if args.cluster == "slurm":
        slurm = {"partition": args.partition, "account": args.account, "qos": args.qos}
        params.update({f"slurm_{k}": v for k, v in slurm.items() if v})
        params["slurm_signal_delay_s"] = args.signal_delay_s
        extra = dict(_key_value(kv) for kv in args.slurm)
        if extra:
            params["slurm_additional_parameters"] = extra
    elif args.nodes != 1:
        raise TopovlnError(f"--nodes {args.nodes}: the local cluster has one node")
    try:
        ex = submitit.AutoExecutor(folder=args.folder, cluster=args.cluster)
    except RuntimeError as e:  # no srun on this machine
        raise TopovlnError(f"topovln launch {args.cluster}: {e}") from None
    ex.update_parameters(**params)
    return ex


def _key_value(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise TopovlnError(f"--slurm {text!r}: expected KEY=VALUE, e.g. --slurm constraint=a100")
    return key, value


def add(parser: argparse.ArgumentParser) -> None:
    """Arguments of `topovln launch`."""
    parser.add_argument("cluster", choices=("slurm", "local"), help="where the job runs")
    parser.add_argument("recipe", help="recipe file")
    parser.add_argument(
        "overrides", nargs="*", metavar="key=value", help="override recipe keys, e.g. seed=3"
    )
    parser.add_argument("--folder", default="launch", help="submitit's job folder (logs, pickles)")
    parser.add_argument("--nodes", type=int, default=1, help="machines")
    parser.add_argument("--gpus-per-node", type=int, default=0, help="GPUs per machine")
    parser.add_argument(
        "--tasks-per-node", type=int, default=0, help="processes per machine (0: one per GPU, or 1)"
    )
    parser.add_argument("--cpus-per-task", type=int, default=4, help="CPU cores per process")
    parser.add_argument("--mem-gb", type=int, default=0, help="memory per machine (0: default)")
    parser.add_argument("--time", type=int, default=60, help="time limit, minutes")
    parser.add_argument("--partition", default=None, help="Slurm partition")
    parser.add_argument("--account", default=None, help="Slurm account")
    parser.add_argument("--qos", default=None, help="Slurm QOS")
    parser.add_argument(
        "--signal-delay-s", type=int, default=120, help="Slurm's warning before the time limit"
    )
    parser.add_argument(
        "--slurm", action="append", default=[], metavar="KEY=VALUE", help="more sbatch options"
    )
    parser.add_argument("--wait", action="store_true", help="wait for the job and print its result")
    parser.set_defaults(handler=_launch)


def _launch(args: argparse.Namespace) -> None:
    from topovln.recipes import get_job, load_recipe

    recipe = load_recipe(args.recipe, args.overrides)  # a bad recipe fails here, not there
    ex = executor(args, get_job(recipe.job).distributed)
    job = ex.submit(RecipeTask(args.recipe, args.overrides))
    print(f"submitted job {job.job_id}: logs in {Path(args.folder).resolve()}")
    if args.wait:
        result = job.results()[0]
        print(f"{result['run_dir']}: " + " ".join(f"{k}={v}" for k, v in result.items()))

"""Run directories and metric logging through TorchRL's loggers (CSV, wandb).

A run owns `runs/<name>-<YYYYmmdd-HHMMSS>/`, which receives `recipe.yaml`, `summary.json`,
`csv/scalars/<metric>.csv` (TorchRL CSVLogger: `step,value` lines), `images/`, `videos/` and, with
the wandb backend, `wandb/offline-run-*` (upload later with `wandb sync <that folder>`) or an online
run.

Example:
    >>> with Run.create("demo", tracking=TrackingConfig(backends=["csv"])) as run:
    ...     run.log_scalars({"train/loss": 0.5}, step=1)
    ...     run.summary({"success_rate": 0.4})
"""

from __future__ import annotations

import json
import netrc
import os
import shutil
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar
from urllib.parse import urlparse

import numpy as np
from tqdm import tqdm

from topovln.errors import TopovlnError
from topovln.io import atomic_path, atomic_write_text
from topovln.recipes import Recipe, TrackingConfig, dump_recipe, get_job, recipe_to_dict
from topovln.viz.video import write_mp4

__all__ = ["Run", "progress", "run_recipe", "wandb_mode"]

T = TypeVar("T")


def progress(iterable: Iterable[T], desc: str, total: int | None = None) -> tqdm:
    """A tqdm progress bar over `iterable`, shown only when stderr is a terminal.

    Example:
        >>> for episode in progress(range(100), "collect"):  # doctest: +SKIP
        ...     ...
    """
    return tqdm(iterable, desc=desc, total=total, disable=None, dynamic_ncols=True)


def wandb_mode(mode: str) -> str | None:
    """Resolve a TrackingConfig.mode to wandb's `mode`; None leaves it to WANDB_MODE.

    "auto" is "online" when credentials are configured (WANDB_API_KEY, or a netrc entry for the
    wandb host) and "offline" otherwise, so a fresh machine never stops on a login prompt.
    """
    if mode != "auto":
        return mode
    if os.environ.get("WANDB_MODE"):
        return None
    if os.environ.get("WANDB_API_KEY"):
        return "online"
    host = urlparse(os.environ.get("WANDB_BASE_URL", "https://api.wandb.ai")).hostname
    try:
        entry = netrc.netrc(os.environ.get("NETRC")).authenticators(host)
    except (OSError, netrc.NetrcParseError):
        entry = None
    return "online" if entry else "offline"


class Run:
    """One run: its directory, its loggers and its summary. Use as a context manager.

    Create with `Run.create(...)` (or `Run.from_recipe(recipe)`); `dir` is the run directory.
    """

    def __init__(
        self,
        dir: Path,
        loggers: Mapping[str, Any],
        prefix: str = "",
        owns_loggers: bool = True,
        writes: bool = True,
    ) -> None:
        self.dir = dir
        self.prefix = prefix  # metric and media names of a stage start with it
        self._loggers = dict(loggers)  # backend name -> TorchRL Logger
        self._owns_loggers = owns_loggers
        self._writes = writes  # False: a rank > 0 of a distributed job, which writes nothing
        self._summary: dict[str, Any] = {}

    @classmethod
    def follower(cls, dir: str | os.PathLike[str]) -> Run:
        """The run in `dir` as the ranks > 0 of a distributed job see it: the same directory,
        no loggers, nothing written (rank 0's Run writes the files and the logs)."""
        return cls(Path(dir), {}, writes=False)

    @classmethod
    def create(
        cls,
        name: str,
        runs_dir: str | os.PathLike[str] = "runs",
        tracking: TrackingConfig | None = None,
        config: Mapping[str, Any] | None = None,
    ) -> Run:
        """Make a new `<runs_dir>/<name>-<YYYYmmdd-HHMMSS>[-N]/` and open the loggers in it.

        `config` (plain data) is recorded as the wandb run config.
        """
        tracking = TrackingConfig() if tracking is None else tracking
        run_dir = _new_run_dir(Path(runs_dir), name)
        loggers = {}
        try:
            for backend in tracking.backends:
                loggers[backend] = _open_logger(backend, run_dir, tracking, config)
        except BaseException:
            for logger in loggers.values():
                logger.close()
            raise
        return cls(run_dir, loggers)

    @classmethod
    def from_recipe(cls, recipe: Recipe[Any]) -> Run:
        """A run named after the recipe, with the resolved recipe saved as `recipe.yaml`."""
        run = cls.create(recipe.name, recipe.runs_dir, recipe.tracking, recipe_to_dict(recipe))
        atomic_write_text(run.dir / "recipe.yaml", dump_recipe(recipe))
        return run

    def stage(self, name: str) -> Run:
        """A view of this run for one stage of a pipeline: files go to `<dir>/<name>/`, metric
        names get the prefix `<name>/`, the loggers are shared (closing the view keeps them)."""
        path = self.dir / name
        if self._writes:
            path.mkdir(parents=True, exist_ok=True)
        return Run(path, self._loggers, f"{self.prefix}{name}/", False, self._writes)

    def log_scalars(self, values: Mapping[str, Any], step: int) -> None:
        """Log scalar metrics (numbers, numpy or 0-d torch values) at `step`."""
        metrics = {f"{self.prefix}{k}": float(v) for k, v in values.items()}
        for logger in self._loggers.values():
            logger.log_metrics(metrics, step=step)

    def log_image(self, name: str, image: str | os.PathLike[str] | np.ndarray, step: int) -> Path:
        """Save an image as `images/<name>_<step>.png` and log it; returns the saved path.

        `image` is a file, or an RGB uint8 array [H, W, 3] (or grey [H, W]).
        """
        out = self.dir / "images" / f"{name}_{step:06d}.png"
        if not self._writes:
            return out
        if isinstance(image, np.ndarray):
            _write_png(out, image)
        else:
            with atomic_path(out) as tmp:
                shutil.copyfile(image, tmp)
        self._log_media(name, "Image", out, step)
        return out

    def log_video(self, name: str, frames: np.ndarray, step: int, fps: int = 4) -> Path:
        """Save RGB uint8 frames [T, H, W, 3] as `videos/<name>_<step>.mp4` and log them."""
        frames = _check_rgb(frames, ndim=4, what="video frames [T, H, W, 3]")
        if not self._writes:
            return self.dir / "videos" / f"{name}_{step:06d}.mp4"
        out = write_mp4(self.dir / "videos" / f"{name}_{step:06d}.mp4", frames, fps)
        self._log_media(name, "Video", out, step)
        return out

    def summary(self, values: Mapping[str, Any]) -> None:
        """Add final metrics to `summary.json` (rewritten atomically) and the wandb summary."""
        self._summary.update({k: _plain(v) for k, v in values.items()})
        if not self._writes:
            return
        text = json.dumps(self._summary, indent=2, sort_keys=True)
        atomic_write_text(self.dir / "summary.json", text + "\n")
        if "wandb" in self._loggers:
            self._loggers["wandb"].experiment.summary.update(
                {f"{self.prefix}{k}": v for k, v in self._summary.items()}
            )

    def close(self) -> None:
        """Flush and close every logger (wandb finishes its run); a stage view closes nothing."""
        if self._owns_loggers:
            for logger in self._loggers.values():
                logger.close()
        self._loggers = {}

    def __enter__(self) -> Run:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _log_media(self, name: str, kind: str, path: Path, step: int) -> None:
        # CSVLogger has no image support: for it, the file in the run directory is the record.
        if "wandb" in self._loggers:
            import wandb

            media = getattr(wandb, kind)(str(path))
            self._loggers["wandb"].log_metrics({f"{self.prefix}{name}": media}, step=step)


def run_recipe(recipe: Recipe[Any]) -> tuple[Path, dict[str, Any]]:
    """Run the recipe's job in a new run directory; returns (run directory, summary).

    Seeds torch's global generator with `recipe.seed` first, so module initialisation is
    reproducible; jobs seed their own numpy Generators from `recipe.seed`. The summary file also
    gets the host's `host/*` facts (`topovln.devices.host_info`: torch, threads, CPU kernel set),
    which with the recipe decide the run's float results.

    Under `torchrun --nproc_per_node N` (a job registered with `distributed=True`), every rank
    joins the process group; rank 0 makes the run directory and broadcasts it, and the other
    ranks run the job in it through `Run.follower`, writing nothing.

    Example:
        >>> run_dir, summary = run_recipe(load_recipe("recipes/quickstart.yaml"))  # doctest: +SKIP
    """
    import torch

    from topovln import distributed
    from topovln.devices import host_info

    job = get_job(recipe.job)
    if distributed.world_size() > 1 and not job.distributed:
        raise TopovlnError(
            f"job {job.name!r} runs as one process; start it without torchrun "
            f"(WORLD_SIZE={distributed.world_size()})"
        )
    torch.manual_seed(recipe.seed)
    with distributed.process_group(), _open_run(recipe) as run:
        summary = job.run(recipe, run)
        if not isinstance(summary, Mapping):
            raise TypeError(f"job {job.name!r} returned {summary!r}, not a dict of metrics")
        run.summary({**summary, **{f"host/{k}": v for k, v in host_info().items()}})
        return run.dir, dict(summary)


def _open_run(recipe: Recipe[Any]) -> Run:
    """This rank's Run: rank 0 makes the run directory and broadcasts it to the other ranks,
    which follow it (one process: simply `Run.from_recipe`)."""
    from topovln import distributed

    run = None
    try:
        if distributed.is_main():
            run = Run.from_recipe(recipe)
    finally:  # the other ranks wait for the directory even when rank 0 failed to make it
        run_dir = distributed.broadcast(None if run is None else str(run.dir))
    if run is not None:
        return run
    if run_dir is None:
        raise TopovlnError("rank 0 could not open the run directory (see its error)")
    return Run.follower(run_dir)


def _new_run_dir(runs_dir: Path, name: str) -> Path:
    stem = f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
    runs_dir.mkdir(parents=True, exist_ok=True)
    for n in range(1000):
        path = runs_dir / (stem if n == 0 else f"{stem}-{n}")
        try:
            path.mkdir()  # fails if it exists, so two processes never share a directory
            return path
        except FileExistsError:
            continue
    raise TopovlnError(f"{runs_dir}: 1000 run directories named {stem}* already exist")


def _open_logger(
    backend: str, run_dir: Path, tracking: TrackingConfig, config: Mapping[str, Any] | None
) -> Any:
    if backend == "csv":
        from torchrl.record.loggers import CSVLogger

        return CSVLogger(exp_name="csv", log_dir=str(run_dir))
    from torchrl.record.loggers import WandbLogger
    from wandb.errors import Error as WandbError

    mode = wandb_mode(tracking.mode)
    # The mode goes to wandb.init; WandbLogger(offline=True) would set WANDB_MODE process-wide.
    kwargs = {} if mode is None else {"mode": mode}
    try:
        logger = WandbLogger(
            exp_name=run_dir.name, save_dir=str(run_dir), project=tracking.project, **kwargs
        )
    except WandbError as e:
        raise TopovlnError(
            f"wandb ({mode or os.environ.get('WANDB_MODE')} mode) failed: {e}; "
            "use tracking.mode=offline, or `wandb login`"
        ) from None
    if config:
        logger.log_hparams(dict(config))
    return logger


def _check_rgb(array: np.ndarray, ndim: int, what: str) -> np.ndarray:
    if array.dtype != np.uint8 or array.ndim != ndim or array.shape[-1] != 3:
        raise ValueError(f"expected {what} of uint8, got {array.dtype} {list(array.shape)}")
    return array


def _write_png(path: Path, image: np.ndarray) -> None:
    import cv2

    if image.ndim == 2 and image.dtype == np.uint8:
        bgr = image
    else:
        bgr = cv2.cvtColor(_check_rgb(image, 3, "an image [H, W, 3] or [H, W]"), cv2.COLOR_RGB2BGR)
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), bgr):
            raise OSError(f"could not write {path}")


def _plain(value: Any) -> Any:
    """JSON-ready value: numpy / torch scalars become Python numbers."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if hasattr(value, "item") and getattr(value, "ndim", None) == 0:
        return value.item()
    return value

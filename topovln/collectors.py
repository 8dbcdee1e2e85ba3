"""Where collection runs: this machine's worker processes, or a Ray cluster; one choice shared by
every DAgger job and ``vln_eval`` (the ``collector`` section of their recipes; ``vln_eval`` uses
it when its agents run in the workers, ``inference: workers``).

Both backends are TorchRL's own collectors over the same per-worker env constructors and policy
factories: ``local`` is a ``MultiSyncCollector`` (one spawned process per worker, weights through
shared memory); ``ray`` is ``Collector(backend="ray")`` (TorchRL's ``RayCollector``: one Ray
actor per worker, each a ``Collector``, weights through ``RayWeightSyncScheme``), synchronous,
so a batch stacks the workers' frames in worker order, as the local backend does, and a run
collects the same frames on either backend with the same seeds.

Ray joins the cluster at ``ray_address`` (or ``$RAY_ADDRESS``); with neither it starts a local
one (``ray_num_cpus`` CPUs, no dashboard) that lasts as long as the collector. A Ray worker that
dies (node lost, actor killed) surfaces as :class:`CollectorWorkerLost` from
:func:`next_batch`, so the job can save what it has and stop with one clear line.

Example:
    >>> backend = CollectorBackend(backend="ray", ray_num_cpus=2)
    >>> collector = open_collector(backend, env_makers, policy, policy_factories, 240)
    >>> send_weights(collector, policy)
    >>> batch = next_batch(iter(collector))
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from tensordict import TensorDictBase
from torch import nn
from torchrl.collectors import BaseCollector, Collector, MultiSyncCollector
from torchrl.envs import EnvBase
from torchrl.weight_update import SharedMemWeightSyncScheme

from topovln.errors import TopovlnError

BACKENDS = ("local", "ray")


class CollectorWorkerLost(TopovlnError):
    """A collector worker died during collection (a Ray actor killed or its node lost)."""


@dataclass(frozen=True)
class CollectorBackend:
    """How a job's collector workers run (the number of workers is the job's own ``workers``).

    Example (a recipe):
        collector: {backend: ray, ray_address: "10.0.0.1:6379"}
    """

    backend: Literal["local", "ray"] = "local"
    """ "local": one process per worker on this machine (``MultiSyncCollector``); "ray": one Ray
    actor per worker (TorchRL's ``RayCollector``), on a cluster or a Ray started here."""
    ray_address: str | None = None
    """Address of a running Ray cluster to join (e.g. "10.0.0.1:6379" or "auto"); null reads
    ``$RAY_ADDRESS``, and with neither a Ray instance is started on this machine."""
    ray_num_cpus: int | None = None
    """CPUs of a Ray instance started on this machine (null: all of them); must be null when
    joining a cluster, whose nodes declare their own."""
    worker_cpus: float = 1.0
    """CPUs Ray reserves for each collector worker (its envs render on them)."""
    worker_memory_gb: float = 2.0
    """Memory (GiB) Ray reserves for each collector worker."""

    def __post_init__(self) -> None:
        name = type(self).__name__
        if self.backend not in BACKENDS:
            raise ValueError(f"{name}.backend={self.backend!r}: expected one of {BACKENDS}")
        if self.ray_num_cpus is not None and self.ray_num_cpus < 1:
            raise ValueError(f"{name}.ray_num_cpus={self.ray_num_cpus!r}: must be >= 1 or null")
        if not self.worker_cpus > 0 or not self.worker_memory_gb > 0:
            raise ValueError(
                f"{name}: worker_cpus={self.worker_cpus!r} and worker_memory_gb="
                f"{self.worker_memory_gb!r} must be > 0"
            )

    def address(self) -> str | None:
        """The cluster to join: ``ray_address``, else ``$RAY_ADDRESS``, else None (start one)."""
        return self.ray_address or os.environ.get("RAY_ADDRESS") or None

    def ray_init_config(self) -> dict[str, Any]:
        """``ray.init`` arguments: join :meth:`address`, or start a local instance."""
        address = self.address()
        if address is not None and self.ray_num_cpus is not None:
            raise ValueError(
                f"CollectorBackend.ray_num_cpus={self.ray_num_cpus}: only for a Ray started "
                f"here, not when joining the cluster at {address!r}"
            )
        return {
            "address": address,
            "num_cpus": self.ray_num_cpus if address is None else None,
            "include_dashboard": False,
            "ignore_reinit_error": True,
        }


def check_workers(config: Any) -> None:
    """A ``ValueError`` when ``config`` (with ``workers`` and ``collector`` fields) asks Ray
    for in-process collection (``workers=0``)."""
    if config.collector.backend == "ray" and config.workers < 1:
        raise ValueError(
            f"{type(config).__name__}.workers={config.workers}: 0 collects in this process; "
            "collector.backend='ray' needs workers >= 1 (one Ray actor each)"
        )


def open_collector(
    backend: CollectorBackend,
    env_makers: Sequence[Callable[[], EnvBase]],
    policy: nn.Module | None,
    policy_factories: Sequence[Callable[[], nn.Module]],
    frames_per_batch: int,
    in_process: bool = False,
    next_obs: bool = False,
) -> BaseCollector:
    """A synchronous collector with one worker per env maker (worker ``w`` builds its env with
    ``env_makers[w]`` and its policy with ``policy_factories[w]``), or with ``in_process`` a
    ``Collector`` in this process running ``policy`` itself in ``env_makers[0]()``.
    :func:`send_weights` sends ``policy``'s parameters and buffers to the workers (None: the
    workers' policies are final, as in evaluation). Batches are [workers, *env batch, T] (in
    process: [*env batch, T]); the ``("next", obs)`` copies are dropped unless ``next_obs``
    (``compact_obs``: training reads the root observations only; evaluation needs the last
    observation of each episode)."""
    if len(env_makers) != len(policy_factories) or not env_makers:
        raise ValueError(
            f"open_collector: {len(env_makers)} env makers and {len(policy_factories)} "
            "policy factories: expected one of each per worker, at least one"
        )
    # The envs carry what the policies need (primers), so no transform is added for them.
    common = dict(compact_obs=not next_obs, auto_register_policy_transforms=False)
    if in_process:
        if backend.backend != "local" or policy is None:
            raise ValueError(
                "open_collector: in-process collection needs the local backend and a policy"
            )
        return Collector(
            env_makers[0](), policy, frames_per_batch=frames_per_batch, total_frames=-1, **common
        )
    if backend.backend == "local":
        # Workers build their policies as the Ray ones do (no central policy shipped), so both
        # backends call each worker's policy, and draw its DAgger choices, in the same order.
        return MultiSyncCollector(
            list(env_makers),
            policy_factory=list(policy_factories),
            weight_sync_schemes={"policy": SharedMemWeightSyncScheme()},
            cat_results="stack",
            frames_per_batch=frames_per_batch,
            total_frames=-1,
            **common,
        )
    with warnings.catch_warnings():
        # RayCollector warns that without a central policy its weight updates are no-ops;
        # ours are explicit (update_policy_weights_(policy)).
        warnings.filterwarnings("ignore", message="The policy is not an nn.Module")
        return _ray_collector(backend, env_makers, policy_factories, frames_per_batch, common)


def _ray_collector(
    backend: CollectorBackend,
    env_makers: Sequence[Callable[[], EnvBase]],
    policy_factories: Sequence[Callable[[], nn.Module]],
    frames_per_batch: int,
    common: dict[str, Any],
) -> BaseCollector:
    """TorchRL's RayCollector, synchronous, one actor per env maker, returned once every actor
    has built its envs and policy."""
    collector = Collector(
        list(env_makers),
        backend="ray",
        sync=True,
        policy_factory=list(policy_factories),
        frames_per_batch=frames_per_batch,
        # RayCollector's loop runs while collected < total_frames: -1 (endless elsewhere) would
        # stop it before its first batch (TorchRL 0.14.1).
        total_frames=math.inf,
        backend_options={
            "collector_class": Collector,
            # One dict per worker: RayCollector writes each worker's policy factory into its
            # kwargs, so one shared dict would hand every worker the last factory (and its
            # DAgger seed) (TorchRL 0.14.1).
            "collector_kwargs": [dict(common) for _ in env_makers],
            "ray_init_config": backend.ray_init_config(),
            "remote_configs": {
                "num_cpus": backend.worker_cpus,
                "memory": int(backend.worker_memory_gb * 1024**3),
            },
        },
    )
    # An actor answers only after its constructor: waiting here keeps slow start-ups (a busy
    # node) out of the first weight push, whose gloo rendezvous TorchRL gives 60 s (0.14.1).
    collector.get_distant_attr("frames_per_batch")
    return collector


def send_weights(collector: BaseCollector, policy: nn.Module) -> None:
    """Ship ``policy``'s parameters and buffers (DAgger's beta, switches) to ``collector``'s
    workers; an in-process ``Collector`` runs ``policy`` itself and needs nothing."""
    if type(collector) is not Collector:
        collector.update_policy_weights_(policy)


def next_batch(batches: Iterator[TensorDictBase]) -> TensorDictBase:
    """The next collector batch; a dead Ray worker is a :class:`CollectorWorkerLost`."""
    try:
        return next(batches)
    except _worker_errors() as e:  # evaluated only when something was raised
        first = (str(e).strip().splitlines() or [""])[0]
        raise CollectorWorkerLost(
            f"a collector worker died during collection ({type(e).__name__}: {first})"
        ) from e


def _worker_errors() -> tuple[type[BaseException], ...]:
    """Ray's dead-actor errors (``ActorDiedError``, ...) when Ray is installed."""
    try:
        from ray.exceptions import RayActorError
    except ImportError:
        return ()
    return (RayActorError,)

"""Run whole plan-following episodes with a policy and read their metrics from the rollout.

Works on a batched env (``SerialEnv`` / ``ParallelEnv`` of ``PlanFollowEnv``, batch [B]): every
env runs until it has finished ``episodes`` episodes, then stops stepping while the others finish
(TorchRL's partial steps, ``topovln.envs.rollout.step_active``), so each env's episodes are its
first ``episodes`` ones, the same whatever the other envs do. A seeded env therefore gives the
same tasks to every policy.

Example:
    >>> env = SerialEnv(2, [partial(PlanFollowEnv, scene_seed=s, config=cfg) for s in (0, 1)])
    >>> env.set_seed(0)
    >>> results = run_episodes(env, build_controller_policy(ccfg, c_high.eval()), episodes=5)
    >>> sum(r.metrics["success"] for r in results) / len(results)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase

from topovln import keys
from topovln.envs.plan_follow import METRICS, TASK_ID, TASK_KIND, TASK_PLAN_POSITIONS, TASK_SCENE
from topovln.envs.rollout import act_on, env_inputs, step_active, transient_keys

FRESH_OBSERVATIONS = (keys.PLAN_PANO, keys.OBS_RGB, keys.OBS_DEPTH)


@dataclass
class Trace:
    """Per-step record of an episode (for pictures): the agent and what the controller chose."""

    positions: list[np.ndarray] = field(default_factory=list)  # [2] before each step, then final
    sectors: list[int] = field(default_factory=list)  # argmax of the biased phi (-1 when done)
    subgoals: list[int] = field(default_factory=list)  # k after localisation
    rgb: list[np.ndarray] = field(default_factory=list)  # uint8 [H, W, 3] observations
    depth: list[np.ndarray] = field(default_factory=list)  # float32 [H, W, 1] metres


@dataclass
class EpisodeResult:
    """One finished episode: which task, its metrics and (when recorded) its trace."""

    env: int  # index in the batched env
    scene: int
    kind: int
    task_id: int
    plan_length: int
    plan_positions: np.ndarray  # [L, 2]
    metrics: dict[str, float]
    stopped: bool  # ended by STOP (else truncated at the step limit)
    trace: Trace | None = None


def run_episodes(
    env: EnvBase,
    policy: TensorDictModuleBase,
    episodes: int,
    record: int = 0,
    device: torch.device | None = None,
) -> list[EpisodeResult]:
    """The first ``episodes`` episodes of each env of ``env`` (batch [B]) under ``policy``.

    ``record``: the first this many episodes of each env keep a :class:`Trace`. Results are
    ordered by env, then episode. With ``device``, the policy (already there) reads each step's
    tensordict on it and its outputs return to the env's device.
    """
    if len(env.batch_size) != 1:
        raise ValueError(
            f"run_episodes: expected a batched env with batch_size [B], got {list(env.batch_size)}"
        )
    if episodes < 1:
        raise ValueError(f"run_episodes: episodes={episodes} must be >= 1")
    n_envs = env.batch_size[0]
    done_count = [0] * n_envs
    results: list[list[EpisodeResult]] = [[] for _ in range(n_envs)]
    traces = [Trace() if record > 0 else None for _ in range(n_envs)]
    # Read from the root before the step only: the env writes them afresh, and every copy the
    # batched env makes of a step's input (its partial steps clone the idle envs' rows) would
    # carry the plan's panoramas.
    dropped = [*transient_keys(policy, env_inputs(env)), *FRESH_OBSERVATIONS]
    td = env.reset()
    with torch.no_grad():
        while min(done_count) < episodes:
            td = act_on(policy, td, device)
            for b, trace in enumerate(traces):
                if trace is not None:
                    _record_step(trace, td[b])
            active = torch.tensor([c < episodes for c in done_count])
            td, next_td = step_active(env, td.exclude(*dropped), active)
            done = td["next", keys.DONE].reshape(n_envs) & active
            for b in done.nonzero().flatten().tolist():
                if done_count[b] < episodes:
                    results[b].append(_result(b, td[b], traces[b]))
                done_count[b] += 1
                if traces[b] is not None:
                    traces[b] = Trace() if done_count[b] < record else None
            td = next_td
    return [r for per_env in results for r in per_env]


def _record_step(trace: Trace, td: TensorDictBase) -> None:
    trace.positions.append(td[keys.STATE_POSITION].double().numpy().copy())
    finished = td[keys.PLAN_K].item() >= td[keys.PLAN_LENGTH].item()
    trace.sectors.append(-1 if finished else int(td[keys.CTRL_PHI_BIASED].argmax()))
    trace.subgoals.append(int(td[keys.PLAN_K].item()))
    trace.rgb.append(td[keys.OBS_RGB].numpy().copy())
    trace.depth.append(td[keys.OBS_DEPTH].numpy().copy())


def _result(b: int, td: TensorDictBase, trace: Trace | None) -> EpisodeResult:
    length = int(td[keys.PLAN_LENGTH].item())
    if trace is not None:
        trace.positions.append(td[("next", *keys.STATE_POSITION)].double().numpy().copy())
    return EpisodeResult(
        env=b,
        scene=int(td[TASK_SCENE].item()),
        kind=int(td[TASK_KIND].item()),
        task_id=int(td[TASK_ID].item()),
        plan_length=length,
        plan_positions=td[TASK_PLAN_POSITIONS][:length].double().numpy().copy(),
        metrics={name: float(td["next", "metrics", name]) for name in METRICS},
        stopped=bool(td["next", keys.TERMINATED]),
        trace=trace,
    )

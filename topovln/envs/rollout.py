"""Run whole episodes of a batched VLN env with a policy and keep their dense trajectories.

``rollout_episodes(env, policy, shares)``: env ``b`` of a ``ParallelEnv`` / ``SerialEnv`` (batch
[B], possibly a ``TransformedEnv`` that carries a recurrent agent's state) runs its first
``shares[b]`` episodes through TorchRL's ``step_and_maybe_reset``; an env that has run its share
stops there (:func:`step_active`: it neither steps nor renders while the others finish). With
``VLNEnv``'s eval sampling, shares from ``episodes_of_worker`` run every episode of the split
exactly once.

``collect_episodes(batches, shares)`` cuts the same runs out of a TorchRL collector's batches
([workers, T] frames with their ``"next"`` observations, each worker running its own policy, as
Ray actors do): worker ``w`` contributes its first ``shares[w]`` episodes.

Example:
    >>> runs = rollout_episodes(env, policy, [episodes_of_worker(n, w, 2) for w in (0, 1)])
    >>> sum(r.success for r in runs) / len(runs)   # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase, ParallelEnv, SerialEnv

from topovln import keys


@dataclass
class EpisodeRun:
    """One finished episode: the dense trajectory and how it ended."""

    episode_id: int
    positions: np.ndarray  # [T + 1, 2] world x, y: the start, then after each action
    headings: np.ndarray  # [T + 1] world yaw
    stopped: bool  # ended by STOP (else truncated at the step limit)
    plan: list[int]  # the plan's node ids (empty for agents without a plan)
    collisions: int
    success: bool  # the env's reward: stopped within the goal radius
    rgb: list[np.ndarray] | None = None  # observation panoramas at positions[t], when recorded


def rollout_episodes(
    env: EnvBase,
    policy: TensorDictModuleBase,
    shares: Sequence[int],
    record: int = 0,
    device: torch.device | None = None,
) -> list[EpisodeRun]:
    """Each env ``b`` of ``env`` (batch [B]) runs its first ``shares[b]`` episodes under
    ``policy`` (an env that has its share stops stepping: :func:`step_active`); the first
    ``record`` episodes of each env keep their panoramas. With ``device``, the policy (already
    there) reads each step's tensordict on it and its actions return to the env's device."""
    n_envs = env.batch_size[0]
    if len(shares) != n_envs:
        raise ValueError(f"rollout_episodes: {len(shares)} shares for {n_envs} envs")
    runs: list[EpisodeRun] = []
    count = [0] * n_envs
    live: list[dict[str, Any]] = [{} for _ in range(n_envs)]
    transient = transient_keys(policy, env_inputs(env))
    td = env.reset()
    for b in range(n_envs):
        live[b] = _start_run(td[b], record > 0)
    with torch.no_grad():
        while any(c < s for c, s in zip(count, shares, strict=True)):
            td = act_on(policy, td, device).exclude(*transient)
            active = torch.tensor([c < s for c, s in zip(count, shares, strict=True)])
            td, next_td = step_active(env, td, active)
            done = td["next", keys.DONE].reshape(n_envs)
            for b in range(n_envs):
                if count[b] >= shares[b]:
                    continue
                step = td[b]
                run = live[b]
                _append(run, step["next"])
                if done[b]:
                    runs.append(_finish(run, step))
                    count[b] += 1
                    live[b] = _start_run(next_td[b], count[b] < record)
            td = next_td
    return runs


def step_active(
    env: EnvBase, td: TensorDictBase, active: torch.Tensor
) -> tuple[TensorDictBase, TensorDictBase]:
    """``env.step_and_maybe_reset(td)`` stepping only the envs marked in ``active`` (bool [B]),
    through TorchRL's partial steps (``td["_step"]``): the others, which have run the episodes
    they were asked for, neither step nor render, and their ``"next"`` repeats their current
    observation (not done, so they are not reset either). Each env's episodes stay what they
    are whatever the others do: an env's tasks come from its own seeded draws."""
    if not bool(active.all()):
        td.set("_step", active.reshape(env.batch_size))
    return env.step_and_maybe_reset(td)


def collect_episodes(
    batches: Iterable[TensorDictBase], shares: Sequence[int], record: int = 0
) -> list[EpisodeRun]:
    """Worker ``w``'s first ``shares[w]`` episodes out of collector ``batches`` ([workers, T]
    or [workers, 1, T] for workers that batch their env, a worker's frames in time order,
    batches continuing one another, ``("next", obs)`` kept);
    the first ``record`` episodes of each worker keep their panoramas. Stops reading once every
    worker has its share (frames past it are dropped, as :func:`rollout_episodes` drops the
    extra episodes)."""
    n = len(shares)
    runs: list[EpisodeRun] = []
    count = [0] * n
    live: list[dict[str, Any] | None] = [None] * n
    for batch in batches:
        if batch.batch_size[0] != n or batch.batch_size[1:-1].numel() != 1:
            raise ValueError(
                f"collect_episodes: batch of shape {list(batch.batch_size)}, expected "
                f"[{n} workers, T] or [{n} workers, 1, T]"
            )
        batch = batch.reshape(n, batch.shape[-1])
        for w in range(n):
            for step in batch[w].unbind(0):
                if count[w] >= shares[w]:
                    break
                if live[w] is None:  # this frame's root is a fresh episode's first observation
                    live[w] = _start_run(step, count[w] < record)
                _append(live[w], step["next"])
                if step["next", keys.DONE].item():
                    runs.append(_finish(live[w], step))
                    count[w] += 1
                    live[w] = None
        if all(c >= s for c, s in zip(count, shares, strict=True)):
            return runs
    raise ValueError(f"collect_episodes: the batches ended with {count} of {list(shares)} episodes")


def act_on(policy: TensorDictModuleBase, td, device: torch.device | None):
    """``policy(td)`` run on ``device`` (already the policy's), its outputs back on ``td``'s
    device; on the CPU (or None) nothing moves."""
    if device is None or device.type == "cpu":
        return policy(td)
    return policy(td.to(device)).to(td.device or torch.device("cpu"))


def env_inputs(env: EnvBase) -> frozenset:
    """The keys ``env`` reads at a step: its actions and its carried state."""
    return frozenset(env.full_action_spec.keys(True, True)) | frozenset(
        env.full_state_spec.keys(True, True)
    )


def transient_keys(policy: TensorDictModuleBase, inputs: frozenset) -> list:
    """The policy's outputs that are not env ``inputs`` (:func:`env_inputs`): recomputed every
    step (the plan panoramas, C_high's logits), so they are dropped before the env step rather
    than copied to the workers and back (measured: 40% more steps/s, ``topovln bench vln``)."""
    return [k for k in policy.out_keys if k not in inputs]


class WithoutTransients(TensorDictModuleBase):
    """``policy`` whose transient outputs (:func:`transient_keys`) are deleted once it has
    acted: what a collector worker runs, so its frames carry only what the env and the runs
    read."""

    def __init__(self, policy: TensorDictModuleBase, inputs: frozenset):
        super().__init__()
        self.policy = policy
        self.transient = transient_keys(policy, inputs)
        self.in_keys = list(policy.in_keys)
        self.out_keys = [k for k in policy.out_keys if k not in self.transient]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        return self.policy(td).exclude(*self.transient, inplace=True)


def _start_run(td, with_rgb: bool) -> dict[str, Any]:
    run: dict[str, Any] = {"positions": [], "headings": [], "rgb": [] if with_rgb else None}
    _append(run, td)
    run["episode_id"] = int(td[keys.EPISODE_ID])
    return run


def _append(run: dict[str, Any], td) -> None:
    run["positions"].append(td[keys.STATE_POSITION].double().numpy().copy())
    run["headings"].append(float(td[keys.STATE_HEADING]))
    if run["rgb"] is not None:
        run["rgb"].append(td[keys.OBS_RGB].numpy().copy())


def _finish(run: dict[str, Any], step) -> EpisodeRun:
    nxt = step["next"]
    return EpisodeRun(
        episode_id=run["episode_id"],
        positions=np.stack(run["positions"]),
        headings=np.asarray(run["headings"]),
        stopped=bool(nxt[keys.TERMINATED]),
        plan=step[keys.PLAN_NODES][: int(step[keys.PLAN_LENGTH])].tolist(),
        collisions=int(nxt[keys.metric("collisions")]),
        success=bool(nxt[keys.REWARD].item() > 0),
        rgb=run["rgb"],
    )


def call_workers(env: SerialEnv | ParallelEnv, method: str) -> list[Any]:
    """Call a method of every VLNEnv worker (ParallelEnv dispatches to its processes)."""
    if env.is_closed:
        env.start()
    if isinstance(env, ParallelEnv):
        return list(getattr(env, method)())
    return [getattr(e, method)() for e in env._envs]

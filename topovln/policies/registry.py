"""Planners, controllers and end-to-end policies by name: what a recipe's ``planner:`` /
``controller:`` / ``policy:`` sections pick.

A planner builder turns a ``PlannerSpec`` into a ``BuiltPlanner``: a tensordict module that
writes ``("plan", "nodes")`` / ``("plan", "length")`` from keys the ``VLNEnv`` provides (the
learned planners read the map and the instruction, the ``shortest_path`` oracle the privileged
ground-truth node path). A controller builder turns a ``ControllerSpec`` into a
``BuiltController``: a module reading the observation and the plan and writing ``"action"``.
A policy builder turns a ``PolicySpec`` into a ``BuiltPolicy``: a whole agent without a map (the
end-to-end agents), with the ``TensorDictPrimer`` that makes the env carry its recurrent state.
Oracles (components that read privileged keys) are marked, and every table marks their rows as
diagnostics. A new component is one registered function:

Example:
    >>> @register_planner("stay")
    ... def stay(spec: PlannerSpec, context: AgentContext) -> BuiltPlanner:
    ...     return BuiltPlanner(TensorDictModule(StayAtStart(), [PLAN_START], [PLAN_NODES,
    ...                         PLAN_LENGTH]), label="Stay")
    >>> built = build_planner_component(PlannerSpec(name="stay"), context)
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Generic, TypeVar

import torch
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torch import nn
from torchrl.envs.transforms import Transform

from topovln import keys
from topovln.envs.vln import ACTION_EXPERT
from topovln.language.vocab import Vocab
from topovln.modules.controller import check_low_level, check_rotation_ensemble
from topovln.modules.controller.checkpoint import load_controller
from topovln.modules.e2e import E2E_VARIANTS, load_e2e
from topovln.modules.features import FeatureConfig
from topovln.modules.planner import VARIANTS, PlannerModule
from topovln.modules.planner.checkpoint import load_planner
from topovln.policies.controller import build_controller_policy
from topovln.policies.e2e import build_e2e_policy, e2e_state_primer


@dataclass(frozen=True)
class PlannerSpec:
    """A recipe's choice of planner."""

    name: str = "cmtp"
    """Registered planner: cmtp, cmtp_bce, cmtp_r, cmtp_ns, gnn (learned, from ``checkpoint``)
    or shortest_path (oracle: the episode's ground-truth node path)."""
    checkpoint: str | None = None
    """Planner checkpoint (``planner_train``'s export) for the learned planners."""
    label: str | None = None
    """Row label in tables; null takes the registered planner's."""
    connect_hops: bool = False
    """Learned cmtp variants: join each hop of a plan between nodes no map edge joins by the
    fewest-hop path over the edges, so every subgoal is one edge from the last
    (``PlannerConfig.connect_hops``); the default label gains " (connected)"."""
    goal_decoding: bool = False
    """Learned cmtp variants trained with a goal loss: plan the fewest-hop path to the node the
    goal head scores highest (``PlannerConfig.goal_decoding``); the default label gains
    " (goal decoding)"."""
    goal_candidates: int = 1
    """With ``goal_decoding``: rerank the goal head's this many best nodes by both of CMTP's
    heads (``PlannerConfig.goal_candidates``; 1, the goal head alone); the default label gains
    " (k goal candidates)"."""
    goal_replan: bool = False
    """With ``goal_decoding``: re-score the goal after every hop, one edge at a time
    (``PlannerConfig.goal_replan``); the default label gains " (replanned)"."""


@dataclass(frozen=True)
class ControllerSpec:
    """A recipe's choice of controller."""

    name: str = "learned"
    """Registered controller: learned (C_high from ``checkpoint``, Algorithm 1) or expert
    (oracle: the plan expert follows the plan)."""
    checkpoint: str | None = None
    """Controller file of a DAgger run (``<run>/controller.pt``) for the learned controller."""
    sigma2: float | None = 3.0
    """Stubbornness bias variance; null is unbiased (learned controller)."""
    low_level: str | None = None
    """C_low of the learned controller ("facing", the paper's, "clearance",
    "clearance_memory" or "clearance_memory_moved"; `LOW_LEVEL_CONTROLLERS`); null keeps the
    checkpoint's. The VLN env's camera rig and body radius are the sim's defaults, which are
    ControllerConfig's."""
    rotation_ensemble: int | None = None
    """Average the learned C_high over this many evenly spaced whole-sector rotations of its
    inputs (a divisor of 24; 1 = off, the paper's; `RotationEnsemble`); null keeps the
    checkpoint's."""
    mirror_ensemble: bool | None = None
    """Also average it over the mirror images of those inputs (`RotationEnsemble`, 2 x the
    passes); null keeps the checkpoint's."""
    label: str | None = None
    """Row label in tables; null takes the registered controller's."""

    def __post_init__(self) -> None:
        if self.sigma2 is not None and not self.sigma2 > 0:
            raise ValueError(f"ControllerSpec.sigma2={self.sigma2!r}: must be > 0 or null")
        check_low_level("ControllerSpec.low_level", self.low_level, allow_none=True)
        check_rotation_ensemble(
            "ControllerSpec.rotation_ensemble", self.rotation_ensemble, allow_none=True
        )


@dataclass(frozen=True)
class PolicySpec:
    """A recipe's choice of end-to-end policy (an agent that uses no map)."""

    name: str = "seq2seq"
    """Registered policy: seq2seq or cma (VLN-CE's agents, from ``checkpoint``)."""
    checkpoint: str | None = None
    """Agent file of an ``e2e_dagger`` run (``<run>/agent.pt``)."""
    label: str | None = None
    """Row label in tables; null takes the registered policy's."""


@dataclass(frozen=True)
class AgentContext:
    """What the components are built for: the env's map kind and plan axis, the dataset's
    vocabulary."""

    map_kind: str
    max_plan_nodes: int
    vocab: Vocab
    """The dataset's: planners read its token ids by word (``load_planner``), end-to-end
    policies must have been trained with it."""


@dataclass
class BuiltPlanner:
    """A planner stage and what it needs from the env."""

    module: TensorDictModuleBase
    label: str
    oracle: bool = False
    feature_config: FeatureConfig | None = None
    """Extractor of the node features the planner reads (None: it reads none)."""
    feature_digest: str | None = None
    max_instr_len: int | None = None
    """Longest instruction the planner was built for (None: any)."""
    edge_frame: str | None = None
    """Frame of the edge categories the planner reads (``PlannerConfig.edge_frame``; None: it
    reads none)."""


@dataclass
class BuiltController:
    """A controller stage and what it needs from the env."""

    module: TensorDictModuleBase
    label: str
    oracle: bool = False
    pano_size: tuple[int, int] | None = None
    """(H, W) of the observation panoramas it reads (None: any)."""
    depth_scale: float | None = None
    """Depth normalisation of the plan panoramas it reads (None: any)."""


@dataclass
class BuiltPolicy:
    """An end-to-end policy and what it needs from the env."""

    module: TensorDictModuleBase
    label: str
    oracle: bool = False
    pano_size: tuple[int, int] | None = None
    """(H, W) of the observation panoramas it reads (None: any)."""
    state: Transform | None = None
    """The env transform that declares, resets and carries its recurrent state (None: none)."""


SpecT = TypeVar("SpecT")
BuiltT = TypeVar("BuiltT")


class Registry(Generic[SpecT, BuiltT]):
    """Builders by name; ``register(name)`` decorates a ``(spec, context) -> built`` function."""

    def __init__(self, kind: str):
        self.kind = kind
        self.builders: dict[str, Callable[[SpecT, AgentContext], BuiltT]] = {}

    def register(self, name: str) -> Callable:
        def decorate(fn: Callable[[SpecT, AgentContext], BuiltT]) -> Callable:
            if name in self.builders:
                raise ValueError(f"{self.kind} {name!r} is registered twice")
            self.builders[name] = fn
            return fn

        return decorate

    def build(self, spec: SpecT, context: AgentContext) -> BuiltT:
        name = spec.name  # type: ignore[attr-defined]
        if name not in self.builders:
            close = difflib.get_close_matches(name, list(self.builders), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(
                f"unknown {self.kind} {name!r}: registered are {sorted(self.builders)}{hint}"
            )
        built = self.builders[name](spec, context)
        label = spec.label  # type: ignore[attr-defined]
        return replace(built, label=label) if label else built


PLANNERS: Registry[PlannerSpec, BuiltPlanner] = Registry("planner")
CONTROLLERS: Registry[ControllerSpec, BuiltController] = Registry("controller")
POLICIES: Registry[PolicySpec, BuiltPolicy] = Registry("policy")


def register_planner(name: str) -> Callable:
    """Register a planner builder under ``name`` (the recipe's ``planner.name``)."""
    return PLANNERS.register(name)


def register_controller(name: str) -> Callable:
    """Register a controller builder under ``name`` (the recipe's ``controller.name``)."""
    return CONTROLLERS.register(name)


def register_policy(name: str) -> Callable:
    """Register an end-to-end policy builder under ``name`` (the recipe's ``policy.name``)."""
    return POLICIES.register(name)


def build_planner_component(spec: PlannerSpec, context: AgentContext) -> BuiltPlanner:
    return PLANNERS.build(spec, context)


def build_controller_component(spec: ControllerSpec, context: AgentContext) -> BuiltController:
    return CONTROLLERS.build(spec, context)


def build_policy_component(spec: PolicySpec, context: AgentContext) -> BuiltPolicy:
    return POLICIES.build(spec, context)


# --- the built-in planners -----------------------------------------------------------------

PLANNER_LABELS = {
    "cmtp": "CMTP",
    "cmtp_bce": "CMTP-BCE",
    "cmtp_r": "CMTP-R",
    "cmtp_ns": "CMTP-NS",
    "gnn": "GNN",
}


def check_vocabulary(where: str, size: int, digest: str | None, vocab: Vocab) -> None:
    """A model trained with another vocabulary than the dataset's is an error naming both."""
    if size != len(vocab) or (digest and digest != vocab.digest):
        raise ValueError(
            f"{where} was trained with another vocabulary ({size} words"
            f"{', digest ' + digest if digest else ''}) than the dataset's ({len(vocab)} "
            f"words, digest {vocab.digest})"
        )


def _checkpoint_planner(spec: PlannerSpec, context: AgentContext) -> BuiltPlanner:
    if not spec.checkpoint:
        raise ValueError(f"planner {spec.name!r} needs a checkpoint (planner.checkpoint)")
    decoding = {"max_steps": context.max_plan_nodes - 1}
    suffixes = {
        "connect_hops": " (connected)",
        "goal_decoding": " (goal decoding)",
        "goal_replan": " (replanned)",
    }
    label = PLANNER_LABELS[spec.name]
    for name, suffix in suffixes.items():  # as trained unless the spec asks
        if getattr(spec, name):
            decoding[name] = True
            label += suffix
    if spec.goal_candidates != 1:
        decoding["goal_candidates"] = spec.goal_candidates
        label += f" ({spec.goal_candidates} goal candidates)"
    model, pcfg, fcfg, meta = load_planner(spec.checkpoint, decoding, context.vocab)
    where = f"planner checkpoint {spec.checkpoint}"
    if pcfg.variant != spec.name:
        raise ValueError(
            f"{where} holds a {pcfg.variant!r} planner, not {spec.name!r}: set planner.name to "
            f"{pcfg.variant!r} or give a {spec.name} checkpoint"
        )
    trained = meta["map_kind"]
    if trained not in ("both", context.map_kind):
        raise ValueError(
            f"{where} was trained on {trained!r} maps, not on {context.map_kind!r} maps"
        )
    return BuiltPlanner(
        PlannerModule(model, pcfg),
        label,
        feature_config=fcfg,
        feature_digest=meta["feature_digest"],
        max_instr_len=pcfg.max_instr_len,
        edge_frame=pcfg.edge_frame,
    )


for _variant in VARIANTS:
    register_planner(_variant)(_checkpoint_planner)


class GroundTruthPlan(nn.Module):
    """``forward(gt_nodes [..., K]) -> (nodes [..., K], length [...])``: the episode's
    ground-truth node path as the plan (privileged: an oracle)."""

    def forward(self, gt_nodes: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return gt_nodes, (gt_nodes >= 0).sum(-1)


@register_planner("shortest_path")
def _shortest_path(spec: PlannerSpec, context: AgentContext) -> BuiltPlanner:
    for name in ("connect_hops", "goal_decoding", "goal_replan"):
        if getattr(spec, name):
            raise ValueError(f"planner 'shortest_path': {name} applies to learned cmtp planners")
    if spec.goal_candidates != 1:
        raise ValueError(
            "planner 'shortest_path': goal_candidates applies to learned cmtp planners"
        )
    module = TensorDictModule(
        GroundTruthPlan(),
        in_keys=[keys.TASK_GT_NODES],
        out_keys=[keys.PLAN_NODES, keys.PLAN_LENGTH],
    )
    return BuiltPlanner(module, "Shortest path", oracle=True)


# --- the built-in controllers --------------------------------------------------------------


@register_controller("learned")
def _learned(spec: ControllerSpec, context: AgentContext) -> BuiltController:
    if not spec.checkpoint:
        raise ValueError("controller 'learned' needs a checkpoint (controller.checkpoint)")
    config, c_high = load_controller(spec.checkpoint)
    config = replace(
        config,
        sigma2=spec.sigma2,
        low_level=spec.low_level or config.low_level,
        rotation_ensemble=spec.rotation_ensemble or config.rotation_ensemble,
        mirror_ensemble=(
            config.mirror_ensemble if spec.mirror_ensemble is None else spec.mirror_ensemble
        ),
    )
    settings = ["unbiased" if spec.sigma2 is None else f"sigma2={spec.sigma2:g}"]
    if config.low_level != "facing":
        settings.append(f"{config.low_level} C_low")
    if config.rotation_ensemble > 1:
        settings.append(f"{config.rotation_ensemble} rotations")
    if config.mirror_ensemble:
        settings.append("mirrored")
    return BuiltController(
        build_controller_policy(config, c_high),
        f"Learned ({', '.join(settings)})",
        pano_size=(config.pano_height, config.pano_width),
        depth_scale=config.depth_scale,
    )


class ExpertActions(nn.Module):
    """``forward(length [..., 1]) -> action [...]``: ``ACTION_EXPERT`` everywhere, which
    ``VLNEnv`` executes as the plan expert's action."""

    def forward(self, length: torch.Tensor) -> torch.Tensor:
        return torch.full(length.shape[:-1], ACTION_EXPERT, dtype=torch.int64)


@register_controller("expert")
def _expert(spec: ControllerSpec, context: AgentContext) -> BuiltController:
    module = TensorDictModule(ExpertActions(), in_keys=[keys.PLAN_LENGTH], out_keys=[keys.ACTION])
    return BuiltController(module, "Expert", oracle=True)


# --- the built-in end-to-end policies ------------------------------------------------------

POLICY_LABELS = {"seq2seq": "Seq2Seq", "cma": "CMA"}


def _checkpoint_e2e(spec: PolicySpec, context: AgentContext) -> BuiltPolicy:
    if not spec.checkpoint:
        raise ValueError(f"policy {spec.name!r} needs a checkpoint (policy.checkpoint)")
    config, model, meta = load_e2e(spec.checkpoint)
    where = f"policy checkpoint {spec.checkpoint}"
    if config.variant != spec.name:
        raise ValueError(
            f"{where} holds a {config.variant!r} agent, not {spec.name!r}: set policy.name to "
            f"{config.variant!r} or give a {spec.name} checkpoint"
        )
    check_vocabulary(where, config.vocab_size, meta.get("vocab_digest"), context.vocab)
    return BuiltPolicy(
        build_e2e_policy(config, model),
        POLICY_LABELS[spec.name],
        pano_size=(config.pano_height, config.pano_width),
        state=e2e_state_primer(config),
    )


for _variant in E2E_VARIANTS:
    register_policy(_variant)(_checkpoint_e2e)

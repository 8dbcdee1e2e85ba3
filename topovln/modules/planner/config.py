"""Planner hyper-parameters: one validated dataclass and two named presets."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from topovln.maps.topomap import EDGE_FRAMES
from topovln.presets import preset_with_overrides

VARIANTS = ("cmtp", "cmtp_bce", "cmtp_r", "cmtp_ns", "gnn")
# Variants whose action space has a [STOP] token appended to the map sequence.
STOP_TOKEN_VARIANTS = ("cmtp", "cmtp_bce")
# What the goal losses (the GNN baseline's, the cmtp variants' goal head) count as the goal.
GOAL_TARGETS = ("last_node", "radius")
# Which of its own actions a planner's recovery steps start from (recovery_loss_weight > 0).
RECOVERY_ACTIONS = ("sampled", "greedy")


@dataclass(frozen=True)
class PlannerConfig:
    """Everything that shapes a planner; `PlannerConfig.preset("cpu" | "paper", **overrides)`.

    Example:
        >>> cfg = PlannerConfig.preset("cpu", variant="cmtp_r", vocab_size=500)
        >>> cfg.d_model
        128
    """

    # Which planner: "cmtp" (softmax over nodes + [STOP]), "cmtp_bce" (node softmax plus a
    # separate sigmoid stop logit), "cmtp_r" (stop = predict the last node again), "cmtp_ns"
    # (never stops, runs max_steps), "gnn" (baseline: goal classification + shortest path).
    variant: str = "cmtp"
    # Width F of ("map", "node_feat"); projected to gnn_node_dim when it differs.
    node_feat_dim: int = 1024
    # Size of the tokenizer's vocabulary (token id 0 is padding).
    vocab_size: int = 30522
    # Number of learned token index embeddings: the longest instruction the model accepts.
    max_instr_len: int = 512
    # Number of edge categories in ("map", "edge_cat") (8 directions x 3 distance bins).
    n_edge_cat: int = 24
    # The frame of the edge directions in ("map", "edge_cat") that the planner reads (not in
    # the paper; `TopoMap.edge_categories`): "world", the map's fixed global orientation (the
    # paper's), or "start", the episode's start heading (the paper's agent knows its heading):
    # 4 in 10 of the benchmark's instructions begin with a turn ("veer left", "turn around")
    # relative to that heading, which world-frame edges cannot place. The data and the VLN env
    # build the categories in the frame their planner's config names.
    edge_frame: str = "world"
    # GNN: number of sequential graph-network blocks.
    gnn_blocks: int = 6
    # GNN: width of the hidden layers of every update MLP.
    gnn_hidden: int = 1024
    # GNN: fully connected layers per update MLP (BatchNorm + ReLU after all but the last).
    gnn_mlp_layers: int = 4
    # GNN: node feature width inside the GNN.
    gnn_node_dim: int = 1024
    # GNN: width of the learned edge-category embedding fed to the first block.
    gnn_edge_in_dim: int = 256
    # GNN: edge feature width produced by every block.
    gnn_edge_dim: int = 512
    # GNN: global feature width (learned embedding, or the pooled instruction for "gnn").
    gnn_global_dim: int = 512
    # GNN: node feature width of the last block (must equal d_model for the cmtp variants).
    gnn_out_dim: int = 768
    # Transformer: token width.
    d_model: int = 768
    # Transformer: attention heads (must divide d_model).
    n_heads: int = 12
    # Transformer: hidden width of the feed-forward sub-layers.
    d_ff: int = 3072
    # Transformer: single-modality language encoder layers (also the "gnn" instruction encoder).
    lang_layers: int = 9
    # Transformer: single-modality map encoder layers.
    map_layers: int = 5
    # Transformer: cross-modal layers (>= 1: they are where language reaches the map).
    cross_layers: int = 5
    # Dropout probability in embeddings, attention outputs and feed-forward sub-layers.
    dropout: float = 0.1
    # Dropout on the input node features ("map", "node_feat") before the GNN, in training only:
    # each feature of each node is zeroed with this probability (the rest scaled up), so the
    # model cannot key its plans on a training house's exact node features. 0: none.
    node_feat_dropout: float = 0.0
    # Dropout on the attention probabilities (LXMERT: 0.1). On a CPU it draws a mask per
    # attention map and rules out the fused attention kernel: the cpu preset uses 0.
    attention_dropout: float = 0.1
    # Learned trajectory position embeddings (the longest plan prefix the model accepts).
    n_traj_positions: int = 32
    # Hop-distance embeddings (not in the paper; 0 = off): each map token also gets a learned
    # embedding of its fewest-hop distance over the directed edges from the plan's last node,
    # 0 .. hop_bins - 1 exactly, hop_bins for farther or unreachable nodes. It tells the
    # planner which nodes the next step can reach, which its node features alone leave it to
    # infer house by house.
    hop_bins: int = 0
    # Turn embeddings (not in the paper): each map token also gets a learned embedding, zero at
    # initialisation, of how the plan's last hop continues into it: for an out-neighbour of the
    # last node, the turn from the previous hop's direction (8 bins of 45 degrees, or "no
    # previous hop") and the edge's distance bin; one embedding for the last node, one for
    # every other node. Instructions say "turn left into the kitchen"; node features alone
    # leave the planner to learn each house's layout to ground that.
    turn_embedding: bool = False
    # Graph-aware attention (not in the paper; Graphormer's spatial encoding, which DUET's
    # graph-aware self-attention also uses; 0 = off): every self-attention over map tokens adds
    # a learned per-head bias (zero at initialisation, shared by the layers) to its logits,
    # indexed by the fewest-hop distance over the directed edges from the query node to the key
    # node: 0 .. graph_attention_bins - 1 exactly, graph_attention_bins for farther or
    # unreachable pairs, one more entry for pairs with [STOP]. Without it the map encoder and
    # the cross-modal layers attend over the nodes as a set, and the map's structure reaches them
    # only through the GNN's node features.
    graph_attention_bins: int = 0
    # Instruction-conditioned GNN (not in the paper, where CMTP's GNN has a learned global
    # feature): the cmtp variants' GNN takes as its global feature the mean-pooled, projected
    # output of the language encoder, as the GNN baseline's does, so message passing over the
    # map already knows the instruction before the cross-modal layers see the nodes.
    instruction_global: bool = False
    # Start marker (not in the paper, where CMTP marks the start only by its trajectory
    # position after the GNN): the cmtp variants add a learned vector to the start node's
    # projected GNN input, as the GNN baseline always does, so message passing knows where the
    # plan begins. With instruction_global, CMTP's GNN then sees what the baseline's does, and
    # can start from a trained baseline's weights (PlannerTrainConfig.init_encoders).
    start_marker: bool = False
    # Goal loss (not in the paper; 0 = off): the cmtp variants also score, at every plan step,
    # which node the path ends at (a softmax over the map's nodes read from the cross-modal
    # layers' node tokens by a head of its own), trained by cross entropy at this weight beside
    # the step loss. The GNN baseline, which loses nothing in unseen houses, learns only that
    # target; here it asks the cross-modal layers to ground the whole instruction in the nodes at
    # every step, not only the next node. Training only: plans are decoded as without it.
    goal_loss_weight: float = 0.0
    # What a goal loss (the GNN baseline's, or the goal head's with goal_loss_weight > 0) counts
    # as the goal: "last_node", the ground-truth path's last node (the paper's GNN baseline), or
    # "radius" (not in the paper), every node a plan may end at and succeed (its grid distance to
    # the goal below the episode's goal radius, the last node always: keys.EXPERT_GOAL_NODES),
    # scored by the log of the probability on them together. The success radius holds 4-7
    # nodes on average; "last_node" penalises the choice of any but one of them.
    goal_target: str = "last_node"
    # Goal prior (not in the paper; needs goal_loss_weight > 0): the goal head's score of each
    # node adds a linear score of the node's GNN encoding, as the GNN baseline scores its goal,
    # and the goal head itself starts at zero. With PlannerTrainConfig.init_encoders that score
    # is the baseline's trained head, so goal decoding starts as the baseline's plan and the
    # cross-modal layers learn a correction to the baseline's goal rather than the goal anew.
    goal_prior: bool = False
    # Decode by the goal head (needs goal_loss_weight > 0; not in the paper): the plan is the
    # fewest-hop path over the edges from the start to the reachable node that the goal head
    # scores highest at the first step, as the GNN baseline decodes. A diagnostic that parts
    # the cross-modal layers' grounding of the goal from CMTP's step-by-step decisions.
    goal_decoding: bool = False
    # With goal_decoding (not in the paper; 1 = the goal head alone): the fewest-hop paths to the
    # goal head's goal_candidates best reachable nodes are scored by the goal head's
    # log-probability of the end node plus the step model's log-probability of the path and of
    # stopping at its end, and the best is the plan: CMTP's two heads decide together
    # (`decoding.reranked_goal_plans`).
    goal_candidates: int = 1
    # With goal_decoding (not in the paper): re-score the goal after every hop; the plan takes
    # one edge at a time along the fewest-hop path to the node the goal head, reading the plan
    # so far, scores highest, and stops there (`decoding.replanned_goal_plans`).
    goal_replan: bool = False
    # Recovery steps (not in the paper; 0 = off): DAgger on the plan's steps, in training only.
    # Teacher forcing shows the planner only prefixes of the ground-truth path, while decoding
    # step by step meets the prefixes of its own mistakes. Each trained step's next action is
    # also taken from the model itself (recovery_actions); where that is a node other than the
    # target, one more step is trained from the prefix extended by it, targeting what the map's
    # shortest path (by edge length) from it to the path's last node does: stop where the node
    # is near the goal (keys.EXPERT_GOAL_NODES), else its next node (keys.EXPERT_NEXT_HOP);
    # cmtp_ns, which never stops, skips the first kind. Their step loss joins at this weight.
    recovery_loss_weight: float = 0.0
    # Which of the model's own next actions recovery steps start from: "sampled" (drawn from its
    # distribution: every plausible mistake, in proportion) or "greedy" (its most likely action:
    # the mistakes greedy decoding makes).
    recovery_actions: str = "sampled"
    # Planning steps (predicted nodes) at most; plans have at most max_steps + 1 nodes.
    max_steps: int = 20
    # Restrict each next node to the out-neighbours of the last node ([STOP] always allowed).
    neighbours_only: bool = False
    # Beam width for decoding; 1 = greedy (cmtp variants only).
    beam_width: int = 1
    # After decoding, replace each hop between nodes that no edge joins by the fewest-hop path
    # over the directed edges (kept where there is none), cut to max_steps + 1 nodes (cmtp
    # variants only; not in the paper). A controller following the plan then gets subgoals it
    # can reach one edge at a time; teleporting along the plan ends where it did unless cut.
    connect_hops: bool = False
    # cmtp_bce: loss = (1 - w) * CE(nodes) + w * BCE(stop); the paper uses w = 0.5.
    stop_bce_weight: float = 0.5

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"PlannerConfig.variant={self.variant!r}: expected one of {VARIANTS}")
        positive = (
            "node_feat_dim vocab_size max_instr_len n_edge_cat gnn_blocks gnn_hidden "
            "gnn_mlp_layers gnn_node_dim gnn_edge_in_dim gnn_edge_dim gnn_global_dim gnn_out_dim "
            "d_model n_heads d_ff lang_layers cross_layers n_traj_positions max_steps beam_width "
            "goal_candidates"
        ).split()
        for name in positive:
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"PlannerConfig.{name}={value!r}: must be an integer >= 1")
        for name in ("map_layers", "hop_bins", "graph_attention_bins"):
            m = getattr(self, name)
            if not isinstance(m, int) or isinstance(m, bool) or m < 0:
                raise ValueError(f"PlannerConfig.{name}={m!r}: must be an integer >= 0")
        if self.d_model % self.n_heads:
            raise ValueError(
                f"PlannerConfig.n_heads={self.n_heads!r}: must divide d_model={self.d_model!r}"
            )
        for name in ("dropout", "attention_dropout", "node_feat_dropout"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"PlannerConfig.{name}={getattr(self, name)!r}: must be in [0, 1)")
        if not (isinstance(self.goal_loss_weight, (int, float)) and self.goal_loss_weight >= 0):
            raise ValueError(
                f"PlannerConfig.goal_loss_weight={self.goal_loss_weight!r}: must be a number >= 0"
            )
        if not (
            isinstance(self.recovery_loss_weight, (int, float)) and self.recovery_loss_weight >= 0
        ):
            raise ValueError(
                f"PlannerConfig.recovery_loss_weight={self.recovery_loss_weight!r}: must be a "
                "number >= 0"
            )
        if self.recovery_actions not in RECOVERY_ACTIONS:
            raise ValueError(
                f"PlannerConfig.recovery_actions={self.recovery_actions!r}: expected one of "
                f"{RECOVERY_ACTIONS}"
            )
        if self.edge_frame not in EDGE_FRAMES:
            raise ValueError(
                f"PlannerConfig.edge_frame={self.edge_frame!r}: expected one of {EDGE_FRAMES}"
            )
        if self.goal_target not in GOAL_TARGETS:
            raise ValueError(
                f"PlannerConfig.goal_target={self.goal_target!r}: expected one of {GOAL_TARGETS}"
            )
        if self.goal_target != "last_node" and self.variant != "gnn" and not self.goal_loss_weight:
            raise ValueError(
                f"PlannerConfig.goal_target={self.goal_target!r}: variant {self.variant!r} has a "
                "goal loss only with goal_loss_weight > 0"
            )
        if self.goal_decoding and not self.goal_loss_weight:
            raise ValueError(
                "PlannerConfig.goal_decoding=True: decodes by the goal head, which only a "
                "planner trained with goal_loss_weight > 0 has"
            )
        if self.goal_prior and not self.goal_loss_weight:
            raise ValueError(
                "PlannerConfig.goal_prior=True: adds to the goal head, which only a planner "
                "with goal_loss_weight > 0 has"
            )
        if self.goal_decoding and self.beam_width != 1:
            raise ValueError(
                f"PlannerConfig.beam_width={self.beam_width!r}: goal_decoding plans one "
                "shortest path; beam search does not apply"
            )
        if self.goal_candidates > 1 and not self.goal_decoding:
            raise ValueError(
                f"PlannerConfig.goal_candidates={self.goal_candidates!r}: reranks the goal "
                "head's nodes, which only goal_decoding=True plans to"
            )
        if self.goal_replan and (not self.goal_decoding or self.goal_candidates > 1):
            raise ValueError(
                "PlannerConfig.goal_replan=True: re-scores the goal head's node after every hop, "
                "which needs goal_decoding=True and goal_candidates=1"
            )
        if not 0.0 < self.stop_bce_weight < 1.0:
            raise ValueError(
                f"PlannerConfig.stop_bce_weight={self.stop_bce_weight!r}: must be in (0, 1)"
            )
        for name in (
            "neighbours_only",
            "turn_embedding",
            "connect_hops",
            "instruction_global",
            "start_marker",
            "goal_prior",
            "goal_decoding",
            "goal_replan",
        ):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(
                    f"PlannerConfig.{name}={getattr(self, name)!r}: must be True or False"
                )
        if self.variant != "gnn":
            if self.gnn_out_dim != self.d_model:
                raise ValueError(
                    f"PlannerConfig.gnn_out_dim={self.gnn_out_dim!r}: must equal "
                    f"d_model={self.d_model!r} for variant {self.variant!r} (GNN nodes are tokens)"
                )
            if self.n_traj_positions < self.max_steps:
                raise ValueError(
                    f"PlannerConfig.n_traj_positions={self.n_traj_positions!r}: must be >= "
                    f"max_steps={self.max_steps!r} (decoding prefixes reach max_steps nodes)"
                )
        elif self.goal_loss_weight:
            raise ValueError(
                f"PlannerConfig.goal_loss_weight={self.goal_loss_weight!r}: variant 'gnn' is "
                "trained on the goal alone already; the goal loss is for the cmtp variants"
            )
        elif self.recovery_loss_weight:
            raise ValueError(
                f"PlannerConfig.recovery_loss_weight={self.recovery_loss_weight!r}: variant "
                "'gnn' plans no steps to recover from; recovery steps are for the cmtp variants"
            )
        elif self.instruction_global:
            raise ValueError(
                "PlannerConfig.instruction_global=True: variant 'gnn' conditions its GNN on the "
                "instruction always"
            )
        elif self.start_marker:
            raise ValueError(
                "PlannerConfig.start_marker=True: variant 'gnn' marks its start node always"
            )
        elif self.connect_hops:
            raise ValueError(
                "PlannerConfig.connect_hops=True: variant 'gnn' plans shortest paths, which "
                "follow the edges already"
            )
        elif self.beam_width != 1:
            raise ValueError(
                f"PlannerConfig.beam_width={self.beam_width!r}: variant 'gnn' plans by shortest "
                "path; beam search applies to the cmtp variants only"
            )

    @property
    def has_stop_token(self) -> bool:
        """Whether a learned [STOP] token is appended to the map sequence."""
        return self.variant in STOP_TOKEN_VARIANTS

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> PlannerConfig:
        """The named preset ("cpu": small and fast; "paper": appendix B.1) with overrides."""
        return preset_with_overrides(cls, PRESETS, name, overrides)


PRESETS: dict[str, PlannerConfig] = {
    "paper": PlannerConfig(),
    "cpu": PlannerConfig(
        node_feat_dim=128,
        vocab_size=1000,
        max_instr_len=128,
        gnn_blocks=2,
        gnn_hidden=128,
        gnn_mlp_layers=3,
        gnn_node_dim=128,
        gnn_edge_in_dim=32,
        gnn_edge_dim=64,
        gnn_global_dim=64,
        gnn_out_dim=128,
        d_model=128,
        n_heads=4,
        d_ff=256,
        lang_layers=2,
        map_layers=1,
        cross_layers=2,
        # Trained from scratch for 3 epochs, the cpu CMTP reached 63.3% val_seen SR without
        # dropout against 57.1% with 0.1 (README, Table 1); the GNN recipe sets 0.1.
        dropout=0.0,
        attention_dropout=0.0,
    ),
}

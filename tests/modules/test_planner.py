"""Planner models on synthetic graphs: shapes, masking, teacher forcing, decoding, training."""

from __future__ import annotations

from dataclasses import dataclass, replace

import networkx as nx
import numpy as np
import pytest
import torch
from tensordict import TensorDict

from topovln import keys
from topovln.language.vocab import Vocab
from topovln.modules.features import FeatureConfig
from topovln.modules.planner import (
    CMTP,
    PLAN_START,
    PLAN_TARGET,
    VARIANTS,
    GNNPlanner,
    PlannerConfig,
    PlannerInputs,
    PlannerModule,
    StepOutput,
    build_planner,
    param_groups,
)
from topovln.modules.planner.actions import action_log_probs, choose_actions
from topovln.modules.planner.checkpoint import (
    WORD_EMBEDDING,
    load_planner,
    planner_state,
    save_planner_checkpoint,
)
from topovln.modules.planner.cmtp import ENCODER_PARTS, N_TURN_IDS, hop_distances, turn_ids
from topovln.modules.planner.decoding import beam_search, connect_hops, greedy_decode
from topovln.modules.planner.gnn import GNN
from topovln.modules.planner.loss import step_loss
from topovln.modules.planner.transformer import mean_pool

CMTP_VARIANTS = [v for v in VARIANTS if v != "gnn"]
F_DIM = 16


def cpu_config(**overrides) -> PlannerConfig:
    base = dict(node_feat_dim=F_DIM, vocab_size=50, max_instr_len=32, dropout=0.0)
    return PlannerConfig.preset("cpu", **{**base, **overrides})


def random_batch(
    seed: int, b: int = 4, n_max: int = 7, l_max: int = 9, t_max: int = 5, pad: int = 0
) -> TensorDict:
    """Ring graphs (both directions plus a few chords) with walks along the ring as paths.

    `pad` extra node, edge and token slots are filled with garbage behind their masks.
    """
    rng = np.random.default_rng(seed)
    n_slots, e_slots, l_slots = n_max + pad, 3 * n_max + pad, l_max + pad
    feat = rng.normal(size=(b, n_slots, F_DIM)).astype(np.float32)  # garbage where masked
    node_mask = np.zeros((b, n_slots), bool)
    edge_index = rng.integers(0, n_slots, (b, e_slots, 2))
    edge_cat = rng.integers(0, 24, (b, e_slots))
    edge_mask = np.zeros((b, e_slots), bool)
    tokens = rng.integers(1, 50, (b, l_slots))
    token_mask = np.zeros((b, l_slots), bool)
    path = -np.ones((b, t_max), np.int64)
    for i in range(b):
        n = int(rng.integers(3, n_max + 1))
        node_mask[i, :n] = True
        edges = [(j, (j + 1) % n) for j in range(n)] + [(j, (j - 1) % n) for j in range(n)]
        edges += [(0, n // 2)] if n > 3 else []
        edge_index[i, : len(edges)] = edges
        edge_mask[i, : len(edges)] = True
        token_mask[i, : int(rng.integers(2, l_max + 1))] = True
        t, s = int(rng.integers(1, t_max + 1)), int(rng.integers(0, n))
        path[i, :t] = [(s + k) % n for k in range(t)]
    return TensorDict(
        {
            keys.MAP_NODE_FEAT: torch.from_numpy(feat),
            keys.MAP_NODE_MASK: torch.from_numpy(node_mask),
            keys.MAP_EDGE_INDEX: torch.from_numpy(edge_index),
            keys.MAP_EDGE_CAT: torch.from_numpy(edge_cat),
            keys.MAP_EDGE_MASK: torch.from_numpy(edge_mask),
            keys.INSTR_TOKENS: torch.from_numpy(tokens),
            keys.INSTR_MASK: torch.from_numpy(token_mask),
            PLAN_TARGET: torch.from_numpy(path),
            PLAN_START: torch.from_numpy(path[:, 0].copy()),
        },
        batch_size=[b],
    )


def valid_edges(td: TensorDict, i: int) -> list[list[int]]:
    return td[keys.MAP_EDGE_INDEX][i][td[keys.MAP_EDGE_MASK][i]].tolist()


def pairs(nodes: list[int]) -> list[tuple[int, int]]:
    return list(zip(nodes[:-1], nodes[1:], strict=True))


def padded_like(td: TensorDict, pad: int, seed: int) -> TensorDict:
    """`td` with `pad` extra garbage node, edge and token slots behind the masks."""
    rng = np.random.default_rng(seed)
    out = td.clone()
    for key, fill in (
        (keys.MAP_NODE_FEAT, lambda s: rng.normal(size=s).astype(np.float32)),
        (keys.MAP_NODE_MASK, lambda s: np.zeros(s, bool)),
        (keys.MAP_EDGE_INDEX, lambda s: rng.integers(0, td[keys.MAP_NODE_MASK].shape[1] + pad, s)),
        (keys.MAP_EDGE_CAT, lambda s: rng.integers(0, 24, s)),
        (keys.MAP_EDGE_MASK, lambda s: np.zeros(s, bool)),
        (keys.INSTR_TOKENS, lambda s: rng.integers(1, 50, s)),
        (keys.INSTR_MASK, lambda s: np.zeros(s, bool)),
    ):
        value = td[key]
        shape = (value.shape[0], pad, *value.shape[2:])
        out.set(key, torch.cat([value, torch.as_tensor(fill(shape))], 1), inplace=False)
    return out


# --- config ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"variant": "cmtp_x"}, "variant='cmtp_x'"),
        ({"n_heads": 3}, "n_heads=3"),
        ({"gnn_out_dim": 64}, "gnn_out_dim=64"),
        ({"dropout": 1.0}, "dropout=1.0"),
        ({"node_feat_dropout": -0.1}, "node_feat_dropout=-0.1"),
        ({"hop_bins": -1}, "hop_bins=-1"),
        ({"graph_attention_bins": 1.5}, "graph_attention_bins=1.5"),
        ({"turn_embedding": 1}, "turn_embedding=1"),
        ({"variant": "gnn", "connect_hops": True}, "connect_hops=True"),
        ({"variant": "gnn", "instruction_global": True}, "instruction_global=True"),
        ({"variant": "gnn", "start_marker": True}, "start_marker=True: variant 'gnn' marks"),
        ({"start_marker": 1}, "start_marker=1: must be True or False"),
        ({"goal_prior": True}, "goal_prior=True: adds to the goal head"),
        ({"cross_layers": 0}, "cross_layers=0"),
        ({"variant": "gnn", "beam_width": 3}, "beam_width=3"),
        ({"max_steps": 40}, "n_traj_positions=32"),
        ({"goal_loss_weight": -1.0}, "goal_loss_weight=-1.0"),
        ({"variant": "gnn", "goal_loss_weight": 1.0}, "goal_loss_weight=1.0"),
        ({"goal_decoding": True}, "goal_decoding=True: .* goal_loss_weight > 0"),
        ({"goal_loss_weight": 1.0, "goal_decoding": True, "beam_width": 3}, "beam_width=3"),
        ({"variant": "gnn", "goal_target": "near"}, "goal_target='near': expected one of"),
        ({"goal_target": "radius"}, "goal_target='radius': variant 'cmtp' .* goal_loss_weight"),
        ({"recovery_loss_weight": -0.5}, "recovery_loss_weight=-0.5: must be a number >= 0"),
        ({"variant": "gnn", "recovery_loss_weight": 1.0}, "'gnn' plans no steps to recover"),
        ({"recovery_actions": "best"}, "recovery_actions='best': expected one of"),
    ],
)
def test_config_rejects_bad_values_naming_the_field(overrides, message) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        cpu_config(**overrides)


def test_presets_and_unknown_override() -> None:
    assert PlannerConfig.preset("paper").d_model == 768
    assert PlannerConfig.preset("cpu", variant="gnn", gnn_out_dim=64).gnn_out_dim == 64
    with pytest.raises(ValueError, match="unknown fields"):
        PlannerConfig.preset("cpu", widht=3)


# --- GNN ------------------------------------------------------------------------------------


def graph_args(td: TensorDict) -> tuple[torch.Tensor, ...]:
    i = PlannerInputs.from_tensordict(td)
    return i.node_feat, i.node_mask, i.edge_index, i.edge_cat, i.edge_mask


def test_gn_block_sums_only_valid_entries() -> None:
    """Incoming-edge sums per node and node/edge sums per graph see valid entries only."""
    td = random_batch(0, pad=3)
    cfg = cpu_config()
    gnn = GNN(cfg).train()
    seen: dict[str, torch.Tensor] = {}
    block = gnn.blocks[0]
    block.phi_e.register_forward_hook(lambda m, i, o: seen.__setitem__("e", o))
    block.phi_v.register_forward_hook(lambda m, i, o: seen.update(v_in=i[0], v=o))
    block.phi_u.register_forward_hook(lambda m, i, o: seen.__setitem__("u_in", i[0]))
    _, node_mask, edge_index, _, edge_mask = graph_args(td)
    gnn(*graph_args(td))
    e_dim, v_dim, u_dim = cfg.gnn_edge_dim, cfg.gnn_node_dim, cfg.gnn_global_dim
    valid_edges = edge_mask.nonzero().tolist()
    valid_nodes = node_mask.nonzero().tolist()
    assert seen["e"].shape[0] == len(valid_edges) and seen["v"].shape[0] == len(valid_nodes)
    incoming = seen["v_in"][:, v_dim : v_dim + e_dim]  # phi_v input: [v, sum of edges in, u]
    for row, (b, n) in enumerate(valid_nodes):
        into = [
            seen["e"][r]
            for r, (eb, e) in enumerate(valid_edges)
            if eb == b and edge_index[b, e, 1] == n
        ]
        torch.testing.assert_close(incoming[row], sum(into, torch.zeros(e_dim)))
    node_sums = seen["u_in"][:, u_dim : u_dim + v_dim]  # phi_u input: [u, sum v, sum e]
    edge_sums = seen["u_in"][:, u_dim + v_dim :]
    for b in range(node_mask.shape[0]):
        rows_v = [r for r, (nb, _) in enumerate(valid_nodes) if nb == b]
        rows_e = [r for r, (eb, _) in enumerate(valid_edges) if eb == b]
        torch.testing.assert_close(node_sums[b], seen["v"][rows_v].sum(0))
        torch.testing.assert_close(edge_sums[b], seen["e"][rows_e].sum(0))


@pytest.mark.parametrize("mode", ["train", "eval"])
def test_gnn_ignores_padding_even_in_batchnorm(mode: str) -> None:
    td = random_batch(1)
    gnn = GNN(cpu_config())
    gnn.train(mode == "train")
    out = gnn(*graph_args(td))
    out_padded = gnn(*graph_args(padded_like(td, pad=4, seed=2)))
    mask = td[keys.MAP_NODE_MASK]
    torch.testing.assert_close(out_padded[:, : mask.shape[1]], out)
    assert (out_padded[:, mask.shape[1] :] == 0).all() and (out[~mask] == 0).all()


def test_node_feature_dropout_acts_in_training_only() -> None:
    td = random_batch(1)
    torch.manual_seed(0)
    plain = GNN(cpu_config())
    torch.manual_seed(0)
    dropped = GNN(cpu_config(node_feat_dropout=0.5))
    # Same weights; at eval the dropout is the identity.
    torch.testing.assert_close(dropped.eval()(*graph_args(td)), plain.eval()(*graph_args(td)))
    dropped.train()
    torch.manual_seed(1)
    first = dropped(*graph_args(td))
    torch.manual_seed(2)
    assert not torch.allclose(first, dropped(*graph_args(td)))
    # At 0 no dropout module draws from the RNG: training outputs repeat without reseeding.
    plain.train()
    torch.testing.assert_close(plain(*graph_args(td)), plain(*graph_args(td)))
    assert not any(isinstance(m, torch.nn.Dropout) for m in plain.modules())


def test_gnn_training_needs_two_graphs() -> None:
    with pytest.raises(ValueError, match="at least 2|>= 2 graphs"):
        GNN(cpu_config()).train()(*graph_args(random_batch(0, b=1)))


def test_teacher_forcing_checks_the_target_path() -> None:
    td = random_batch(0, t_max=7)
    model = build_planner(cpu_config()).eval()
    longest = int((td[PLAN_TARGET] >= 0).sum(1).max())
    assert model.forward_teacher_forced(td).node_logits.shape[1] == longest  # padding trimmed
    gap = td[PLAN_TARGET].clone()
    gap[0, 1], gap[0, 2] = -1, 0
    with pytest.raises(ValueError, match="followed only by -1"):
        model.forward_teacher_forced(td.clone().set(PLAN_TARGET, gap))
    with pytest.raises(ValueError, match="differs from the first node"):
        model.forward_teacher_forced(td.clone().set(PLAN_START, td[PLAN_START] + 1))


def test_gnn_rejects_unknown_edge_categories() -> None:
    td = random_batch(0)
    cats = td[keys.MAP_EDGE_CAT].clone()
    cats[1, 0] = 24
    with pytest.raises(ValueError, match=r"edge categories span 0..24, expected 0..23"):
        GNN(cpu_config()).eval()(*graph_args(td.set(keys.MAP_EDGE_CAT, cats)))


def test_inputs_reject_edges_to_padded_nodes() -> None:
    td = random_batch(0)
    mask = td[keys.MAP_NODE_MASK].clone()
    mask[0, 1] = False
    td[keys.MAP_NODE_MASK] = mask
    with pytest.raises(ValueError, match="edge_index: valid edges of samples \\[0\\]"):
        PlannerInputs.from_tensordict(td)


# --- shapes, padding, teacher forcing -------------------------------------------------------


@pytest.mark.parametrize("variant", VARIANTS)
def test_shapes_for_every_variant(variant: str) -> None:
    td = random_batch(3)
    model = build_planner(cpu_config(variant=variant))
    out = model.forward_teacher_forced(td)
    out.loss.backward()
    assert out.loss.ndim == 0 and torch.isfinite(out.loss)
    b, n = td[keys.MAP_NODE_MASK].shape
    t = int((td[PLAN_TARGET] >= 0).sum(1).max())
    if variant == "gnn":
        assert out.goal_logits.shape == (b, n)
    else:
        assert out.node_logits.shape == (b, t, n) and out.target.shape == (b, t)
        assert (out.stop_logit is None) == (variant in ("cmtp_r", "cmtp_ns"))
        length = (td[PLAN_TARGET] >= 0).sum(1)
        assert (out.step_mask.sum(1) == (length - 1 if variant == "cmtp_ns" else length)).all()
    missing = [name for name, p in model.named_parameters() if p.grad is None]
    assert not missing, f"parameters without gradient: {missing}"
    model.eval()
    planner = PlannerModule(model, model.config)
    assert PLAN_START in planner.in_keys and keys.MAP_EDGE_CAT in planner.in_keys
    assert planner.out_keys == [keys.PLAN_NODES, keys.PLAN_LENGTH]
    result = planner(td.exclude(PLAN_TARGET))
    nodes, length = result[keys.PLAN_NODES], result[keys.PLAN_LENGTH]
    assert nodes.shape == (b, 21) and nodes.dtype == torch.int64 and length.shape == (b,)
    assert (nodes[:, 0] == td[PLAN_START]).all()
    assert ((nodes >= 0).sum(1) == length).all()


STRUCTURE = [
    {"hop_bins": 3},
    {"turn_embedding": True},
    {"graph_attention_bins": 3},
    {"instruction_global": True},
]


def randomise_zero_tables(model: torch.nn.Module) -> None:
    """Give the tables that start at zero (turn embedding, graph attention bias) values."""
    for name in ("turn_embed", "graph_bias"):
        if model_has(model, name):
            torch.nn.init.normal_(getattr(model, name).weight)


@pytest.mark.parametrize("variant", ["cmtp", "gnn"])
def test_a_checkpoint_of_another_vocabulary_loads_reading_the_datasets_ids(
    variant: str, tmp_path
) -> None:
    # A checkpoint whose vocabulary numbers the dataset's words otherwise (another dataset's
    # train instructions), loaded for the dataset's vocabulary, plans as the model with the
    # dataset's numbering; loaded as is, it reads other words.
    td = random_batch(4)
    cfg = cpu_config(variant=variant)
    model = build_planner(cfg).eval()
    words = ("<pad>", "<unk>", *(f"w{i}" for i in range(cfg.vocab_size - 2)))
    shuffled = 2 + torch.randperm(cfg.vocab_size - 2, generator=torch.Generator().manual_seed(0))
    order = [0, 1, *shuffled.tolist()]  # the checkpoint's id -> the dataset's
    renumbered = build_planner(cfg).eval()
    state = dict(model.state_dict())
    state[WORD_EMBEDDING] = state[WORD_EMBEDDING][order]
    renumbered.load_state_dict(state)
    vocab = Vocab(tuple(words[i] for i in order))
    ckpt = planner_state(renumbered, FeatureConfig(), "0" * 16, "both", vocab)
    path = save_planner_checkpoint(tmp_path / "planner.pt", ckpt)
    dataset = Vocab(words)
    loaded, pcfg, _, meta = load_planner(path, vocab=dataset)
    assert meta["tokens_translated"] and pcfg.vocab_size == cfg.vocab_size
    plan = PlannerModule(model, cfg)(td.clone())[keys.PLAN_NODES]
    assert torch.equal(PlannerModule(loaded, pcfg)(td.clone())[keys.PLAN_NODES], plan)
    as_is, _, _, meta = load_planner(path)
    assert not meta["tokens_translated"]
    assert not load_planner(path, vocab=vocab)[3]["tokens_translated"]  # its own vocabulary
    out, ref = as_is.forward_teacher_forced(td), model.forward_teacher_forced(td)
    if variant == "gnn":
        assert not torch.allclose(out.goal_logits, ref.goal_logits)
    else:
        assert not torch.allclose(out.node_logits, ref.node_logits)
    # A word the checkpoint never saw reads as its <unk>; the model takes the dataset's size.
    larger, pcfg, _, _ = load_planner(path, vocab=Vocab((*words, "ottoman")))
    assert pcfg.vocab_size == cfg.vocab_size + 1
    weight = larger.language.word.weight
    assert torch.equal(weight[-1], model.language.word.weight[1])
    assert torch.equal(weight[:-1], model.language.word.weight)


@pytest.mark.parametrize(
    ("variant", "extra"),
    [(v, {}) for v in VARIANTS]
    + [("cmtp", STRUCTURE[0]), ("cmtp_ns", STRUCTURE[1]), ("cmtp", STRUCTURE[2])]
    + [("cmtp_bce", STRUCTURE[3])],
)
def test_padding_does_not_change_outputs(variant: str, extra: dict) -> None:
    td = random_batch(4)
    padded = padded_like(td, pad=5, seed=5)
    model = build_planner(cpu_config(variant=variant, **extra)).eval()
    randomise_zero_tables(model)
    a, b = model.forward_teacher_forced(td), model.forward_teacher_forced(padded)
    n = td[keys.MAP_NODE_MASK].shape[1]
    torch.testing.assert_close(a.loss, b.loss)
    if variant == "gnn":
        torch.testing.assert_close(b.goal_logits[:, :n], a.goal_logits)
    else:
        torch.testing.assert_close(b.node_logits[..., :n], a.node_logits)
        assert (b.node_logits[..., n:] == -torch.inf).all()
        if a.stop_logit is not None:
            torch.testing.assert_close(b.stop_logit, a.stop_logit)
    plan_a = PlannerModule(model, model.config)(td)[keys.PLAN_NODES]
    plan_b = PlannerModule(model, model.config)(padded)[keys.PLAN_NODES]
    assert torch.equal(plan_a, plan_b)


@pytest.mark.parametrize(
    ("variant", "extra"),
    [(v, {}) for v in CMTP_VARIANTS]
    + [("cmtp", {"hop_bins": 2}), ("cmtp_r", {"hop_bins": 4}), ("cmtp_bce", STRUCTURE[1])]
    + [("cmtp", {"graph_attention_bins": 2, "hop_bins": 4}), ("cmtp_ns", STRUCTURE[2])]
    + [("cmtp_r", STRUCTURE[3])],
)
def test_teacher_forced_logits_equal_step_by_step(variant: str, extra: dict) -> None:
    td = random_batch(6, t_max=4)
    model = build_planner(cpu_config(variant=variant, **extra)).eval()
    randomise_zero_tables(model)
    out = model.forward_teacher_forced(td)
    inputs = PlannerInputs.from_tensordict(td)
    path = td[PLAN_TARGET]
    for s in range(out.step_mask.shape[1]):
        rows = out.step_mask[:, s]
        if not rows.any():
            continue
        step = model(inputs, path[:, : s + 1])  # rows past their path end are ignored
        torch.testing.assert_close(step.node_logits[rows], out.node_logits[rows, s])
        if step.stop_logit is not None:
            torch.testing.assert_close(step.stop_logit[rows], out.stop_logit[rows, s])


def test_teacher_forced_targets_per_variant() -> None:
    td = random_batch(7)
    path = td[PLAN_TARGET]
    n = td[keys.MAP_NODE_MASK].shape[1]
    length = (path >= 0).sum(1)
    for variant in CMTP_VARIANTS:
        out = build_planner(cpu_config(variant=variant)).eval().forward_teacher_forced(td)
        for i, t in enumerate(length.tolist()):
            expect = path[i, 1:t].tolist() + ([] if variant == "cmtp_ns" else [n])
            assert out.target[i][out.step_mask[i]].tolist() == expect


@pytest.mark.parametrize("bins", [1, 2, 4])
def test_hop_distances_are_fewest_hops_clipped_at_bins(bins: int) -> None:
    rng = np.random.default_rng(3)
    n, k = 9, 6
    adjacency = torch.from_numpy(rng.random((k, n, n)) < 0.15)
    hops = hop_distances(adjacency, bins)
    for row in range(k):
        graph = nx.DiGraph(adjacency[row].nonzero().tolist())
        graph.add_nodes_from(range(n))
        exact = dict(nx.all_pairs_shortest_path_length(graph))
        expect = [[min(exact[i].get(j, bins), bins) for j in range(n)] for i in range(n)]
        assert hops[row].tolist() == expect


def model_has(model: torch.nn.Module, name: str) -> bool:
    return getattr(model, name, None) is not None


def test_turn_ids_from_the_last_hop() -> None:
    """Brute force over random edge categories: turn and distance bin of each out-edge."""
    rng = np.random.default_rng(4)
    k, n = 8, 7
    cats = rng.integers(0, 24, (k, n, n))
    edges = torch.from_numpy(np.where(rng.random((k, n, n)) < 0.4, cats, -1).astype(np.int8))
    last = torch.from_numpy(rng.integers(0, n, k))
    prev = torch.from_numpy(rng.integers(-1, n, k))
    ids = turn_ids(edges, last, prev)
    for row in range(k):
        a, p = int(last[row]), int(prev[row])
        into = int(edges[row, p, a]) if p >= 0 else -1
        for j in range(n):
            out = int(edges[row, a, j])
            if j == a:
                expect = 0
            elif out < 0:
                expect = N_TURN_IDS - 1
            else:
                turn = 8 if into < 0 else (out // 3 - into // 3) % 8
                expect = 1 + turn * 3 + out % 3
            assert ids[row, j] == expect, (row, j)
    assert int(ids.max()) < N_TURN_IDS


@pytest.mark.parametrize(
    ("extra", "table"),
    [({"turn_embedding": True}, "turn_embed"), ({"graph_attention_bins": 3}, "graph_bias")],
)
def test_zero_tables_start_as_the_paper_model(extra: dict, table: str) -> None:
    """Zero at initialisation: the same weights plan the same with and without the addition."""
    td = random_batch(9)
    torch.manual_seed(0)
    plain = build_planner(cpu_config()).eval()
    torch.manual_seed(0)
    added = build_planner(cpu_config(**extra)).eval()
    weight = f"{table}.weight"
    added.load_state_dict({**plain.state_dict(), weight: added.state_dict()[weight]})
    a, b = plain.forward_teacher_forced(td), added.forward_teacher_forced(td)
    torch.testing.assert_close(a.node_logits, b.node_logits)
    with torch.no_grad():
        getattr(added, table).weight.normal_()
    assert not torch.allclose(added.forward_teacher_forced(td).node_logits, a.node_logits)


def test_graph_attention_bias_follows_hop_distance() -> None:
    """Each pair's bias is the table's row at its hop distance (clipped), [STOP] pairs the last."""
    td = random_batch(3)
    model = build_planner(cpu_config(graph_attention_bins=2)).eval()
    context = model.encode(PlannerInputs.from_tensordict(td))
    bias = model._graph_bias(context.hops)
    k, h, s, _ = bias.shape
    assert (h, s) == (model.config.n_heads, td[keys.MAP_NODE_MASK].shape[1] + 1)
    table = model.graph_bias.weight  # zero: every id reads a zero bias
    assert (bias == 0).all() and table.shape == (4, model.config.n_heads)
    with torch.no_grad():
        table.copy_(torch.arange(4.0)[:, None].expand_as(table))
    bias = model._graph_bias(context.hops)
    hops = context.hops.long().clamp(max=2)
    assert torch.equal(bias[:, 0, :-1, :-1], hops.float())
    assert (bias[:, :, -1] == 3).all() and (bias[:, :, :, -1] == 3).all()


# --- neighbours_only ------------------------------------------------------------------------


@pytest.mark.parametrize("variant", CMTP_VARIANTS)
def test_neighbours_only_masks_non_neighbours(variant: str) -> None:
    td = random_batch(8)
    model = build_planner(cpu_config(variant=variant, neighbours_only=True)).eval()
    out = model.forward_teacher_forced(td)
    path = td[PLAN_TARGET]
    for b, s in out.step_mask.nonzero().tolist():
        last = int(path[b, s])
        allowed = {d for src, d in valid_edges(td, b) if src == last}
        allowed |= {last} if variant == "cmtp_r" else set()
        assert set(torch.isfinite(out.node_logits[b, s]).nonzero()[:, 0].tolist()) == allowed
        if out.stop_logit is not None:
            assert torch.isfinite(out.stop_logit[b, s])
    n_nodes = int(td[keys.MAP_NODE_MASK][0].sum())
    assert n_nodes > 4  # 0 -> n // 2 + 1 -> 0 are two non-edges
    bad = td.exclude(PLAN_START)
    bad[PLAN_TARGET] = torch.cat([torch.tensor([[0, n_nodes // 2 + 1, 0, -1, -1]]), path[1:]])
    with pytest.raises(ValueError, match=r"\[\[0, 0\], \[0, 1\]\] is no out-neighbour"):
        model.forward_teacher_forced(bad)


@pytest.mark.parametrize(("variant", "allowed"), [("cmtp", []), ("cmtp_r", [1]), ("cmtp_ns", [1])])
def test_neighbours_only_at_a_dead_end(variant: str, allowed: list[int]) -> None:
    """Node 1 has no out-edge: cmtp may only stop, cmtp_r stops by repeating, cmtp_ns waits."""
    td = random_batch(8)
    edge_mask = td[keys.MAP_EDGE_MASK].clone()
    edge_mask[0] = False
    edge_mask[0, 0] = True  # the ring's edge 0 -> 1
    td[keys.MAP_EDGE_MASK] = edge_mask
    model = build_planner(cpu_config(variant=variant, neighbours_only=True)).eval()
    prefix = torch.tensor([[0, 1]]).expand(4, 2)
    out = model(PlannerInputs.from_tensordict(td), prefix)
    assert torch.isfinite(out.node_logits[0]).nonzero()[:, 0].tolist() == allowed


# --- decoding -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("variant", "node_logits", "stop_logit", "last", "expect"),
    [
        ("cmtp", [1.0, 2.0, 0.0], 3.0, 0, 3),  # [STOP] has the top logit
        ("cmtp", [1.0, 2.0, 0.0], 1.0, 0, 1),
        ("cmtp_bce", [0.0, 9.0, 0.0], 0.1, 0, 3),  # sigmoid(0.1) > 0.5 stops
        ("cmtp_bce", [0.0, 9.0, 0.0], -0.1, 0, 1),
        ("cmtp_r", [0.0, 5.0, 1.0], None, 1, 3),  # the last node again means stop
        ("cmtp_r", [0.0, 5.0, 1.0], None, 0, 1),
        ("cmtp_ns", [0.0, 5.0, 1.0], None, 1, 1),  # never stops
    ],
)
def test_action_spaces(variant, node_logits, stop_logit, last, expect) -> None:
    logits = torch.tensor([node_logits])
    stop = None if stop_logit is None else torch.tensor([stop_logit])
    lp = action_log_probs(variant, logits, stop, torch.tensor([last]))
    torch.testing.assert_close(lp.exp().sum(1), torch.ones(1))
    assert choose_actions(variant, logits, stop, torch.tensor([last])).item() == expect


def test_goal_loss_adds_each_steps_goal_cross_entropy_at_its_weight() -> None:
    td = random_batch(3, pad=2)
    model = build_planner(cpu_config(goal_loss_weight=0.5), seed=0).eval()
    out = model.forward_teacher_forced(td)
    row, s = out.step_mask.nonzero().unbind(1)
    path = td[PLAN_TARGET]
    context = model.encode(PlannerInputs.from_tensordict(td)).select(row)
    step = model.step(context, path[row].masked_fill(torch.arange(5) > s[:, None], -1))
    assert (step.goal_logits[~context.node_mask] == -torch.inf).all()
    assert torch.isfinite(step.goal_logits[context.node_mask]).all()
    goal = path[row, (path >= 0).sum(1)[row] - 1]
    steps = step_loss("cmtp", step.node_logits, step.stop_logit, path[row, s], out.target[row, s])
    goals = torch.nn.functional.cross_entropy(step.goal_logits, goal)
    torch.testing.assert_close(out.loss, steps.value() + 0.5 * goals)
    # Without the weight there is no goal head, and the step loss alone.
    plain = build_planner(cpu_config(), seed=0).eval()
    assert plain.goal_head is None and plain.step(context, path[row, :1]).goal_logits is None


def with_goal_nodes(td: TensorDict) -> tuple[TensorDict, torch.Tensor, torch.Tensor]:
    """The batch with ("expert", "goal_nodes"): each path's last node and node 0 (a ring's), the
    goal nodes and those sets."""
    path = td[PLAN_TARGET]
    goal = path.gather(1, ((path >= 0).sum(1, keepdim=True) - 1)).squeeze(1)
    near = torch.zeros_like(td[keys.MAP_NODE_MASK])
    near[:, 0] = True
    near[torch.arange(len(goal)), goal] = True
    return td.set(keys.EXPERT_GOAL_NODES, near), goal, near


def near_goal_loss(logits: torch.Tensor, near: torch.Tensor) -> torch.Tensor:
    """-log of the softmax's probability on the `near` nodes, averaged over rows, by hand."""
    p = torch.softmax(logits, 1)
    return -torch.log((p * near).sum(1)).mean()


@pytest.mark.parametrize("variant", ["gnn", "cmtp"])
def test_radius_goal_target_scores_the_probability_on_the_nodes_near_the_goal(variant) -> None:
    td, goal, near = with_goal_nodes(random_batch(4, pad=2))
    extra = {"goal_loss_weight": 0.5} if variant == "cmtp" else {}
    model = build_planner(cpu_config(variant=variant, goal_target="radius", **extra), seed=0)
    out = model.eval().forward_teacher_forced(td)
    if variant == "gnn":
        torch.testing.assert_close(out.loss, near_goal_loss(out.goal_logits, near))
        top = out.goal_logits.argmax(1)
        assert float(out.accuracy) == float(near[torch.arange(4), top].float().mean())
    else:  # the step loss, plus the goal term at every trained step
        row, s = out.step_mask.nonzero().unbind(1)
        context = model.encode(PlannerInputs.from_tensordict(td)).select(row)
        prefix = td[PLAN_TARGET][row].masked_fill(torch.arange(5) > s[:, None], -1)
        step = model.step(context, prefix)
        steps = step_loss(
            "cmtp", step.node_logits, step.stop_logit, td[PLAN_TARGET][row, s], out.target[row, s]
        )
        goals = near_goal_loss(step.goal_logits, near[row])
        torch.testing.assert_close(out.loss, steps.value() + 0.5 * goals)
    # Only the goal node near its goal: the last-node loss of the paper's GNN baseline.
    td.set(keys.EXPERT_GOAL_NODES, torch.nn.functional.one_hot(goal, near.shape[1]).bool())
    last = build_planner(cpu_config(variant=variant, **extra), seed=0).eval()
    same = last.forward_teacher_forced(td).loss
    torch.testing.assert_close(model.forward_teacher_forced(td).loss, same)
    td.set(keys.EXPERT_GOAL_NODES, near & (torch.arange(near.shape[1]) != goal[:, None]))
    with pytest.raises(ValueError, match="goal_nodes.*last one included"):
        model.forward_teacher_forced(td)
    with pytest.raises(KeyError, match="goal_nodes"):
        model.forward_teacher_forced(td.exclude(keys.EXPERT_GOAL_NODES))


def with_next_hops(td: TensorDict) -> TensorDict:
    """The batch with ("expert", "next_hop") from fewest-hop paths over its valid edges."""
    mask = td[keys.MAP_NODE_MASK]
    b, n = mask.shape
    hops = torch.full((b, n, n), -1, dtype=torch.int64)
    for i in range(b):
        graph = nx.DiGraph(valid_edges(td, i))
        graph.add_nodes_from(range(int(mask[i].sum())))
        for a, paths in nx.all_pairs_shortest_path(graph):
            for j, nodes in paths.items():
                hops[i, a, j] = nodes[1] if len(nodes) > 1 else j
    return td.set(keys.EXPERT_NEXT_HOP, hops)


@pytest.mark.parametrize(
    ("variant", "actions"), [(v, "sampled") for v in CMTP_VARIANTS] + [("cmtp", "greedy")]
)
def test_recovery_steps_train_the_experts_action_after_the_models_own_mistakes(
    variant, actions
) -> None:
    td, _, near = with_goal_nodes(with_next_hops(random_batch(5, b=6, pad=2)))
    base = build_planner(cpu_config(variant=variant), seed=0).train()
    recovery = {"recovery_loss_weight": 0.7, "recovery_actions": actions}
    model = build_planner(cpu_config(variant=variant, **recovery), seed=0).train()
    model.load_state_dict(base.state_dict())  # recovery steps add no weights
    deviate = torch.rand(6, 5, generator=torch.Generator().manual_seed(0))
    out = model.forward_teacher_forced(td, deviate=deviate)
    plain = base.forward_teacher_forced(td)
    # By hand: each trained step's action drawn by inverse CDF, the mistakes' expert targets.
    path, hops, n = td[PLAN_TARGET], td[keys.EXPERT_NEXT_HOP], near.shape[1]
    row, s = plain.step_mask.nonzero().unbind(1)
    stop = None if plain.stop_logit is None else plain.stop_logit[row, s]
    probs = action_log_probs(variant, plain.node_logits[row, s], stop, path[row, s]).exp()
    greedy = choose_actions(variant, plain.node_logits[row, s], stop, path[row, s])
    goal = path[row, (path >= 0).sum(1)[row] - 1]
    prefixes, targets, rows = [], [], []
    for k in range(len(row)):
        cdf = probs[k].cumsum(0)
        action = int((cdf <= deviate[row[k], s[k]] * cdf[-1]).sum())
        action = int(greedy[k]) if actions == "greedy" else action
        if action >= n or action == int(plain.target[row[k], s[k]]):
            continue
        expert = n if near[row[k], action] else int(hops[row[k], action, goal[k]])
        if variant == "cmtp_ns" and expert == n:
            continue
        prefix = path[row[k], : s[k] + 1].tolist() + [action]
        prefixes.append(prefix + [-1] * (6 - len(prefix)))
        targets.append(expert)
        rows.append(int(row[k]))
    assert out.recovery_steps == len(rows) > 0
    context = base.encode(PlannerInputs.from_tensordict(td)).select(torch.tensor(rows))
    rec = base.step(context, torch.tensor(prefixes))
    last = torch.tensor([p[max(i for i, v in enumerate(p) if v >= 0)] for p in prefixes])
    terms = step_loss(variant, rec.node_logits, rec.stop_logit, last, torch.tensor(targets))
    torch.testing.assert_close(out.loss, plain.loss + 0.7 * terms.value())
    torch.testing.assert_close(out.accuracy, plain.accuracy)  # read on the path's steps only
    # Evaluation mode trains no recovery steps; they need the next hops and the goal nodes.
    evaluated = [
        build_planner(cpu_config(variant=variant, **extra), seed=0).eval()
        for extra in ({}, recovery)
    ]
    losses = [m.forward_teacher_forced(td).loss for m in evaluated]
    torch.testing.assert_close(losses[1], losses[0])
    with pytest.raises(KeyError, match="next_hop"):
        model.forward_teacher_forced(td.exclude(keys.EXPERT_NEXT_HOP))
    with pytest.raises(KeyError, match="goal_nodes"):
        model.forward_teacher_forced(td.exclude(keys.EXPERT_GOAL_NODES))


def test_bce_loss_is_half_node_ce_half_stop_bce() -> None:
    node_logits = torch.tensor([[2.0, 0.0, -1.0], [0.5, 1.5, 0.0], [0.0, 0.0, 3.0]])
    stop_logit = torch.tensor([-1.0, 0.5, 2.0])
    target = torch.tensor([0, 1, 3])  # node, node, stop (N = 3)
    loss = step_loss(
        "cmtp_bce", node_logits, stop_logit, torch.zeros(3, dtype=torch.long), target
    ).value()
    ce = torch.nn.functional.cross_entropy(node_logits[:2], target[:2])
    bce = torch.nn.functional.binary_cross_entropy_with_logits(
        stop_logit, torch.tensor([0.0, 0.0, 1.0])
    )
    torch.testing.assert_close(loss, 0.5 * ce + 0.5 * bce)


@dataclass
class _Variant:
    variant: str


class ScriptedPlanner:
    """Stands in for CMTP in decoding: walks node k -> k + 1 and signals stop after `stop_at`
    nodes (high [STOP] logit, a repeated node for cmtp_r, nothing for cmtp_ns)."""

    def __init__(self, variant: str, n: int, stop_at: int) -> None:
        self.config, self.n, self.stop_at = _Variant(variant), n, stop_at
        self.calls = 0

    def step(self, context, prefix: torch.Tensor) -> StepOutput:
        self.calls += 1
        k = prefix.shape[0]
        last = prefix[:, -1]
        stopping = torch.full((k,), prefix.shape[1] >= self.stop_at) & (context.flag < 1)
        choice = torch.where(
            stopping & (self.config.variant == "cmtp_r"), last, (last + 1) % self.n
        )
        logits = torch.zeros(k, self.n).scatter(1, choice[:, None], 5.0)
        stop = torch.where(stopping, 10.0, -10.0)
        has_stop = self.config.variant in ("cmtp", "cmtp_bce")
        return StepOutput(logits, stop if has_stop else None, None)


@dataclass
class FlagContext:
    """A scripted context: one float flag per sample (flag 1 = never stop)."""

    flag: torch.Tensor

    def select(self, rows: torch.Tensor) -> FlagContext:
        return FlagContext(self.flag[rows])


@pytest.mark.parametrize(
    ("variant", "expect_len"), [("cmtp", 3), ("cmtp_bce", 3), ("cmtp_r", 3), ("cmtp_ns", 21)]
)
def test_greedy_decoding_stops_per_variant(variant: str, expect_len: int) -> None:
    model = ScriptedPlanner(variant, n=30, stop_at=3)
    context = FlagContext(torch.tensor([0.0, 1.0]))  # sample 1 never stops
    plan, length = greedy_decode(model, context, torch.tensor([4, 7]), max_steps=20)
    assert length.tolist() == [expect_len, 21]
    assert plan[0, :expect_len].tolist() == [4 + i for i in range(expect_len)]
    assert (plan[0, expect_len:] == -1).all()
    assert plan[1].tolist() == [(7 + i) % 30 for i in range(21)]
    assert model.calls == 20


def test_connect_hops_joins_off_edge_hops_along_the_edges() -> None:
    # 0 -> 1 -> 2 -> 3 and 4 -> 0; node 5 has no edges.
    edges = torch.tensor([[[0, 1], [1, 2], [2, 3], [4, 0], [9, 9]]])
    mask = torch.tensor([[True, True, True, True, False]])
    cases = [  # (plan, max_steps, expected)
        ([0, 1, 2], 5, [0, 1, 2]),  # on the edges: unchanged
        ([0, 3], 5, [0, 1, 2, 3]),  # one hop becomes three
        ([4, 2, 3], 3, [4, 0, 1, 2]),  # cut to max_steps + 1 nodes
        ([0, 5, 3], 5, [0, 5, 3]),  # no path: the hops stay
        ([3, 0, 0], 5, [3, 0]),  # no path back to 0 (kept); the repeated node dropped
    ]
    for nodes, max_steps, expect in cases:
        plan = torch.full((1, max_steps + 1), -1)
        plan[0, : len(nodes)] = torch.tensor(nodes[: max_steps + 1])
        length = torch.tensor([min(len(nodes), max_steps + 1)])
        out, n = connect_hops(plan, length, edges, mask, max_steps)
        assert out[0, : int(n[0])].tolist() == expect and (out[0, int(n[0]) :] == -1).all()


def test_cmtp_connected_plans_follow_edges_from_the_same_start() -> None:
    td = random_batch(12, b=6)
    torch.manual_seed(0)
    model = build_planner(cpu_config(variant="cmtp_ns", connect_hops=True)).eval()
    plan, length = model.plan(PlannerInputs.from_tensordict(td))
    for i in range(plan.shape[0]):
        edges = {tuple(e) for e in valid_edges(td, i)}
        nodes = plan[i, : int(length[i])].tolist()
        assert nodes[0] == int(td[PLAN_START][i])
        assert all((a, b) in edges for a, b in zip(nodes[:-1], nodes[1:], strict=True)), nodes


def test_beam_search_finds_a_likelier_plan_than_greedy() -> None:
    class TwoWay:
        """From 0: node 1 (p ~ 0.5) or node 2 (p ~ 0.4); after 1 everything is uniform, after 2
        STOP is nearly certain. Greedy takes 1; a beam of 2 finds [0, 2]."""

        config = _Variant("cmtp")

        def step(self, context, prefix: torch.Tensor) -> StepOutput:
            k = prefix.shape[0]
            logits = torch.full((k, 6), -30.0)
            stop = torch.full((k,), -30.0)
            for i, last in enumerate(prefix[:, -1].tolist()):
                if last == 0:
                    logits[i, 1], logits[i, 2], stop[i] = 0.0, -0.22, -1.6
                elif last == 1:
                    logits[i], stop[i] = 0.0, 0.0
                else:
                    stop[i] = 10.0
            return StepOutput(logits, stop, None)

    context = FlagContext(torch.zeros(1))
    start = torch.tensor([0])
    greedy, _ = greedy_decode(TwoWay(), context, start, max_steps=5)
    beam, length = beam_search(TwoWay(), context, start, max_steps=5, beam_width=2)
    assert greedy[0, :2].tolist() == [0, 1]
    assert beam[0].tolist()[:3] == [0, 2, -1] and length.tolist() == [2]


@pytest.mark.parametrize("variant", CMTP_VARIANTS)
def test_real_models_decode_valid_plans(variant: str) -> None:
    td = random_batch(9)
    model = build_planner(cpu_config(variant=variant, neighbours_only=True)).eval()
    inputs = PlannerInputs.from_tensordict(td)
    for beam in (1, 3):
        plan, length = model.plan(inputs, max_steps=6, beam_width=beam)
        assert plan.shape == (4, 7)
        if variant == "cmtp_ns":
            assert (length == 7).all()
        for i in range(4):
            nodes = plan[i, : length[i]].tolist()
            edges = set(map(tuple, valid_edges(td, i)))
            assert nodes[0] == int(td[PLAN_START][i])
            assert all((a, b) in edges for a, b in pairs(nodes))  # no repeats either


def test_gnn_baseline_plans_shortest_paths_to_its_goal() -> None:
    td = random_batch(10, b=6, n_max=9)
    model = build_planner(cpu_config(variant="gnn")).eval()
    inputs = PlannerInputs.from_tensordict(td)
    logits = model(inputs)
    plan, length = model.plan(inputs)
    for i in range(6):
        nodes = plan[i, : length[i]].tolist()
        graph = nx.DiGraph(valid_edges(td, i))
        assert nodes[0] == int(inputs.start[i])
        assert nodes[-1] == int(logits[i].argmax())  # every node of a ring is reachable
        assert all(graph.has_edge(a, b) for a, b in pairs(nodes))
        assert len(nodes) - 1 == nx.shortest_path_length(graph, nodes[0], nodes[-1])


def test_cmtp_with_a_gnn_baselines_encoders_encodes_the_map_as_the_baseline() -> None:
    td = random_batch(11, b=5, n_max=8)
    inputs = PlannerInputs.from_tensordict(td)
    baseline = build_planner(cpu_config(variant="gnn"), seed=0)
    cmtp = build_planner(cpu_config(instruction_global=True, start_marker=True), seed=1)
    cmtp.load_encoders(baseline.state_dict(), "baseline.pt")
    baseline.eval(), cmtp.eval()
    lang = baseline.language(inputs.tokens, inputs.token_mask)
    nodes = baseline.gnn(
        *graph_args(td),
        global_feat=baseline.to_global(mean_pool(lang, inputs.token_mask)),
        node_offset=inputs.is_start()[..., None] * baseline.start_embed,
    )
    context = cmtp.encode(inputs)
    torch.testing.assert_close(context.nodes, nodes)
    torch.testing.assert_close(context.lang, lang)
    # The start marker moves the start node's encoding: a CMTP without it encodes otherwise.
    unmarked = build_planner(cpu_config(instruction_global=True), seed=1).eval()
    unmarked.load_state_dict(
        {k: v for k, v in cmtp.state_dict().items() if k != "start_embed"}, strict=True
    )
    assert not torch.allclose(unmarked.encode(inputs).nodes, nodes)
    # Frozen, the encoders take no gradient and keep BatchNorm in eval mode when training.
    cmtp.freeze_encoders()
    cmtp.train()
    assert not cmtp.gnn.training and not cmtp.language.training and cmtp.map_encoder.training
    trainable = {n for n, p in cmtp.named_parameters() if p.requires_grad}
    assert trainable and not any(n.split(".")[0] in ENCODER_PARTS for n in trainable)


def test_a_goal_prior_from_a_gnn_baseline_starts_the_goal_head_at_the_baselines_goal() -> None:
    td = random_batch(12, b=5, n_max=8)
    inputs = PlannerInputs.from_tensordict(td)
    baseline = build_planner(cpu_config(variant="gnn"), seed=0).eval()
    config = cpu_config(
        instruction_global=True, start_marker=True, goal_loss_weight=0.5, goal_prior=True
    )
    cmtp = build_planner(config, seed=1).eval()
    cmtp.load_encoders(baseline.state_dict(), "baseline.pt")
    goal = cmtp.step(cmtp.encode(inputs), inputs.start[:, None]).goal_logits
    torch.testing.assert_close(goal, baseline(inputs))
    cmtp.freeze_encoders()
    assert not cmtp.goal_prior.weight.requires_grad and cmtp.goal_head.weight.requires_grad
    # Trained, the goal head corrects the prior: the goal moves off the baseline's.
    with torch.no_grad():
        cmtp.goal_head.bias.fill_(0.0), cmtp.goal_head.weight.normal_()
    assert not torch.allclose(
        cmtp.step(cmtp.encode(inputs), inputs.start[:, None]).goal_logits, goal
    )


def test_goal_decoding_plans_shortest_paths_to_the_goal_heads_node() -> None:
    td = random_batch(10, b=6, n_max=9)
    model = build_planner(cpu_config(goal_loss_weight=1.0, goal_decoding=True)).eval()
    inputs = PlannerInputs.from_tensordict(td)
    goal = model.step(model.encode(inputs), inputs.start[:, None]).goal_logits.argmax(1)
    plan, length = model.plan(inputs)
    for i in range(6):
        nodes = plan[i, : length[i]].tolist()
        graph = nx.DiGraph(valid_edges(td, i))
        assert nodes[0] == int(inputs.start[i]) and nodes[-1] == int(goal[i])
        assert len(nodes) - 1 == nx.shortest_path_length(graph, nodes[0], nodes[-1])
    stepwise = replace(model.config, goal_decoding=False)
    model.config = stepwise  # the same weights decoded step by step: other plans
    assert not torch.equal(model.plan(inputs)[0], plan)


def _path_score(model, context, goal_lp, i, nodes) -> float:
    """Goal head's log-probability of the path's end plus the step model's of every hop and
    of stopping there, one forward per prefix of the one sample."""
    row = torch.tensor([i])
    score = float(goal_lp[i, nodes[-1]])
    n = goal_lp.shape[1]
    for t in range(1, len(nodes) + 1):
        prefix = torch.tensor([nodes[:t]])
        out = model.step(context.select(row), prefix)
        lp = action_log_probs("cmtp", out.node_logits, out.stop_logit, prefix[:, -1])[0]
        score += float(lp[nodes[t] if t < len(nodes) else n])
    return score


@torch.no_grad()
def test_goal_candidates_plan_the_best_path_by_both_heads() -> None:
    td = random_batch(10, b=6, n_max=9)
    config = cpu_config(goal_loss_weight=1.0, goal_decoding=True)
    model = build_planner(config).eval()
    inputs = PlannerInputs.from_tensordict(td)
    context = model.encode(inputs)
    goal_lp = torch.log_softmax(model.step(context, inputs.start[:, None]).goal_logits, 1)
    plain = model.plan(inputs)
    model.config = replace(config, goal_candidates=1)
    assert all(torch.equal(a, b) for a, b in zip(model.plan(inputs), plain, strict=True))
    model.config = replace(config, goal_candidates=4)
    plan, length = model.plan(inputs)
    assert not torch.equal(plan, plain[0])  # both heads choose other goals than one alone
    for i in range(6):
        graph = nx.DiGraph(valid_edges(td, i))
        start = int(inputs.start[i])
        real = goal_lp[i].isfinite().nonzero().squeeze(1)  # every node of a ring is reachable
        best = real[goal_lp[i, real].topk(min(4, len(real))).indices].tolist()
        scores = {
            g: _path_score(model, context, goal_lp, i, nx.shortest_path(graph, start, g))
            for g in best
        }
        nodes = plan[i, : length[i]].tolist()
        assert nodes == nx.shortest_path(graph, start, nodes[-1])
        assert nodes[-1] == max(scores, key=scores.get)
    with pytest.raises(ValueError, match="goal_candidates=3"):
        cpu_config(goal_loss_weight=1.0, goal_candidates=3)


@torch.no_grad()
def test_goal_replan_takes_one_edge_at_a_time_towards_the_goal_heads_node() -> None:
    td = random_batch(10, b=6, n_max=9)
    config = cpu_config(goal_loss_weight=1.0, goal_decoding=True, goal_replan=True)
    model = build_planner(config).eval()
    inputs = PlannerInputs.from_tensordict(td)
    context = model.encode(inputs)
    plan, length = model.plan(inputs)
    for i in range(6):
        graph = nx.DiGraph(valid_edges(td, i))
        nodes = plan[i, : length[i]].tolist()
        assert nodes[0] == int(inputs.start[i]) and len(set(nodes)) == len(nodes)
        for t in range(1, len(nodes) + 1):  # every ring node is reachable from every other
            logits = model.step(context.select(torch.tensor([i])), torch.tensor([nodes[:t]]))
            goal = int(logits.goal_logits[0].argmax())
            if t < len(nodes):
                assert nodes[t] == nx.shortest_path(graph, nodes[t - 1], goal)[1]
            elif len(nodes) <= model.config.max_steps:  # it stopped: there, or a revisit
                assert goal == nodes[-1] or nx.shortest_path(graph, nodes[-1], goal)[1] in nodes
    assert (length > 2).any()  # the goal moves: plans of several hops
    with pytest.raises(ValueError, match="goal_replan=True: .* goal_decoding=True"):
        cpu_config(goal_loss_weight=1.0, goal_replan=True)


# --- attention, parameters, determinism -----------------------------------------------------


def test_first_cross_layer_attention_is_returned() -> None:
    td = random_batch(11)
    model = build_planner(cpu_config()).eval()
    inputs = PlannerInputs.from_tensordict(td)
    out = model(inputs, td[PLAN_TARGET][:, :1], return_attention=True)
    b, n = inputs.node_mask.shape
    attn = out.attention  # [B, heads, N + STOP, L]
    assert attn.shape == (b, 4, n + 1, inputs.tokens.shape[1])
    torch.testing.assert_close(attn.sum(-1), torch.ones(b, 4, n + 1))
    assert (attn.permute(0, 3, 1, 2)[~inputs.token_mask] == 0).all()  # padded tokens
    assert model(inputs, td[PLAN_TARGET][:, :1]).attention is None


def test_plan_order_reaches_the_map_tokens() -> None:
    """The trajectory position embeddings tell [0, 1] from [1, 0]."""
    td = random_batch(11)
    model = build_planner(cpu_config()).eval()
    inputs = PlannerInputs.from_tensordict(td)
    a = model(inputs, torch.tensor([[0, 1]]).expand(4, 2)).node_logits
    b = model(inputs, torch.tensor([[1, 0]]).expand(4, 2)).node_logits
    assert not torch.allclose(a, b)


def test_param_groups_skip_biases_and_norm_weights() -> None:
    model = build_planner(cpu_config())
    decay, no_decay = param_groups(model, 0.01)
    decayed = {id(p) for p in decay["params"]}
    kept = {id(p) for p in no_decay["params"]}
    assert len(decayed) + len(kept) == len(list(model.parameters())) and not decayed & kept
    for module in model.modules():
        if isinstance(module, (torch.nn.LayerNorm, torch.nn.BatchNorm1d)):
            assert {id(module.weight), id(module.bias)} <= kept
        elif isinstance(module, torch.nn.Linear):
            assert id(module.weight) in decayed and id(module.bias) in kept
        elif isinstance(module, torch.nn.Embedding):
            assert id(module.weight) in decayed
    assert id(model.stop_token) in decayed
    assert decay["weight_decay"] == 0.01 and no_decay["weight_decay"] == 0.0


def test_build_is_deterministic_and_leaves_global_rng() -> None:
    torch.manual_seed(123)
    before = torch.rand(1)
    torch.manual_seed(123)
    a = build_planner(cpu_config(), seed=5)
    assert torch.rand(1) == before
    b, c = build_planner(cpu_config(), seed=5), build_planner(cpu_config(), seed=6)
    sa, sb, sc = a.state_dict(), b.state_dict(), c.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert not all(torch.equal(sa[k], sc[k]) for k in sa)
    assert isinstance(a, CMTP) and isinstance(build_planner(cpu_config(variant="gnn")), GNNPlanner)


# --- training -------------------------------------------------------------------------------


def rule_dataset(n_graphs: int = 8) -> TensorDict:
    """Paths set by the instruction: token 1 + k means "walk k steps clockwise" (k = 1..3),
    token 10 + k "walk k steps anticlockwise"; the start comes from the seed."""
    td = random_batch(12, b=n_graphs, n_max=8, l_max=6, t_max=4)
    rng = np.random.default_rng(13)
    n = td[keys.MAP_NODE_MASK].sum(1)
    path = torch.full((n_graphs, 4), -1)
    tokens = torch.zeros_like(td[keys.INSTR_TOKENS])
    for i in range(n_graphs):
        k, clockwise = int(rng.integers(1, 4)), bool(rng.integers(0, 2))
        s = int(td[PLAN_START][i])
        path[i, : k + 1] = torch.tensor(
            [(s + (j if clockwise else -j)) % int(n[i]) for j in range(k + 1)]
        )
        tokens[i, :2] = torch.tensor([(1 if clockwise else 10) + k, 20 + s])
    td[PLAN_TARGET] = path
    td[keys.INSTR_TOKENS] = tokens
    td[keys.INSTR_MASK] = tokens > 0
    return td


@pytest.mark.parametrize(
    ("variant", "extra"), [(v, {}) for v in CMTP_VARIANTS] + [("cmtp", {"goal_loss_weight": 1.0})]
)
def test_cmtp_overfits_a_tiny_dataset(variant: str, extra: dict) -> None:
    """About 30-40 AdamW steps (~2 s) reach 100 % teacher-forced accuracy; 300 are allowed."""
    td = rule_dataset()
    model = build_planner(cpu_config(variant=variant, **extra), seed=0)
    opt = torch.optim.AdamW(param_groups(model, 0.01), lr=1e-3)
    for it in range(300):
        model.train()
        loss = model.forward_teacher_forced(td).loss
        opt.zero_grad()
        loss.backward()
        opt.step()
        if it % 10 == 9:  # judged in eval mode: BatchNorm running statistics, no dropout
            with torch.no_grad():
                final = model.eval().forward_teacher_forced(td)
            if final.accuracy == 1.0:
                break
    assert final.accuracy == 1.0, f"teacher-forced accuracy {final.accuracy:.2f} after {it} steps"
    plan, length = model.plan(PlannerInputs.from_tensordict(td))
    path = td[PLAN_TARGET]
    for i, t in enumerate((path >= 0).sum(1).tolist()):
        assert plan[i, :t].tolist() == path[i, :t].tolist()
        assert length[i] == (21 if variant == "cmtp_ns" else t)


def test_paper_preset_runs_on_a_tiny_graph() -> None:
    cfg = PlannerConfig.preset("paper", vocab_size=100, node_feat_dim=F_DIM, max_instr_len=16)
    model = build_planner(cfg).eval()
    n_params = sum(p.numel() for p in model.parameters())
    assert 150e6 < n_params < 400e6, n_params
    td = random_batch(14, b=2, n_max=5, l_max=6, t_max=3)
    with torch.no_grad():
        out = model.forward_teacher_forced(td)
    assert out.node_logits.shape[-1] == 5 and torch.isfinite(out.loss)


@pytest.mark.parametrize("variant", ["cmtp", "cmtp_ns"])
def test_sampled_prefixes_are_a_subset_of_the_exact_steps(variant: str) -> None:
    td = random_batch(8, t_max=5)
    model = build_planner(cpu_config(variant=variant)).eval()
    exact = model.forward_teacher_forced(td)
    torch.manual_seed(0)
    sampled = model.forward_teacher_forced(td, prefixes=2)
    assert (sampled.step_mask <= exact.step_mask).all()
    assert sampled.step_mask.sum(1).tolist() == exact.step_mask.sum(1).clamp(max=2).tolist()
    rows, steps = sampled.step_mask.nonzero().unbind(1)
    torch.testing.assert_close(sampled.node_logits[rows, steps], exact.node_logits[rows, steps])
    assert torch.equal(sampled.target[rows, steps], exact.target[rows, steps])
    # As many prefixes as the longest path: every step, as without sampling.
    all_steps = model.forward_teacher_forced(td, prefixes=exact.step_mask.shape[1])
    assert torch.equal(all_steps.step_mask, exact.step_mask)
    torch.testing.assert_close(all_steps.loss, exact.loss)


def test_the_lowest_step_key_is_always_trained() -> None:
    # What PlannerTrainConfig.prefix_first relies on: a key below every uniform draw puts a
    # path's first step among its sampled ones, whatever the other keys.
    td = random_batch(8, b=6, t_max=5)
    model = build_planner(cpu_config()).eval()
    exact = model.forward_teacher_forced(td)
    draw = torch.rand(6, 5, generator=torch.Generator().manual_seed(0))
    draw[:, 0] = -1.0
    sampled = model.forward_teacher_forced(td, prefixes=2, draw=draw)
    assert sampled.step_mask[:, 0].all()
    assert sampled.step_mask.sum(1).tolist() == exact.step_mask.sum(1).clamp(max=2).tolist()


def test_fused_attention_is_multihead_attention() -> None:
    from torch import nn

    from topovln.modules.planner.transformer import Attention

    torch.manual_seed(0)
    reference = nn.MultiheadAttention(32, 4, batch_first=True).eval()
    attention = Attention(32, 4, dropout=0.0).eval()
    attention.load_state_dict(reference.state_dict())  # a checkpoint of either loads in both
    x, context = torch.randn(3, 5, 32), torch.randn(3, 7, 32)
    mask = torch.ones(3, 7, dtype=torch.bool)
    mask[0, 4:], mask[2, 1:] = False, False
    for ctx, m in ((context, mask), (x, mask[:, :5])):
        want, want_w = reference(
            x, ctx, ctx, key_padding_mask=~m, need_weights=True, average_attn_weights=False
        )
        got, got_w = attention(x, ctx, m, need_weights=True)
        torch.testing.assert_close(got, want, atol=1e-6, rtol=1e-5)
        torch.testing.assert_close(got_w, want_w, atol=1e-6, rtol=1e-5)
        torch.testing.assert_close(attention(x, ctx, m)[0], want, atol=1e-6, rtol=1e-5)

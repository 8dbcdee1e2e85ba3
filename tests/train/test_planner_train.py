"""Planner training on a synthetic dataset folder: batching, skipping, the loop, checkpoints,
exact resume, export."""

from __future__ import annotations

from dataclasses import replace

import networkx as nx
import numpy as np
import pytest
import torch

from topovln import keys
from topovln.data.episode import heading_from_steps
from topovln.devices import weights_digest
from topovln.jobs.planner import open_dataset
from topovln.modules.features import build_extractor
from topovln.modules.planner import PLAN_START, PLAN_TARGET
from topovln.modules.planner.checkpoint import (
    load_planner,
    read_planner_checkpoint,
    save_planner_checkpoint,
)
from topovln.train.planner import PlannerTrainConfig, plan_outcomes, train_planner, warmup_linear
from topovln.train.planner_data import (
    PlannerData,
    episode_samples,
    load_planner_data,
    map_kinds,
)
from topovln.train.planner_synthetic import synthetic_config, tiny_planner, write_synthetic_dataset
from topovln.world import scene_id


@pytest.fixture(scope="module")
def dataset(synthetic_planner_dataset):
    return synthetic_planner_dataset("planner-data", seed=0)


@pytest.fixture
def train_config(planner_train_config):
    """train_config(dataset, **overrides): the shared synthetic settings with a tiny planner."""

    def make(dataset, **overrides) -> PlannerTrainConfig:
        return planner_train_config(dataset, **{"planner": tiny_planner(), **overrides})

    return make


def test_batches_pad_maps_tokens_and_paths(dataset, train_config):
    cfg = train_config(dataset)
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    extractor = build_extractor(cfg.features)
    data = load_planner_data(
        source, "train", ("ag", "predefined"), extractor, cfg.features.cache_dir, max_tokens=10
    )
    rows, batch = next(data.batches(5))
    assert batch.batch_size == (5,) and rows.tolist() == [0, 1, 2, 3, 4]
    for i, row in enumerate(rows):
        sample, topo = data.samples[row], data.topo(row)
        n, e = topo.num_nodes, len(topo.edges)
        assert batch[keys.MAP_NODE_MASK][i].sum() == n and batch[keys.MAP_EDGE_MASK][i].sum() == e
        torch.testing.assert_close(batch[keys.MAP_EDGE_INDEX][i, :e], torch.as_tensor(topo.edges))
        path = batch[PLAN_TARGET][i]
        assert path[: len(sample.path)].tolist() == list(sample.path)
        assert (path[len(sample.path) :] == -1).all() and batch[PLAN_START][i] == sample.path[0]
        assert batch[keys.INSTR_MASK][i].sum() == len(sample.tokens) <= 10
        assert batch[keys.MAP_NODE_FEAT].shape[-1] == extractor.dim
    assert batch[keys.EPISODE_ID].tolist() == [data.samples[r].episode.episode_id for r in rows]
    # A shuffled pass covers every sample once; a lone last sample joins the batch before.
    seen = [r for rows, _ in data.batches(len(data) - 1, np.random.default_rng(0)) for r in rows]
    assert sorted(seen) == list(range(len(data)))
    assert len(list(data.batches(len(data) - 1))) == 1
    # Bucketed: still every sample once, the same batches for the same seed, less padding.
    bucketed = [r for r, _ in data.batches(4, np.random.default_rng(1), pool=4)]
    again = [r for r, _ in data.batches(4, np.random.default_rng(1), pool=4)]
    plain = [r for r, _ in data.batches(4, np.random.default_rng(1))]
    assert sorted(np.concatenate(bucketed).tolist()) == list(range(len(data)))
    assert all(np.array_equal(a, b) for a, b in zip(bucketed, again, strict=True))
    assert data.pad_fraction(bucketed) <= data.pad_fraction(plain)
    assert data.pad_fraction([np.array([0])]) == 0.0


def test_start_frame_edge_categories_turn_with_each_episodes_start_heading(dataset, train_config):
    cfg = train_config(dataset)
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    extractor = build_extractor(cfg.features)
    args = (source, "train", ("ag",), extractor, cfg.features.cache_dir, 10)
    world = load_planner_data(*args)
    assert load_planner_data(*args, edge_frame="start").edge_frame == "start"
    # The synthetic episodes all start facing +x; turn them every way.
    turned = [
        replace(x, episode=replace(x.episode, start_heading=heading_from_steps(5 * i)))
        for i, x in enumerate(world.samples)
    ]
    start = PlannerData(turned, world.maps, world.grids, edge_frame="start")
    world = PlannerData(turned, world.maps, world.grids)
    rows = np.arange(len(start))
    w, s = world.collate(rows), start.collate(rows)
    for i in rows:
        topo, heading = start.topo(i), start.samples[i].episode.start_heading
        e = len(topo.edges)
        assert w[keys.MAP_EDGE_CAT][i, :e].tolist() == topo.edge_cat.tolist()
        assert s[keys.MAP_EDGE_CAT][i, :e].tolist() == topo.edge_categories(heading).tolist()
    assert not torch.equal(w[keys.MAP_EDGE_CAT], s[keys.MAP_EDGE_CAT])
    for key in (keys.MAP_NODE_FEAT, keys.MAP_EDGE_INDEX, PLAN_TARGET):  # only the frame differs
        assert torch.equal(w[key], s[key])
    with pytest.raises(ValueError, match="edge_frame='north'"):
        load_planner_data(*args, edge_frame="north")


def test_label_features_read_each_maps_house(dataset, train_config):
    from topovln.world.house import ROOM_TYPES

    cfg = train_config(dataset)
    features = replace(cfg.features, backbone="labels")
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    data = load_planner_data(
        source, "val_unseen", ("ag",), build_extractor(features), features.cache_dir, 10
    )
    for (scene, _), tensors in data.maps.items():
        topo, house = tensors.topo, source.house(scene)
        rooms = tensors.node_feat[:, : len(ROOM_TYPES)]
        for node, room_id in enumerate(topo.rooms):
            if room_id < 0:
                assert rooms[node].sum() == 0
            else:
                assert rooms[node].argmax() == ROOM_TYPES.index(house.room(room_id).type)


def test_discarded_and_too_long_paths_are_skipped_per_kind(dataset):
    source = open_dataset(dataset / "data", dataset / "maps")
    episodes = source.episodes("train")
    kinds = ("ag", "predefined")
    _, before = episode_samples(episodes, kinds, 200)
    i, ep = next(
        (i, e) for i, e in enumerate(episodes) if all(e.node_path(k) is not None for k in kinds)
    )
    episodes[i] = replace(ep, node_paths={**ep.node_paths, "predefined": None})
    samples, skipped = episode_samples(episodes, kinds, 200, max_path_nodes=3)
    assert [s.kind for s in samples if s.episode.episode_id == ep.episode_id] in ([], ["ag"])
    assert skipped["discarded_predefined"] == before.get("discarded_predefined", 0) + 1
    assert all(len(s.path) <= 3 for s in samples) and skipped.get("too_long_ag", 0) > 0
    assert map_kinds("both") == kinds
    with pytest.raises(ValueError, match="map_kind='r2r'"):
        map_kinds("r2r")


def test_goal_distances_and_plan_outcomes(dataset, train_config):
    cfg = train_config(dataset)
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    data = load_planner_data(
        source,
        "val_seen",
        ("ag",),
        build_extractor(cfg.features),
        cfg.features.cache_dir,
        max_tokens=50,
    )
    sample, topo = data.samples[0], data.topo(0)
    grid = source.grid(sample.episode.scene_id)
    goal = np.asarray(sample.episode.goal_position)
    nodes = list(sample.path)
    expected = [grid.geodesic_distance(topo.positions[n], goal) for n in nodes]
    np.testing.assert_allclose(data.goal_distance(0, nodes), expected)
    every = np.arange(topo.num_nodes)  # a "plan" through every node: all sides of the radius
    screened, exact = data.plan_goal_distances(0, every), data.goal_distance(0, every)
    radius = sample.episode.goal_radius
    assert ((screened < radius) == (exact < radius)).all() and screened[-1] == exact[-1]
    assert (exact < radius).any() and (exact >= radius).any()
    plans = [np.array(s.path) for s in data.samples]  # the ground truth ends at the goal
    out = plan_outcomes(data, plans)
    assert out["sr"].mean() == 1.0 and out["os"].mean() == 1.0 and out["ne"].max() < 0.5
    starts = [p[:1] for p in plans]
    far = plan_outcomes(data, starts)
    assert (far["sr"] <= far["os"]).all()
    np.testing.assert_allclose(
        far["ne"],
        [
            d.goal_distance(i, p)[-1]
            for i, p, d in zip(range(len(data)), starts, [data] * len(data), strict=True)
        ],
    )


def test_goal_nodes_are_the_nodes_a_plan_may_end_at_and_succeed(dataset, train_config):
    cfg = train_config(dataset)
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    args = (source, "val_seen", ("ag", "predefined"), build_extractor(cfg.features))
    data = load_planner_data(*args, cfg.features.cache_dir, max_tokens=50, goal_nodes=True)
    sizes = []
    for row, sample in enumerate(data.samples):
        topo, radius = data.topo(row), sample.episode.goal_radius
        field = data.plan_goal_distances(row, np.arange(topo.num_nodes))  # SR's distances
        near = data.goal_nodes[row].numpy()
        assert near[sample.path[-1]] and ((field < radius) | ~near).all()
        goal = np.asarray(sample.episode.goal_position)  # the field shared by the goal's samples
        alone = data.grids[sample.episode.scene_id].near_distances(goal, topo.positions, radius)
        assert (near == ((alone < radius) | (np.arange(topo.num_nodes) == sample.path[-1]))).all()
        # the grid distance runs at most 8 % long: every node well inside the radius is in
        assert near[field < radius / 1.08 - 0.1].all()
        sizes.append(near.sum())
    assert max(sizes) > 1
    goals = {(s.episode.scene_id, s.episode.goal_position) for s in data.samples}
    assert len(goals) < len(data)  # map kinds share their goal's field
    rows, batch = next(data.batches(4))
    marked = batch[keys.EXPERT_GOAL_NODES]
    assert marked.dtype == torch.bool and not (marked & ~batch[keys.MAP_NODE_MASK]).any()
    for i, row in enumerate(rows):
        assert marked[i, : data.topo(row).num_nodes].tolist() == data.goal_nodes[row].tolist()
    plain = load_planner_data(*args, cfg.features.cache_dir, max_tokens=50)
    assert plain.goal_nodes is None and keys.EXPERT_GOAL_NODES not in plain.collate([0]).keys(True)


@pytest.mark.parametrize("extra", [{"variant": "gnn"}, {"goal_loss_weight": 0.5}])
def test_radius_goal_target_trains_on_the_nodes_near_each_goal(
    dataset, train_config, tmp_path, extra
):
    planner = tiny_planner(goal_target="radius", **extra)
    cfg = train_config(dataset, planner=planner, epochs=1, export=str(tmp_path / "model.pt"))
    summary = train_planner(cfg, open_dataset(cfg.dataset, cfg.maps_cache), tmp_path, seed=0)
    assert np.isfinite(summary["final_train_loss"]) and np.isfinite(summary["final_val_loss"])
    assert load_planner(tmp_path / "model.pt")[1].goal_target == "radius"


def test_next_hops_are_the_first_steps_of_the_maps_shortest_paths(dataset, train_config):
    cfg = train_config(dataset)
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    args = (source, "train", ("ag", "predefined"), build_extractor(cfg.features))
    data = load_planner_data(*args, cfg.features.cache_dir, max_tokens=50, next_hops=True)
    for key, table in data.next_hops.items():
        topo = data.maps[key].topo
        graph = topo.graph()
        for i in range(0, topo.num_nodes, 3):
            lengths = nx.single_source_dijkstra_path_length(graph, i, weight="length")
            for j in range(topo.num_nodes):
                hop = int(table[i, j])
                if j not in lengths:
                    assert hop == -1
                elif i == j:
                    assert hop == j
                else:  # one edge on, then a shortest path: the length of one from i
                    edge = graph.edges[i, hop]["length"]
                    rest = nx.dijkstra_path_length(graph, hop, j, weight="length")
                    assert edge + rest == pytest.approx(lengths[j], abs=1e-9)
    rows, batch = next(data.batches(4))
    hops = batch[keys.EXPERT_NEXT_HOP]
    assert hops.dtype == torch.int64 and hops.shape[1] == hops.shape[2]
    for i, row in enumerate(rows):
        n = data.topo(row).num_nodes
        assert torch.equal(hops[i, :n, :n], data.next_hops[data.samples[row].map_key])
        assert (hops[i, n:] == -1).all() and (hops[i, :, n:] == -1).all()
    plain = load_planner_data(*args, cfg.features.cache_dir, max_tokens=50)
    assert plain.next_hops is None and keys.EXPERT_NEXT_HOP not in plain.collate([0]).keys(True)


def test_recovery_steps_train_and_report_their_share(dataset, train_config, tmp_path):
    planner = tiny_planner(recovery_loss_weight=1.0)
    cfg = train_config(dataset, planner=planner, epochs=1, map_kind="both")
    summary = train_planner(cfg, open_dataset(cfg.dataset, cfg.maps_cache), tmp_path, seed=0)
    state = read_planner_checkpoint(tmp_path / "checkpoints" / "last.pt")
    share = state["history"][-1]["train_recovery_share"]
    assert 0 < share <= 1 and np.isfinite(summary["final_train_loss"])


def test_warmup_linear_schedule():
    f = warmup_linear(4, 10)
    assert [round(f(s), 3) for s in range(11)] == [
        0.25,
        0.5,
        0.75,
        1.0,
        1.0,
        0.833,
        0.667,
        0.5,
        0.333,
        0.167,
        0.0,
    ]


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"map_kind": "r2r"}, "map_kind='r2r'"),
        ({"batch_size": 1}, "batch_size=1"),
        ({"select": "first"}, "select='first'"),
        ({"warmup_fraction": 1.0}, "warmup_fraction=1.0"),
        ({"prefixes_per_path": -1}, "prefixes_per_path=-1"),
        ({"prefix_first": True, "prefixes_per_path": 0}, "prefix_first=True"),
        ({"device": "gpu0"}, "device='gpu0'"),
    ],
)
def test_config_rejects_bad_values(dataset, train_config, overrides, message):
    with pytest.raises(ValueError, match=message):
        train_config(dataset, **overrides)


@pytest.mark.parametrize(
    ("variant", "extra"), [("cmtp", {}), ("gnn", {}), ("cmtp", {"recovery_loss_weight": 1.0})]
)
def test_training_checkpoints_and_exact_resume(dataset, train_config, tmp_path, variant, extra):
    cfg = train_config(
        dataset,
        planner=tiny_planner(variant=variant, **extra),
        epochs=3,
        map_kind="both",
        export=str(tmp_path / "export" / "model.pt"),
    )
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    logged = []
    torch.manual_seed(0)
    summary = train_planner(
        cfg, source, tmp_path / "full", seed=0, log=lambda m, s: logged.append((s, dict(m)))
    )
    ckpt = tmp_path / "full" / "checkpoints"
    assert (ckpt / "last.pt").is_file() and (ckpt / "best.pt").is_file()
    episodes = source.episodes("train")
    kept = sum(ep.node_path(k) is not None for ep in episodes for k in ("ag", "predefined"))
    assert summary["train_samples"] == kept > len(episodes) and summary["variant"] == variant
    assert np.isfinite(summary["final_train_loss"]) and 0 <= summary["final_val_sr"] <= 1
    per_kind = [summary[f"final_val_sr_{k}"] for k in ("ag", "predefined")]  # pooled: between
    assert min(per_kind) - 1e-9 <= summary["final_val_sr"] <= max(per_kind) + 1e-9
    assert any("epoch/val_accuracy" in m for _, m in logged)
    state = read_planner_checkpoint(ckpt / "last.pt")
    assert state["epoch"] == 2 and len(state["history"]) == 3
    model, pcfg, fcfg, meta = load_planner(tmp_path / "export" / "model.pt")
    assert pcfg.variant == variant and fcfg.backbone == "pixels" and meta["map_kind"] == "both"
    assert not model.training

    class Crash(Exception):
        pass

    epochs_done = []

    def crash_in_epoch_2(metrics, step):
        if "epoch/val_loss" in metrics:
            epochs_done.append(step)
        elif len(epochs_done) == 2:
            raise Crash  # in the first step of the third epoch, after epoch 2's checkpoint

    torch.manual_seed(0)
    with pytest.raises(Crash):
        train_planner(
            replace(cfg, export=None), source, tmp_path / "part", seed=0, log=crash_in_epoch_2
        )
    torch.manual_seed(123)  # resuming restores the RNG states; the global seed must not matter
    resumed = train_planner(
        replace(cfg, resume=str(tmp_path / "part/checkpoints/last.pt"), export=None),
        source,
        tmp_path / "resumed",
        seed=0,
    )
    a = read_planner_checkpoint(ckpt / "last.pt")
    b = read_planner_checkpoint(tmp_path / "resumed/checkpoints/last.pt")
    for name, value in a["model"].items():
        torch.testing.assert_close(b["model"][name], value, rtol=0, atol=0)
    # The digest names exactly those weights: equal for the resumed run, not for epoch 2's.
    assert weights_digest(a["model"]) == weights_digest(b["model"])
    epoch_2 = read_planner_checkpoint(tmp_path / "part/checkpoints/last.pt")["model"]
    assert weights_digest(epoch_2) != weights_digest(a["model"])
    chosen = read_planner_checkpoint(summary["checkpoint"])["model"]
    assert summary["weights_digest"] == weights_digest(chosen)
    assert a["history"][-1]["val_loss"] == b["history"][-1]["val_loss"]
    assert resumed["final_val_loss"] == summary["final_val_loss"]
    assert (tmp_path / "resumed/checkpoints/best.pt").is_file()
    with pytest.raises(ValueError, match="already finished epoch 2 of epochs=3"):
        train_planner(replace(cfg, resume=str(ckpt / "last.pt")), source, tmp_path / "x", seed=0)
    other = replace(
        cfg, planner=tiny_planner(variant=variant, d_ff=32, **extra), resume=str(ckpt / "last.pt")
    )
    with pytest.raises(ValueError, match="another planner config"):
        train_planner(other, source, tmp_path / "bad", seed=0)


def test_init_fine_tunes_a_checkpoints_weights_on_one_map_kind(dataset, train_config, tmp_path):
    cfg = train_config(dataset, epochs=1, map_kind="both")
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    train_planner(cfg, source, tmp_path / "base", seed=0)
    base = tmp_path / "base/checkpoints/last.pt"
    start = read_planner_checkpoint(base)["model"]
    # lr so small that a step cannot move a weight: the fine-tune ends where its init began
    # (batch norm's running statistics, which follow the data, aside)
    start = {n: v for n, v in start.items() if "running_" not in n and "num_batches" not in n}
    tiny_lr = replace(cfg, map_kind="ag", lr=1e-20)
    summary = train_planner(replace(tiny_lr, init=str(base)), source, tmp_path / "tuned", seed=1)
    tuned = read_planner_checkpoint(tmp_path / "tuned/checkpoints/last.pt")
    assert summary["init"] == str(base) and summary["map_kind"] == "ag"
    assert tuned["epoch"] == 0 and len(tuned["history"]) == 1  # fresh epochs and history
    for name, value in start.items():
        torch.testing.assert_close(tuned["model"][name], value)
    fresh = read_planner_checkpoint(
        train_planner(tiny_lr, source, tmp_path / "fresh", seed=1)["checkpoint"]
    )["model"]
    assert any(not torch.equal(fresh[n], v) for n, v in start.items())
    # A file written before a planner setting existed was trained at its default: accepted.
    old = read_planner_checkpoint(base)
    del old["planner_config"]["goal_loss_weight"]
    save_planner_checkpoint(tmp_path / "old.pt", old)
    train_planner(replace(tiny_lr, init=str(tmp_path / "old.pt")), source, tmp_path / "old", seed=1)
    with pytest.raises(ValueError, match="init=.* and resume=.*give one of them"):
        replace(cfg, init=str(base), resume=str(base))
    other = replace(cfg, planner=tiny_planner(d_ff=32), init=str(base))
    with pytest.raises(ValueError, match="another planner config"):
        train_planner(other, source, tmp_path / "bad", seed=0)
    # Another dataset's vocabulary numbers the words otherwise: its embeddings would misread.
    foreign = read_planner_checkpoint(base)
    foreign["vocab_digest"] = "0123456789abcdef"
    save_planner_checkpoint(tmp_path / "foreign.pt", foreign)
    with pytest.raises(ValueError, match=r"another vocabulary \(digest 0123456789abcdef\)"):
        train_planner(
            replace(tiny_lr, init=str(tmp_path / "foreign.pt")), source, tmp_path / "f", 1
        )


def test_init_encoders_start_cmtp_from_a_gnn_baseline_and_can_freeze_them(
    dataset, train_config, tmp_path
):
    cfg = train_config(dataset, epochs=1, map_kind="both")
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    gnn = replace(cfg, planner=tiny_planner(variant="gnn"))
    base = train_planner(gnn, source, tmp_path / "gnn", seed=0)["checkpoint"]
    baseline = read_planner_checkpoint(base)["model"]
    shared = {n: v for n, v in baseline.items() if n.split(".")[0] != "head"}
    assert any(n.startswith("gnn.") for n in shared) and "start_embed" in shared
    planner = tiny_planner(instruction_global=True, start_marker=True)
    prior = replace(planner, goal_loss_weight=0.5, goal_prior=True)
    frozen = replace(cfg, planner=prior, init_encoders=base, freeze_encoders=True)
    summary = train_planner(frozen, source, tmp_path / "frozen", seed=1)
    assert summary["init_encoders"] == base and summary["freeze_encoders"]
    after = read_planner_checkpoint(summary["checkpoint"])["model"]
    for name, value in shared.items():  # the baseline's weights and BatchNorm statistics, kept
        torch.testing.assert_close(after[name], value)
    for name in ("weight", "bias"):  # the goal prior is the baseline's goal head, kept
        torch.testing.assert_close(after[f"goal_prior.{name}"], baseline[f"head.{name}"])
    # Fine-tuned from them: they move; started afresh: they are not the baseline's.
    tuned = train_planner(replace(frozen, freeze_encoders=False), source, tmp_path / "t", seed=1)
    moved = read_planner_checkpoint(tuned["checkpoint"])["model"]
    fresh = read_planner_checkpoint(
        train_planner(replace(cfg, planner=planner), source, tmp_path / "f", seed=1)["checkpoint"]
    )["model"]
    weights = [n for n in shared if "running_" not in n and "num_batches" not in n]
    assert any(not torch.equal(moved[n], shared[n]) for n in weights)
    assert all(not torch.equal(fresh[n], shared[n]) for n in weights if n.endswith("weight"))
    # Errors name what does not fit.
    with pytest.raises(ValueError, match="instruction_global=true and planner.start_marker"):
        train_planner(replace(frozen, planner=tiny_planner()), source, tmp_path / "x", seed=1)
    with pytest.raises(ValueError, match=r"its 'gnn' does not fit"):
        wide = tiny_planner(instruction_global=True, start_marker=True, gnn_hidden=24)
        train_planner(replace(frozen, planner=wide), source, tmp_path / "y", seed=1)
    with pytest.raises(ValueError, match="read edges in the 'world' frame, this planner in"):
        turned = replace(frozen.planner, edge_frame="start")
        train_planner(replace(frozen, planner=turned), source, tmp_path / "z", seed=1)
    with pytest.raises(ValueError, match="needs a GNN baseline checkpoint, got 'cmtp'"):
        train_planner(replace(frozen, init_encoders=summary["checkpoint"]), source, tmp_path, 1)
    with pytest.raises(ValueError, match="freeze_encoders=True: .*give init_encoders"):
        replace(cfg, freeze_encoders=True)
    with pytest.raises(ValueError, match="init_encoders=.*variant='gnn'"):
        replace(gnn, init_encoders=base)


def test_train_houses_keeps_the_first_houses_for_training_and_val_seen(train_config, tmp_path):
    write_synthetic_dataset(
        tmp_path / "data", tmp_path / "maps", synthetic_config(train_houses=2), seed=0
    )
    cfg = train_config(tmp_path, epochs=1, map_kind="ag", train_houses=1, val_split="val_seen")
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    houses = sorted({ep.scene_id for ep in source.episodes("train")})
    assert len(houses) == 2
    summary = train_planner(cfg, source, tmp_path / "run", seed=0)
    for split, key in (("train", "train_samples"), ("val_seen", "val_samples")):
        kept = [ep for ep in source.episodes(split) if ep.scene_id == houses[0]]
        assert 0 < summary[key] == sum(ep.node_path("ag") is not None for ep in kept)
    assert summary["train_houses"] == 1
    with pytest.raises(ValueError, match="train_houses=3: .* has 2 train houses"):
        train_planner(replace(cfg, train_houses=3), source, tmp_path / "bad", seed=0)


def test_encoder_dataset_names_the_dataset_the_node_encoder_belongs_to(
    dataset, train_config, tmp_path, monkeypatch
):
    import topovln.train.planner as planner_train

    other = tmp_path / "other"
    write_synthetic_dataset(other / "data", other / "maps", synthetic_config(), seed=1)
    given = []
    real = planner_train.node_extractor

    def recording(config, source, seed, log):
        given.append(str(source.root))
        return real(config, source, seed, log)

    monkeypatch.setattr(planner_train, "node_extractor", recording)
    cfg = train_config(dataset, epochs=1, map_kind="ag")
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    summary = train_planner(cfg, source, tmp_path / "own", seed=0)
    assert given == [cfg.dataset] and summary["encoder_dataset"] == cfg.dataset
    cfg = replace(cfg, encoder_dataset=str(other / "data"))
    summary = train_planner(cfg, source, tmp_path / "theirs", seed=0)
    assert given[1] == str(other / "data") == summary["encoder_dataset"]
    assert summary["train_samples"] > 0  # trained on `dataset`'s episodes all the same


def test_the_node_encoder_can_pretrain_on_houses_of_its_own(dataset, train_config, tmp_path):
    from topovln.modules.features import check_pretrained_for
    from topovln.train.planner import encoder_house_seeds, pretrain_node_encoder, pretrained_on

    cfg = train_config(dataset)
    features = replace(
        cfg.features,
        backbone="pretrained",
        encoder_path=str(tmp_path / "enc.pt"),
        **dict(feat_dim=16, conv_channels=(8, 16), conv_kernels=(3, 3), conv_strides=(1, 1)),
        epochs=1,
        extra_views_per_house=3,
        dataset_houses=False,
        encoder_houses=2,
    )
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    splits = ("train", "val_unseen", "test")
    dataset_seeds = {s for split in splits for s in source.config.house_seeds(split)}
    assert len(set(encoder_house_seeds(source, 2))) == 2
    assert not set(encoder_house_seeds(source, 2)) & dataset_seeds
    metrics = pretrain_node_encoder(source, features, seed=0)
    val_nodes = sum(
        m.num_nodes
        for s in source.config.house_seeds("val_unseen")
        for m in source.maps(scene_id(s)).values()
    )
    assert metrics["train_views"] == 2 * 3 and metrics["val_views"] == val_nodes
    check_pretrained_for(features.encoder_path, features, pretrained_on(source))
    with pytest.raises(ValueError, match="encoder_houses"):
        check_pretrained_for(
            features.encoder_path, replace(features, encoder_houses=3), pretrained_on(source)
        )


@pytest.mark.parametrize(("variant", "dropout"), [("cmtp", 0.0), ("gnn", 0.1)])
def test_a_checkpoint_inside_an_epoch_resumes_exactly(
    dataset, train_config, tmp_path, variant, dropout
):
    # cmtp draws its plan steps from the numpy RNG every step; the GNN's dropout the torch one
    cfg = train_config(
        dataset,
        planner=tiny_planner(variant=variant, dropout=dropout),
        batch_size=4,
        checkpoint_every=2,
    )
    source = open_dataset(cfg.dataset, cfg.maps_cache)
    steps = []
    torch.manual_seed(0)
    summary = train_planner(
        cfg,
        source,
        tmp_path / "full",
        seed=0,
        log=lambda m, s: steps.append(s) if "train/loss" in m else None,
    )
    per_epoch = len(steps) // cfg.epochs
    assert per_epoch >= 4

    class Crash(Exception):
        pass

    def crash(metrics, step):
        if "train/loss" in metrics and step == per_epoch + 3:  # after epoch 1's step-2 checkpoint
            raise Crash

    torch.manual_seed(0)
    with pytest.raises(Crash):
        train_planner(cfg, source, tmp_path / "part", seed=0, log=crash)
    partial = read_planner_checkpoint(tmp_path / "part/checkpoints/last.pt")
    assert partial["epoch"] == 1 and partial["in_epoch"]["step"] == 2
    assert len(partial["history"]) == 1  # epoch 0's validation, none of epoch 1's yet
    resumed_steps = []
    torch.manual_seed(123)
    resumed = train_planner(
        replace(cfg, resume=str(tmp_path / "part/checkpoints/last.pt")),
        source,
        tmp_path / "resumed",
        seed=0,
        log=lambda m, s: resumed_steps.append(s) if "train/loss" in m else None,
    )
    assert resumed_steps[0] == per_epoch + 3  # on from the checkpoint's step
    assert resumed["weights_digest"] == summary["weights_digest"]
    assert resumed["final_train_loss"] == summary["final_train_loss"]
    assert resumed["final_val_loss"] == summary["final_val_loss"]
    with pytest.raises(ValueError, match="stopped at step 2 of an epoch of .* batches"):
        train_planner(
            replace(cfg, batch_size=8, resume=str(tmp_path / "part/checkpoints/last.pt")),
            source,
            tmp_path / "other",
            seed=0,
        )

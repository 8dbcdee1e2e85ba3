"""Node features: config, encoder, free labels, pretraining, extractors, the per-map cache."""

from __future__ import annotations

import builtins
from dataclasses import replace

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from topovln import keys
from topovln.maps import TopoMap
from topovln.modules.features import (
    OBJECT_NAMES,
    FeatureConfig,
    NodeFeatureModule,
    PanoramaFeatureNet,
    PixelsExtractor,
    Views,
    build_extractor,
    check_pretrained_for,
    label_metrics,
    load_encoder,
    map_features,
    pretrain_encoder,
    render_views,
    save_encoder,
)
from topovln.modules.features.cache import feature_cache_path
from topovln.modules.features.labels import NO_ROOM, room_labels, visible_objects
from topovln.world import generate_house
from topovln.world.house import ROOM_TYPES, SEMANTIC_DOOR, SEMANTIC_WALL, category_id

H, W = 16, 48


def tiny_config(tmp_path, **overrides) -> FeatureConfig:
    base = dict(
        feat_dim=16,
        conv_channels=(8, 16),
        conv_kernels=(3, 3),
        conv_strides=(1, 1),
        encoder_path=str(tmp_path / "enc.pt"),
        cache_dir=str(tmp_path / "feat"),
        epochs=12,
        batch_size=16,
        lr=5e-3,
    )
    return FeatureConfig.preset("cpu", **{**base, **overrides})


def synthetic_views(n: int, seed: int) -> Views:
    """Room = the colour channel that dominates; objects 0 / 1 / 2 = a white band / a black band
    / a near-depth band, each present at random (slower to learn than the room)."""
    rng = np.random.default_rng(seed)
    room = rng.integers(0, 3, n)
    rgb = rng.integers(60, 120, (n, H, W, 3)).astype(np.uint8)
    rgb[np.arange(n), :, :, room] += 100
    depth = rng.uniform(4.0, 8.0, (n, H, W, 1)).astype(np.float32)
    objects = np.zeros((n, len(OBJECT_NAMES)), bool)
    objects[:, :3] = rng.random((n, 3)) < 0.5
    rgb[objects[:, 0], 2:5] = 255
    rgb[objects[:, 1], 8:11] = 0
    depth[objects[:, 2], 12:15] = 0.3
    room[:3] = NO_ROOM  # outside every room: ignored by the room loss
    return Views(rgb, depth, room.astype(np.int64), objects)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"backbone": "resnet"}, "backbone='resnet'"),
        ({"conv_kernels": (3,)}, "conv_kernels=\\(3,\\)"),
        ({"pixels_size": (4,)}, "pixels_size"),
        ({"min_object_fraction": 0.0}, "min_object_fraction=0.0"),
        ({"torchvision_arch": "vgg16"}, "torchvision_arch='vgg16'"),
        ({"encoder_output": "logits"}, "encoder_output=.logits."),
        ({"dataset_houses": False}, "dataset_houses=False"),
        ({"encoder_houses": -1}, "encoder_houses=-1"),
    ],
)
def test_config_rejects_bad_values(overrides, message):
    with pytest.raises(ValueError, match=message):
        FeatureConfig.preset("cpu", **overrides)
    assert FeatureConfig.preset("paper").feat_dim == 1024


def test_encoder_shapes_and_circular_roll_invariance(tmp_path):
    net = PanoramaFeatureNet(tiny_config(tmp_path), len(ROOM_TYPES), len(OBJECT_NAMES)).eval()
    x = torch.rand(2, 3, H, W, 4)
    z, rooms, objects = net(x)
    assert z.shape == (2, 3, 16) and rooms.shape == (2, 3, 9) and objects.shape == (2, 3, 25)
    # Total stride 4 (two 2x2 pools): rolling by 4 columns only rolls the feature maps.
    torch.testing.assert_close(net.embed(x), net.embed(torch.roll(x, 4, dims=-2)))
    with pytest.raises(ValueError, match="expected panoramas"):
        net.embed(torch.rand(2, H, W, 3))


def test_labels_from_semantic_ids_and_rooms():
    sem = np.zeros((2, 10, 10), np.int16)
    sem[0, :2] = category_id("sofa")  # 20 % of the pixels
    sem[0, 5, 5] = category_id("tv")  # 1 %
    sem[1, :, :5] = SEMANTIC_WALL
    sem[1, 0, 0] = SEMANTIC_DOOR
    vis = visible_objects(sem, 0.05)
    names = [[OBJECT_NAMES[j] for j in np.flatnonzero(row)] for row in vis]
    assert names == [["sofa"], []]
    assert [OBJECT_NAMES[j] for j in np.flatnonzero(visible_objects(sem, 0.01)[1])] == ["door"]
    house = generate_house(3)
    room = house.rooms[1]
    labels = room_labels(house, np.array([room.center, (-50.0, -50.0)]))
    assert labels.tolist() == [ROOM_TYPES.index(room.type), NO_ROOM]


def test_pretraining_learns_free_labels_and_is_deterministic(tmp_path):
    cfg = tiny_config(tmp_path)
    train, val = synthetic_views(96, 0), synthetic_views(32, 1)
    logged = []
    result = pretrain_encoder(cfg, train, val, seed=0, log=lambda m, e: logged.append(m))
    assert len(logged) == cfg.epochs and logged[-1]["train/loss"] < logged[0]["train/loss"]
    assert result.metrics["val/room_accuracy"] > 0.9
    assert logged[-1]["val/loss"] < 0.5 * logged[0]["val/loss"]
    again = pretrain_encoder(cfg, train, val, seed=0)
    for a, b in zip(
        result.model.state_dict().values(), again.model.state_dict().values(), strict=True
    ):
        torch.testing.assert_close(a, b)
    path = save_encoder(cfg.encoder_path, result)
    net, meta = load_encoder(path, cfg)
    assert not any(p.requires_grad for p in net.parameters()) and not net.training
    assert meta["metrics"] == result.metrics
    assert label_metrics(net, val, cfg) == pytest.approx(
        {k.removeprefix("val/"): v for k, v in result.metrics.items() if k.startswith("val/")}
    )
    with pytest.raises(ValueError, match="architecture differs.*feat_dim"):
        load_encoder(path, replace(cfg, feat_dim=32))
    with pytest.raises(FileNotFoundError, match="features_pretrain"):
        load_encoder(tmp_path / "none.pt", cfg)


def test_extractors_and_their_digests(tmp_path):
    cfg = tiny_config(tmp_path)
    save_encoder(
        cfg.encoder_path,
        pretrain_encoder(replace(cfg, epochs=1), synthetic_views(8, 0), None, seed=0),
    )
    pano = torch.rand(2, 5, H, W, 4)
    pretrained = build_extractor(cfg)
    assert pretrained(pano).shape == (2, 5, 16)
    digest = pretrained.digest
    save_encoder(
        cfg.encoder_path,
        pretrain_encoder(replace(cfg, epochs=1), synthetic_views(8, 1), None, seed=1),
    )
    assert build_extractor(cfg).digest != digest  # another encoder file, another cache key
    pixels = build_extractor(replace(cfg, backbone="pixels", pixels_size=(2, 4)))
    assert isinstance(pixels, PixelsExtractor) and pixels.dim == 32
    flat = pixels(pano[0, :1])[0].reshape(4, 2, 4)  # channels, rows, columns
    torch.testing.assert_close(flat[:, 0, 0], pano[0, 0, :8, :12].mean((0, 1)))


def test_an_encoder_file_from_other_views_or_settings_is_refused(tmp_path):
    cfg = tiny_config(tmp_path)
    result = pretrain_encoder(replace(cfg, epochs=1), synthetic_views(8, 0), None, seed=0)
    ours = {"dataset": "data/a", "dataset_config": "0123"}
    save_encoder(cfg.encoder_path, result, ours)
    with pytest.raises(ValueError, match="pretrained with other settings.*'epochs': \\(1, 12\\)"):
        check_pretrained_for(cfg.encoder_path, cfg, ours)
    check_pretrained_for(cfg.encoder_path, replace(cfg, epochs=1), ours)  # the same: accepted
    other = {"dataset": "data/b", "dataset_config": "4567"}
    with pytest.raises(
        ValueError, match="pretrained on .*data/a.*, not .*data/b.*pretrain it again"
    ):
        check_pretrained_for(cfg.encoder_path, replace(cfg, epochs=1), other)
    save_encoder(cfg.encoder_path, result)  # an older file: nothing recorded
    with pytest.raises(ValueError, match="pretrained on unrecorded views"):
        check_pretrained_for(cfg.encoder_path, replace(cfg, epochs=1), ours)


def test_torchvision_backbone_names_what_is_missing(tmp_path, monkeypatch):
    real_import = builtins.__import__

    def no_torchvision(name, *args, **kwargs):
        if name.startswith("torchvision"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_torchvision)
    cfg = tiny_config(tmp_path, backbone="torchvision", torchvision_weights="r152.pt")
    with pytest.raises(ImportError, match="pip install torchvision"):
        build_extractor(cfg)


def _topo(tmp_path, seed: int) -> tuple[TopoMap, object]:
    import networkx as nx

    rng = np.random.default_rng(seed)
    g = nx.path_graph(4)
    for i in g.nodes:
        g.nodes[i]["pos"] = (float(i), 0.0)
    topo = TopoMap.from_graph(
        "ag",
        "house-0001",
        g,
        np.zeros(4, np.int64),
        rng.integers(0, 255, (4, H, W, 3), dtype=np.uint8),
        rng.uniform(0, 5, (4, H, W, 1)).astype(np.float32),
    )
    return topo, topo.save(tmp_path / "maps" / "ag.npz")


def test_map_features_are_cached_per_map_file_and_extractor(tmp_path):
    cfg = tiny_config(tmp_path, backbone="pixels")
    extractor = build_extractor(cfg)
    calls = []
    extractor.register_forward_hook(lambda *a: calls.append(1))
    topo, path = _topo(tmp_path, 0)
    first = map_features(topo, path, extractor, cfg.cache_dir)
    assert first.shape == (4, extractor.dim) and len(calls) == 1
    torch.testing.assert_close(map_features(topo, path, extractor, cfg.cache_dir), first)
    assert len(calls) == 1  # read back from disk
    before = feature_cache_path(topo, path, extractor, cfg.cache_dir)
    topo2, path2 = _topo(tmp_path, 1)  # the map file is rebuilt with other panoramas
    assert feature_cache_path(topo2, path2, extractor, cfg.cache_dir) != before
    assert not torch.equal(map_features(topo2, path2, extractor, cfg.cache_dir), first)
    td = TensorDict(
        {keys.MAP_NODE_PANO: torch.from_numpy(topo2.node_pano(cfg.depth_scale))[None]},
        batch_size=[1],
    )
    out = NodeFeatureModule(extractor)(td)
    torch.testing.assert_close(
        out[keys.MAP_NODE_FEAT][0], map_features(topo2, path2, extractor, cfg.cache_dir)
    )


@pytest.mark.slow
def test_semantic_render_labels_a_room_and_its_furniture():
    from topovln.sim import PanoramaConfig
    from topovln.world import NavGrid

    house = generate_house(3)
    room = house.rooms[0]
    point = NavGrid.from_house(house).snap(np.array(room.center))
    views = render_views(house, point[None], PanoramaConfig(height=16, width=48), 0.002)
    assert views.rgb.shape == (1, 16, 48, 3) and views.room[0] == ROOM_TYPES.index(room.type)
    seen = {OBJECT_NAMES[j] for j in np.flatnonzero(views.objects[0])}
    assert {f.category for f in house.furniture if f.room == room.id} <= seen


def test_label_features_are_the_simulators_labels_and_the_encoders_predictions_share_them(
    tmp_path,
):
    import networkx as nx

    from topovln.world import NavGrid

    house = generate_house(3)
    grid = NavGrid.from_house(house)
    g = nx.path_graph(2)
    for i, room in enumerate(house.rooms[:2]):
        g.nodes[i]["pos"] = tuple(grid.snap(np.array(room.center)))
    topo = TopoMap.from_graph(
        "ag",
        house.name,
        g,
        np.zeros(2, np.int64),
        np.zeros((2, H, W, 3), np.uint8),
        np.ones((2, H, W, 1), np.float32),
    )
    path = topo.save(tmp_path / "maps" / "ag.npz")
    cfg = tiny_config(tmp_path, backbone="labels")
    labels = build_extractor(cfg)
    feat = map_features(topo, path, labels, cfg.cache_dir, house)
    assert feat.shape == (2, len(ROOM_TYPES) + len(OBJECT_NAMES)) == (2, labels.dim)
    for i, room in enumerate(house.rooms[:2]):
        assert feat[i, : len(ROOM_TYPES)].argmax() == ROOM_TYPES.index(room.type)
        assert feat[i, : len(ROOM_TYPES)].sum() == 1
        seen = {OBJECT_NAMES[j] for j in np.flatnonzero(feat[i, len(ROOM_TYPES) :].numpy())}
        assert {f.category for f in house.furniture if f.room == room.id} <= seen
    with pytest.raises(ValueError, match="needs its procedural house"):
        labels.map_node_features(topo)
    with pytest.raises(ValueError, match="not panoramas"):
        labels(torch.rand(1, H, W, 4))
    # The encoder's predicted labels: probabilities in the same layout, another cache key.
    save_encoder(
        cfg.encoder_path,
        pretrain_encoder(replace(cfg, epochs=1), synthetic_views(8, 0), None, seed=0),
    )
    predicted = build_extractor(replace(cfg, backbone="pretrained", encoder_output="labels"))
    embedding = build_extractor(replace(cfg, backbone="pretrained"))
    out = predicted.map_node_features(topo)
    assert out.shape == feat.shape and predicted.digest == embedding.digest + "-labels"
    torch.testing.assert_close(out[:, : len(ROOM_TYPES)].sum(1), torch.ones(2))
    assert ((out >= 0) & (out <= 1)).all()

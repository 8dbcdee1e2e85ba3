import gzip

import networkx as nx
import numpy as np
import pytest

from topovln import keys
from topovln.maps.topomap import TopoMap


def _map():
    g = nx.Graph()
    for i, p in enumerate([(0.0, 0.0), (3.0, 0.0), (3.0, 6.0)]):
        g.add_node(i, pos=p)
    g.add_edges_from([(0, 1), (1, 2)])
    rgb = np.random.default_rng(0).integers(0, 255, (3, 4, 24, 3), dtype=np.uint8)
    depth = np.random.default_rng(1).random((3, 4, 24, 1), dtype=np.float32)
    return TopoMap.from_graph(
        "ag",
        "house-0001",
        g,
        np.array([0, 1, -1]),
        rgb,
        depth,
        trajectories=[np.zeros((5, 2)), np.ones((3, 2))],
        meta={"seed": 4},
    )


def test_from_graph_lists_both_directions_with_categories():
    topo = _map()
    assert topo.num_nodes == 3
    assert {tuple(e) for e in topo.edges} == {(0, 1), (1, 0), (1, 2), (2, 1)}
    cat = dict(zip(map(tuple, topo.edges), topo.edge_cat, strict=True))
    assert cat[(0, 1)] == 0 * 3 + 1  # east, 3 m
    assert cat[(1, 0)] == 4 * 3 + 1  # west, 3 m
    assert cat[(1, 2)] == 2 * 3 + 2  # north, 6 m
    assert sorted(topo.neighbours(1)) == [0, 2]
    assert topo.nearest_node([2.6, 0.5]) == 1
    # Read from an agent facing north: east is on its right, west on its left, north ahead.
    assert topo.edge_categories().tolist() == topo.edge_cat.tolist()
    north = dict(zip(map(tuple, topo.edges), topo.edge_categories(np.pi / 2), strict=True))
    assert (north[(0, 1)], north[(1, 0)], north[(1, 2)]) == (6 * 3 + 1, 2 * 3 + 1, 0 * 3 + 2)


def test_save_load_round_trip(tmp_path):
    topo = _map()
    path = topo.save(tmp_path / "m" / "ag.npz")
    back = TopoMap.load(path)
    for name in ("positions", "rooms", "rgb", "depth", "edges", "edge_cat"):
        np.testing.assert_array_equal(getattr(back, name), getattr(topo, name))
    assert back.kind == "ag" and back.scene_id == "house-0001" and back.meta == {"seed": 4}
    assert [len(t) for t in back.trajectories] == [5, 3]
    assert not list(path.parent.glob(".*"))  # no temporary file left behind


def test_tensordict_export():
    td = _map().to_tensordict()
    assert td[keys.MAP_EDGE_INDEX].shape == (4, 2)
    assert td[keys.MAP_NODE_MASK].all()
    assert _map().node_pano().shape == (3, 4, 24, 4)


def test_corrupt_files_name_the_problem(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(gzip.compress(b"not a map"))
    with pytest.raises(ValueError, match="bad.npz: not a topovln map file"):
        TopoMap.load(bad)
    path = _map().save(tmp_path / "ok.npz")
    data = dict(np.load(path))
    data.pop("edge_cat")
    np.savez(tmp_path / "missing.npz", **data)
    with pytest.raises(ValueError, match="missing.npz: missing array 'edge_cat'"):
        TopoMap.load(tmp_path / "missing.npz")
    data = dict(np.load(path))
    data["edges"] = data["edges"].astype(np.float32)
    np.savez(tmp_path / "dtype.npz", **data)
    with pytest.raises(ValueError, match="array 'edges' is float32"):
        TopoMap.load(tmp_path / "dtype.npz")
    with pytest.raises(FileNotFoundError, match="no such map file"):
        TopoMap.load(tmp_path / "absent.npz")

"""The topological map: nodes (position, room, RGB-D panorama in the fixed global orientation)
and directed edges with their category.

On-disk format (one ``.npz`` file, written atomically): arrays ``positions`` float64 [N, 2]
(world x, y), ``rooms`` int64 [N] (room id, -1 outside every room), ``rgb`` uint8 [N, H, W, 3],
``depth`` float32 [N, H, W, 1] (metres), ``edges`` int64 [E, 2] (source, target; both directions
of every connection are listed), ``edge_cat`` int64 [E] (0..23, see
:func:`topovln.maps.reachability.edge_category`), ``trajectories`` float64 [M, 2] with
``trajectory_ends`` int64 [K] (the exploration trajectories, concatenated; empty for designer
graphs) and ``meta`` (a JSON string: kind, scene, format version, build inputs).

Example:
    >>> topo = TopoMap.load("cache/maps/house-0003/ag.npz")
    >>> td = topo.to_tensordict()          # ("map", ...) keys for the planner
    >>> topo.nearest_node([1.0, 2.0])
"""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import networkx as nx
import numpy as np
import torch
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path
from tensordict import TensorDict

from topovln import keys
from topovln.io import atomic_write_bytes
from topovln.maps.reachability import edge_category

FORMAT_VERSION = 1
MAP_KINDS = ("ag", "predefined")
# Frames a map's edge directions can be read in (`TopoMap.edge_categories`): "world", the map's
# fixed global orientation (the stored ``edge_cat``, the paper's), or "start", the episode's
# start heading (the agent knows its heading, so "turn left" meets the edges to its left).
EDGE_FRAMES = ("world", "start")
_ARRAYS = {
    "positions": (np.float64, 2),
    "rooms": (np.int64, 1),
    "rgb": (np.uint8, 4),
    "depth": (np.float32, 4),
    "edges": (np.int64, 2),
    "edge_cat": (np.int64, 1),
    "trajectories": (np.float64, 2),
    "trajectory_ends": (np.int64, 1),
}


@dataclass
class TopoMap:
    kind: str
    scene_id: str
    positions: np.ndarray
    rooms: np.ndarray
    rgb: np.ndarray
    depth: np.ndarray
    edges: np.ndarray
    edge_cat: np.ndarray
    trajectories: list[np.ndarray] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in MAP_KINDS:
            raise ValueError(f"TopoMap.kind={self.kind!r}: expected one of {MAP_KINDS}")
        n = len(self.positions)
        for name, arr in (("rooms", self.rooms), ("rgb", self.rgb), ("depth", self.depth)):
            if len(arr) != n:
                raise ValueError(f"TopoMap.{name}: {len(arr)} rows for {n} nodes")
        if len(self.edges) != len(self.edge_cat):
            raise ValueError(
                f"TopoMap: {len(self.edges)} edges but {len(self.edge_cat)} categories"
            )
        if len(self.edges) and (self.edges.min() < 0 or self.edges.max() >= n):
            raise ValueError(f"TopoMap.edges: node index out of range 0..{n - 1}")

    @property
    def num_nodes(self) -> int:
        return len(self.positions)

    @classmethod
    def from_graph(
        cls,
        kind: str,
        scene_id: str,
        graph: nx.Graph,
        rooms: np.ndarray,
        rgb: np.ndarray,
        depth: np.ndarray,
        trajectories: list[np.ndarray] | None = None,
        meta: dict[str, Any] | None = None,
    ) -> TopoMap:
        """Build from an undirected graph whose nodes carry ``pos``; nodes are renumbered 0..N-1
        in sorted order (rows of ``rooms``, ``rgb`` and ``depth`` follow that order)."""
        order = sorted(graph.nodes)
        index = {n: i for i, n in enumerate(order)}
        positions = np.array([graph.nodes[n]["pos"] for n in order], dtype=np.float64)
        pairs = sorted((index[a], index[b]) for a, b in graph.edges)
        edges = np.array([e for a, b in pairs for e in ((a, b), (b, a))], dtype=np.int64)
        edges = edges.reshape(-1, 2)
        cats = (
            edge_category(positions[edges[:, 0]], positions[edges[:, 1]])
            if len(edges)
            else np.zeros(0, dtype=np.int64)
        )
        return cls(
            kind,
            scene_id,
            positions,
            np.asarray(rooms, dtype=np.int64),
            rgb,
            depth,
            edges,
            cats.astype(np.int64),
            list(trajectories or []),
            dict(meta or {}),
        )

    def graph(self) -> nx.Graph:
        """Undirected networkx view (node attribute ``pos``; edge attribute ``length``)."""
        g = nx.Graph()
        for i, p in enumerate(self.positions):
            g.add_node(i, pos=tuple(p), room=int(self.rooms[i]))
        for a, b in self.edges:
            g.add_edge(
                int(a), int(b), length=float(np.linalg.norm(self.positions[a] - self.positions[b]))
            )
        return g

    def next_hops(self) -> np.ndarray:
        """int64 [N, N]: entry [i, j] is the node after i on a shortest path (by edge length,
        over the directed edges) from node i to node j; j at i == j, -1 where j is unreachable."""
        n = self.num_nodes
        a, b = self.edges.reshape(-1, 2).T
        length = np.maximum(np.linalg.norm(self.positions[a] - self.positions[b], axis=1), 1e-9)
        # Paths into each j are paths out of j over the reversed edges; the predecessor of i on
        # such a path from j is the node after i on the way to j.
        reverse = csr_matrix((length, (b, a)), shape=(n, n))
        _, pred = shortest_path(reverse, directed=True, return_predecessors=True)
        hops = pred.T.astype(np.int64)
        hops[hops < 0] = -1
        np.fill_diagonal(hops, np.arange(n))
        return hops

    def edge_categories(self, frame_yaw: float = 0.0) -> np.ndarray:
        """int64 [E]: the edges' categories with directions relative to yaw ``frame_yaw``
        (radians ccw from +x; 0 gives ``edge_cat``)."""
        if not len(self.edges):
            return np.zeros(0, dtype=np.int64)
        return edge_category(
            self.positions[self.edges[:, 0]], self.positions[self.edges[:, 1]], frame_yaw
        )

    def neighbours(self, node: int) -> np.ndarray:
        return self.edges[self.edges[:, 0] == node, 1]

    def nearest_node(self, xy: np.ndarray) -> int:
        """Index of the node closest (Euclidean) to ``xy``."""
        d = np.linalg.norm(self.positions - np.asarray(xy, dtype=np.float64)[None], axis=1)
        return int(np.argmin(d))

    def node_pano(
        self, depth_scale: float = 10.0, size: tuple[int, int] | None = None
    ) -> np.ndarray:
        """Float32 [N, H, W, 4]: RGB / 255 and depth / ``depth_scale`` (the controller input).

        ``size`` = (H, W) resizes the panoramas (area averaging when shrinking), so one stored
        map serves controllers of any panorama size; None keeps the stored size.
        """
        pano = np.concatenate(
            [self.rgb.astype(np.float32) / 255.0, self.depth.astype(np.float32) / depth_scale],
            axis=-1,
        )
        if size is None or tuple(size) == pano.shape[1:3]:
            return pano
        h, w = size
        shrink = h <= pano.shape[1] and w <= pano.shape[2]
        interp = cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
        out = np.empty((len(pano), h, w, 4), np.float32)
        for i, p in enumerate(pano):
            out[i] = cv2.resize(p, (w, h), interpolation=interp)
        return out

    def to_tensordict(self, node_feat: torch.Tensor | None = None) -> TensorDict:
        """The planner's ``("map", ...)`` entries (unbatched; stack or pad to batch)."""
        n, e = self.num_nodes, len(self.edges)
        td = TensorDict(
            {
                keys.MAP_EDGE_INDEX: torch.as_tensor(self.edges, dtype=torch.int64),
                keys.MAP_EDGE_CAT: torch.as_tensor(self.edge_cat, dtype=torch.int64),
                keys.MAP_NODE_MASK: torch.ones(n, dtype=torch.bool),
                keys.MAP_EDGE_MASK: torch.ones(e, dtype=torch.bool),
            },
            batch_size=[],
        )
        if node_feat is not None:
            if node_feat.shape[0] != n:
                raise ValueError(f"node_feat has {node_feat.shape[0]} rows for {n} nodes")
            td.set(keys.MAP_NODE_FEAT, node_feat)
        return td

    def save(self, path: str | os.PathLike) -> Path:
        """Write atomically (temporary file in the same folder, then rename)."""
        path = Path(path)
        ends = np.cumsum([len(t) for t in self.trajectories]).astype(np.int64)
        traj = np.concatenate(self.trajectories) if self.trajectories else np.zeros((0, 2))
        meta = dict(self.meta, kind=self.kind, scene_id=self.scene_id, format=FORMAT_VERSION)
        buf = io.BytesIO()
        np.savez_compressed(
            buf,
            positions=self.positions,
            rooms=self.rooms,
            rgb=self.rgb,
            depth=self.depth,
            edges=self.edges,
            edge_cat=self.edge_cat,
            trajectories=traj,
            trajectory_ends=ends,
            meta=np.array(json.dumps(meta, sort_keys=True)),
        )
        atomic_write_bytes(path, buf.getvalue())
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> TopoMap:
        """Read a map file; a missing array, a wrong dtype or shape raises ``ValueError`` naming
        the file and the array."""
        path = Path(path)
        try:
            data = np.load(path, allow_pickle=False)
        except FileNotFoundError:
            raise FileNotFoundError(f"{path}: no such map file") from None
        except Exception as e:  # zip / npy errors: a truncated or foreign file
            raise ValueError(f"{path}: not a topovln map file ({e})") from None
        with data:
            arrays = {}
            for name, (dtype, ndim) in _ARRAYS.items():
                if name not in data.files:
                    raise ValueError(f"{path}: missing array {name!r}")
                arr = data[name]
                if arr.ndim != ndim or arr.dtype != dtype:
                    raise ValueError(
                        f"{path}: array {name!r} is {arr.dtype}{list(arr.shape)}, expected "
                        f"{np.dtype(dtype)} with {ndim} dimensions"
                    )
                arrays[name] = arr
            if "meta" not in data.files:
                raise ValueError(f"{path}: missing array 'meta'")
            meta = json.loads(str(data["meta"]))
        if meta.get("format") != FORMAT_VERSION:
            raise ValueError(
                f"{path}: map format {meta.get('format')!r}, expected {FORMAT_VERSION}"
            )
        ends = arrays.pop("trajectory_ends")
        traj = arrays.pop("trajectories")
        trajectories = np.split(traj, ends[:-1]) if len(ends) else []
        kind, scene_id = meta.pop("kind"), meta.pop("scene_id")
        meta.pop("format")
        try:
            return cls(kind=kind, scene_id=scene_id, trajectories=trajectories, meta=meta, **arrays)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None

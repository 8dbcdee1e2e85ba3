"""Occupancy grid of a house and geodesics on it.

Cells lie on a world-anchored lattice: cell ``k`` along an axis covers ``[k * cell, (k + 1) *
cell)``, so any window of it (the generator checks one room at a time) agrees cell for cell with
the whole house's grid. A cell is occupied when a wall or furniture box overlaps it or it lies
outside every room; ``free`` marks cells whose centre is farther than ``agent_radius`` from every
occupied cell centre. Arrays are indexed ``[i, j]`` = ``[row along y, column along x]``.

Example:
    >>> import numpy as np
    >>> from topovln.world import generate_house, NavGrid
    >>> grid = NavGrid.from_house(generate_house(seed=0))
    >>> a, b = grid.sample_navigable(np.random.default_rng(0), 2)
    >>> grid.geodesic_distance(a, b) >= float(np.hypot(*(a - b)))
    True
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np
from scipy import ndimage
from skimage.graph import MCP_Geometric

from topovln.world.house import House

EIGHT = np.ones((3, 3), dtype=bool)  # 8-connectivity, as the geodesic search moves diagonally
_EPS = 1e-9

# distance_field values are raw 8-connected grid distances, at most 8 % longer than the
# geodesic; values within this slack and margin (metres) of a radius need the exact geodesic.
FIELD_SLACK, FIELD_MARGIN = 1.08, 0.1


def lattice_range(lo: float, hi: float, cell: float) -> tuple[int, int]:
    """Lattice indices ``[k0, k1)`` of the cells the open interval ``(lo, hi)`` overlaps."""
    return math.floor(lo / cell + _EPS), math.ceil(hi / cell - _EPS)


def rasterize(
    occ: np.ndarray, boxes: np.ndarray, k0: tuple[int, int], cell: float, value: bool = True
) -> None:
    """Set the cells of ``occ`` (a window whose cell [0, 0] is lattice cell ``k0`` = (kx, ky))
    overlapped by each box ``(x0, y0, x1, y1)`` to ``value``, in place."""
    ny, nx = occ.shape
    for x0, y0, x1, y1 in np.asarray(boxes, dtype=float).reshape(-1, 4):
        i0, i1 = lattice_range(y0, y1, cell)
        j0, j1 = lattice_range(x0, x1, cell)
        i0, i1 = max(i0 - k0[1], 0), min(i1 - k0[1], ny)
        j0, j1 = max(j0 - k0[0], 0), min(j1 - k0[0], nx)
        if i0 < i1 and j0 < j1:
            occ[i0:i1, j0:j1] = value


def inflate(occupied: np.ndarray, cell: float, agent_radius: float) -> np.ndarray:
    """Cells whose centre is farther than ``agent_radius`` from every occupied cell centre, less
    the slivers narrower than 3 cells (a morphological opening).

    Slivers are where two inflated obstacles almost touch: the free cells there form a chain one
    cell wide, often joined only diagonally. A grid search happily threads them, but an agent that
    moves 0.25 m at 15 degree headings never can, so they are not navigable space.
    """
    if not occupied.any():
        return np.ones_like(occupied)
    free = ndimage.distance_transform_edt(~occupied) * cell > agent_radius
    return ndimage.binary_opening(free, structure=EIGHT)


def house_boxes(house: House) -> tuple[np.ndarray, np.ndarray]:
    """``(inside, obstacles)``: room rectangles grown by half a wall (the house's footprint) and
    every wall and furniture footprint, each as (N, 4) arrays of (x0, y0, x1, y1)."""
    h = house.wall_thickness / 2
    inside = [(r.x0 - h, r.y0 - h, r.x1 + h, r.y1 + h) for r in house.rooms]
    walls = [(w.x - w.sx / 2, w.y - w.sy / 2, w.x + w.sx / 2, w.y + w.sy / 2) for w in house.walls]
    furniture = [f.footprint for f in house.furniture]
    return np.asarray(inside, dtype=float).reshape(-1, 4), np.asarray(
        walls + furniture, dtype=float
    ).reshape(-1, 4)


def occupancy(
    inside: np.ndarray,
    obstacles: np.ndarray,
    k0: tuple[int, int],
    shape: tuple[int, int],
    cell: float,
) -> np.ndarray:
    """Occupancy of the lattice window at ``k0`` of ``shape`` (ny, nx): outside ``inside`` or
    under an obstacle."""
    occ = np.ones(shape, dtype=bool)
    rasterize(occ, inside, k0, cell, value=False)
    rasterize(occ, obstacles, k0, cell, value=True)
    return occ


class NavGrid:
    """Where the centre of a disc-shaped agent may be, and geodesic distances between points.

    ``free[i, j]`` is True when the agent's centre may be at the centre of cell (i, j), whose world
    position is ``origin + (j, i) * cell``. Geodesics run on ``free`` with 8-connected moves.
    """

    def __init__(
        self,
        free: np.ndarray,
        origin: tuple[float, float],
        cell: float,
        agent_radius: float = 0.0,
        occupied: np.ndarray | None = None,
    ) -> None:
        free = np.asarray(free)
        if free.ndim != 2 or free.dtype != bool:
            raise ValueError(f"free must be a 2-D bool array, got {free.dtype} {free.shape}")
        if not cell > 0:
            raise ValueError(f"cell must be > 0 metres, got {cell}")
        if occupied is not None and occupied.shape != free.shape:
            raise ValueError(f"occupied has shape {occupied.shape}, free {free.shape}")
        self.free = free.copy()
        self.free.flags.writeable = False
        self.origin = (float(origin[0]), float(origin[1]))
        self.cell = float(cell)
        self.agent_radius = float(agent_radius)
        self.occupied = occupied
        self._mcp: MCP_Geometric | None = None
        self._goal: tuple[int, int] | None = None
        self._field: np.ndarray | None = None

    @classmethod
    def from_house(cls, house: House, cell: float = 0.05, agent_radius: float = 0.18) -> NavGrid:
        """Rasterise walls and furniture at ``cell`` metres and inflate them by ``agent_radius``."""
        if not cell > 0:
            raise ValueError(f"cell must be > 0 metres, got {cell}")
        if agent_radius < 0:
            raise ValueError(f"agent_radius must be >= 0 metres, got {agent_radius}")
        inside, obstacles = house_boxes(house)
        pad = agent_radius + house.wall_thickness + 2 * cell
        x0, y0, x1, y1 = house.bounds
        kx0, kx1 = lattice_range(x0 - pad, x1 + pad, cell)
        ky0, ky1 = lattice_range(y0 - pad, y1 + pad, cell)
        occ = occupancy(inside, obstacles, (kx0, ky0), (ky1 - ky0, kx1 - kx0), cell)
        origin = ((kx0 + 0.5) * cell, (ky0 + 0.5) * cell)
        return cls(inflate(occ, cell, agent_radius), origin, cell, agent_radius, occ)

    @classmethod
    def from_scene(cls, scene, cell: float = 0.05, agent_radius: float = 0.18) -> NavGrid:
        """The grid of a :class:`House` (:meth:`from_house`) or of any other scene, such as a
        :class:`~topovln.world.mesh_scene.MeshScene`, by its own ``navgrid(cell, agent_radius)``
        (from its geometry)."""
        if isinstance(scene, House):
            return cls.from_house(scene, cell, agent_radius)
        return scene.navgrid(cell, agent_radius)

    # --- coordinates -------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape

    def to_cell(self, xy: np.ndarray) -> np.ndarray:
        """Integer (i, j) of the cell holding each world point, shape (..., 2); may be off-grid."""
        xy = np.asarray(xy, dtype=float)
        j = np.floor((xy[..., 0] - self.origin[0]) / self.cell + 0.5)
        i = np.floor((xy[..., 1] - self.origin[1]) / self.cell + 0.5)
        return np.stack([i, j], axis=-1).astype(np.int64)

    def to_world(self, ij: np.ndarray) -> np.ndarray:
        """World (x, y) of the centre of each cell (i, j), shape (..., 2)."""
        ij = np.asarray(ij, dtype=float)
        return np.stack(
            [self.origin[0] + ij[..., 1] * self.cell, self.origin[1] + ij[..., 0] * self.cell], -1
        )

    def _inside(self, ij: np.ndarray) -> np.ndarray:
        ny, nx = self.shape
        return (ij[..., 0] >= 0) & (ij[..., 0] < ny) & (ij[..., 1] >= 0) & (ij[..., 1] < nx)

    def is_navigable(self, xy: np.ndarray) -> bool | np.ndarray:
        """Whether the agent's centre may be at ``xy``: a bool for (2,), an array for (N, 2)."""
        xy = np.asarray(xy, dtype=float)
        ij = self.to_cell(xy.reshape(-1, 2))
        ok = self._inside(ij)
        out = np.zeros(len(ij), dtype=bool)
        out[ok] = self.free[ij[ok, 0], ij[ok, 1]]
        return bool(out[0]) if xy.ndim == 1 else out.reshape(xy.shape[:-1])

    # --- components and sampling -------------------------------------------------------------
    @cached_property
    def component_labels(self) -> np.ndarray:
        """8-connected components of ``free``: 0 off ``free``, 1.. numbered by decreasing size."""
        labels, n = ndimage.label(self.free, structure=EIGHT)
        if n == 0:
            return labels
        sizes = np.bincount(labels.ravel())[1:]
        rank = np.empty(n + 1, dtype=labels.dtype)
        rank[0] = 0
        rank[1:][np.argsort(-sizes, kind="stable")] = np.arange(1, n + 1)
        return rank[labels]

    @property
    def navigable_area(self) -> float:
        """Area of the free cells, in square metres."""
        return float(self.free.sum()) * self.cell**2

    def sample_navigable(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` points (n, 2) drawn uniformly from the largest connected free component."""
        cells = np.argwhere(self.component_labels == 1)
        if len(cells) == 0:
            raise ValueError("the grid has no navigable cell to sample from")
        pick = cells[rng.integers(len(cells), size=n)]
        jitter = rng.uniform(-0.49, 0.49, size=(n, 2)) * self.cell  # stays inside the cell
        return self.to_world(pick) + jitter

    @cached_property
    def _nearest_free(self) -> np.ndarray:
        if not self.free.any():
            raise ValueError("the grid has no navigable cell to snap to")
        return ndimage.distance_transform_edt(
            ~self.free, return_distances=False, return_indices=True
        )

    def snap(self, xy: np.ndarray) -> np.ndarray:
        """``xy`` itself if navigable, else the centre of the nearest free cell (shape (2,))."""
        xy = np.asarray(xy, dtype=float)
        if self.is_navigable(xy):
            return xy.copy()
        ny, nx = self.shape
        i, j = self.to_cell(xy)
        i, j = min(max(i, 0), ny - 1), min(max(j, 0), nx - 1)
        return self.to_world(self._nearest_free[:, i, j])

    def segment_free(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the agent's centre can move along the straight segment from ``a`` to ``b``
        (sampled every ``cell / 2`` metres or closer)."""
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        n = int(math.ceil(float(np.hypot(*(b - a))) / (self.cell / 2))) + 1
        t = np.linspace(0.0, 1.0, max(n, 2))[:, None]
        return bool(self.is_navigable(a + t * (b - a)).all())

    # --- geodesics ---------------------------------------------------------------------------
    def _goal_cell(self, goal: np.ndarray) -> tuple[int, int]:
        i, j = self.to_cell(self.snap(goal))
        return int(i), int(j)

    def _compute_field(self, goal_ij: tuple[int, int]) -> np.ndarray:
        """Geodesic metres from every cell to cell ``goal_ij`` (inf off the free space)."""
        if self._mcp is None:
            self._mcp = MCP_Geometric(np.where(self.free, 1.0, np.inf), fully_connected=True)
        return self._field_of(self._mcp, self.free, goal_ij)

    def _field_of(
        self, mcp: MCP_Geometric, free: np.ndarray, goal_ij: tuple[int, int]
    ) -> np.ndarray:
        """Metres from every cell of ``free`` (the array ``mcp`` searches) to ``goal_ij``."""
        field = mcp.find_costs([goal_ij])[0] * self.cell
        field[~free] = np.inf
        return field

    def _run(self, goal_ij: tuple[int, int]) -> np.ndarray:
        if self._goal != goal_ij:
            field = self._compute_field(goal_ij)
            field.flags.writeable = False
            self._goal, self._field = goal_ij, field
        return self._field

    def distance_field(self, goal: np.ndarray) -> np.ndarray:
        """Geodesic metres from each cell centre to the centre of ``goal``'s cell (the goal is
        snapped to the nearest navigable point first); inf where unreachable. Read-only; the last
        goal's field is cached."""
        return self._run(self._goal_cell(goal))

    def distance_fields(self, goals: np.ndarray) -> np.ndarray:
        """[N, H, W] float32: :meth:`distance_field` of each of the ``goals`` [N, 2] (the
        one-goal cache is left alone)."""
        goals = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
        out = np.empty((len(goals), *self.shape), dtype=np.float32)
        for n, goal in enumerate(goals):
            out[n] = self._compute_field(self._goal_cell(goal))
        return out

    def field_values(
        self, fields: np.ndarray, points: np.ndarray, origin: tuple[int, int] = (0, 0)
    ) -> np.ndarray:
        """Values of ``fields`` [..., H', W'] at the cells of ``points`` [M, 2]: [..., M], inf
        for points off them; ``origin`` is the grid cell of the fields' [0, 0] (a window)."""
        cells = self.to_cell(np.asarray(points, dtype=np.float64).reshape(-1, 2)) - origin
        inside = (cells >= 0).all(1) & (cells < np.array(fields.shape[-2:])).all(1)
        out = np.full((*fields.shape[:-2], len(cells)), np.inf, dtype=np.float64)
        out[..., inside] = fields[..., cells[inside, 0], cells[inside, 1]]
        return out

    def near_distances(self, goal: np.ndarray, points: np.ndarray, radius: float) -> np.ndarray:
        """:meth:`distance_field` values [M] of ``points`` [M, 2] that are below ``radius``
        metres, inf for the others, at a cost that does not grow with the house: the field is
        computed on the window of ``radius`` around the goal's cell, which every path shorter
        than ``radius`` stays in (the one-goal cache is left alone).

        Example:
            >>> # grid.near_distances(goal, topo.positions, 3.0) < 3.0: the nodes near the goal
        """
        gi, gj = self._goal_cell(goal)
        r = math.ceil(radius / self.cell) + 1
        i0, j0 = max(gi - r, 0), max(gj - r, 0)
        free = self.free[i0 : gi + r + 1, j0 : gj + r + 1]
        mcp = MCP_Geometric(np.where(free, 1.0, np.inf), fully_connected=True)
        window = self._field_of(mcp, free, (gi - i0, gj - j0))
        out = self.field_values(window, points, origin=(i0, j0))
        out[out >= radius] = np.inf
        return out

    def field_distances(
        self, points: np.ndarray, goal: np.ndarray, radius: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(distance-field values [N], clear [N]) of ``points`` to ``goal``: ``clear`` marks the
        values that are on the same side of ``radius`` as the exact geodesic (the field is at
        most ``FIELD_SLACK`` longer); compare the others with :meth:`geodesic_distance`."""
        out = self.field_values(self.distance_field(goal), points)
        clear = (out < radius - FIELD_MARGIN) | (out > FIELD_SLACK * radius + FIELD_MARGIN)
        return out, clear

    def geodesic_distance(self, a: np.ndarray, b: np.ndarray) -> float:
        """Length in metres of :meth:`shortest_path` from ``a`` to ``b``, inf when unreachable.

        The line-of-sight shortcuts make it close to the true shortest distance (within about a
        cell), never below the straight-line distance; :meth:`distance_field` values are raw
        8-connected grid distances, up to 8 % longer, for many queries to one goal.
        """
        path = self._path(a, b)
        if path is None:
            return math.inf
        return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())

    def shortest_path(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Polyline (N, 2) of world points from ``a`` to ``b`` (both snapped to the nearest
        navigable point), every point and every segment navigable: the grid path's cells reduced
        to the corners where line of sight breaks. Raises ValueError when ``b`` is unreachable."""
        path = self._path(a, b)
        if path is None:
            raise ValueError(
                f"no navigable path from {np.asarray(a).tolist()} to {np.asarray(b).tolist()}"
            )
        return path

    def _path(self, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
        a, b = self.snap(a), self.snap(b)
        ia, ib = self.to_cell(a), self.to_cell(b)
        field = self._run((int(ib[0]), int(ib[1])))
        if not np.isfinite(field[ia[0], ia[1]]):
            return None
        # The search ran outward from b, so its traceback lists b's cell first.
        cells = np.asarray(self._mcp.traceback((int(ia[0]), int(ia[1]))))[::-1]
        points = np.concatenate([a[None], self.to_world(cells[1:-1]), b[None]])
        return self._pull_string(points)

    def _pull_string(self, points: np.ndarray) -> np.ndarray:
        """Shorten a grid path by line of sight: first keep a point only where the straight line
        from the last kept point stops being free, then join each kept point to the farthest
        later kept point it sees."""
        keep = [0]
        for k in range(2, len(points)):
            if not self.segment_free(points[keep[-1]], points[k]):
                keep.append(k - 1)
        keep.append(len(points) - 1)
        pts = points[keep]
        out = [0]
        while out[-1] < len(pts) - 1:
            i = out[-1]
            out.append(
                next(
                    j
                    for j in range(len(pts) - 1, i, -1)
                    if j == i + 1 or self.segment_free(pts[i], pts[j])
                )
            )
        return pts[out]

"""The pool: its outline, floor, objects and place on Earth, read from a TOML world file.

The simulator takes a world file as the truth (collisions, SONAR, camera); the vehicle takes
the same file as its map (``rov autopilot --map``).  Positions are NED metres with the origin
on the water surface; d is down.  A file may hold::

    [origin]                        # where (0, 0) is on Earth, deg (WGS-84)
    latitude = 52.2053
    longitude = 0.1218

    [pool]
    depth = 4.0                     # m: the floor wherever no [[floor]] region says otherwise
    outline = [[-12.5, -6.25], [12.5, -6.25], [12.5, 6.25], [-12.5, 6.25]]  # n e, m
    # ... or, for a rectangle, north = [-12.5, 12.5] and east = [-6.25, 6.25] instead

    [[floor]]                       # a raised part of the floor: a step ...
    polygon = [[-12.5, -6.25], [-5, -6.25], [-5, 6.25], [-12.5, 6.25]]
    depth = 1.2

    [[floor]]                       # ... or a slope, level across the line `along`:
    polygon = [[-5, -6.25], [2, -6.25], [2, 6.25], [-5, 6.25]]
    depth = [1.2, 4.0]              # m at the first point of `along`, m at the second
    along = [[-5, 0], [2, 0]]

    [[box]]                         # an axis-aligned box
    center = [6.0, -2.0, 3.5]       # n e d, m
    size = [1.0, 1.0, 1.0]          # m

    [[cylinder]]                    # a vertical cylinder: a pillar, a pipe
    center = [-5.0, 3.0]            # n e, m
    radius = 0.25                   # m
    top = 0.0                       # m, depth of its top
    bottom = 4.0                    # m, depth of its bottom

    [[ladder]]                      # two rails and their rungs, against a wall
    at = [12.5, 4.0]                # n e, m: the point of the wall the ladder is centred on
    bottom = 1.5                    # m, depth of the rails' feet (top = 0.0 by default)

The **outline** is any simple polygon (an L-shaped pool, say); its walls are vertical from the
surface to the floor.  Everything under a ``[[floor]]`` region is solid, so a step has a
vertical face that a level SONAR beam can hit.  A region only raises the floor (its depth is
never below ``[pool] depth``); where regions overlap, the shallower floor is the floor.  A
**diving pit** is therefore a deep ``[pool] depth`` with the shallow floor raised around it:
for a pit in the middle of the deep end, one U-shaped region (a polygon may be concave) or
three rectangles.  A **ladder** becomes primitives: two vertical cylinders (the rails, 40 mm
tube, ``standoff`` from the wall, ``width`` apart) and a square rung every ``rung_spacing``
below ``top``; it must stand against a wall along n or e (its rungs are boxes).  Without
``[origin]``, (0, 0) is ArduPilot SITL's default home (CMAC, Canberra:
:data:`DEFAULT_ORIGIN`), so that stock stations show something familiar.  The water surface
is not a wall, but it reflects SONAR.

A file with mistakes is refused with a :class:`WorldFileError` holding one line per mistake,
each ``file:line: what is wrong; what to do``.  ``rov map check FILE`` prints them and
``rov map show FILE`` draws the pool from above.

The geometry serves three users: :meth:`World.rays` casts many rays at once (numpy; in the
dtype of the directions, so the camera casts in float32) for the SONAR, the camera and a
localiser, and :func:`cone_rays` gives a SONAR beam's rays (its cone in both planes, for
both); :meth:`World.cast` adds what was hit and its normal, for the camera;
:meth:`World.clearance` and :meth:`World.contacts` are the plant's, on Python floats, a point
at a time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

DEFAULT_WORLD = Path(__file__).with_name("worlds") / "pool.toml"
#: deg: the latitude and longitude of (0, 0) when a file has no [origin] (ArduPilot SITL's home)
DEFAULT_ORIGIN = (-35.363261, 149.165230)
EARTH_RADIUS_M = 6378137.0  #: WGS-84 equatorial radius: a pool is small enough for a flat Earth
INF = math.inf

#: What a ray hit (:attr:`Hits.kind`): nothing within range, the floor (and the top of a step),
#: a wall (and the face of a step), the water surface from below, a box, a cylinder, a ladder.
WATER, FLOOR, WALL, SURFACE, BOX, CYLINDER, LADDER = range(7)

RAIL_RADIUS_M = 0.02  #: a ladder's rails and rungs: 40 mm tube, as pool ladders are
RING_RAYS = 8  #: rays on a beam's edge besides its axis (:func:`cone_rays`; sitl/sonar.py: why 8)
_PARALLEL = 1e-12  #: a direction component below this is parallel to the plane
_EDGE_SLACK_M = 1e-4  #: a hit this close past the end of a wall still counts (rounding)


class WorldFileError(ValueError):
    """A world file that cannot be used: :attr:`lines`, one per mistake, each naming
    ``file:line``."""

    def __init__(self, lines: list[str]) -> None:
        super().__init__("\n".join(lines))
        self.lines = lines


@dataclass(frozen=True)
class Box:
    """Axis-aligned box in NED, m; ``kind`` is what the camera sees (BOX, or LADDER)."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    kind: int = BOX


@dataclass(frozen=True)
class Cylinder:
    """Vertical cylinder: centre (n, e), radius, and depth range [top, bottom], m."""

    n: float
    e: float
    radius: float
    top: float
    bottom: float
    kind: int = CYLINDER


@dataclass(frozen=True)
class Ladder:
    """A ladder as the file gives it (its rails and rungs are in the world's cylinders and
    boxes): the wall point ``at`` (n, e), depths ``top`` and ``bottom``, m."""

    at: tuple[float, float]
    top: float
    bottom: float
    width: float
    standoff: float
    rung_spacing: float


class Polygon:
    """A simple polygon in (n, e), m, counter-clockwise (n as x, e as y), and its edges.

    Per edge k: start ``p[k]``, unit direction ``u[k]``, length ``length[k]``, the unit
    normal to its left ``left[k]`` (into the polygon) and ``offset[k]`` = left · start.
    ``convex[k]`` says whether vertex k turns inwards (a corner of a convex polygon).
    """

    def __init__(self, points) -> None:
        pts = [(float(n), float(e)) for n, e in points]
        if signed_area(pts) < 0:
            pts.reverse()
        self.points = tuple(pts)
        self.p, self.u, self.length, self.left, self.offset = [], [], [], [], []
        for (n0, e0), (n1, e1) in zip(pts, pts[1:] + pts[:1], strict=True):
            length = math.hypot(n1 - n0, e1 - e0)
            un, ue = (n1 - n0) / length, (e1 - e0) / length
            self.p.append((n0, e0))
            self.u.append((un, ue))
            self.length.append(length)
            self.left.append((-ue, un))
            self.offset.append(-ue * n0 + un * e0)
        k = len(pts)
        self.convex = [self.u[i - 1][0] * self.u[i][1] - self.u[i - 1][1] * self.u[i][0] >= 0
                       for i in range(k)]
        self.is_convex = all(self.convex)

    def contains(self, n: float, e: float) -> bool:
        """Whether (n, e) is inside (crossing number)."""
        inside = False
        pts = self.points
        for (n0, e0), (n1, e1) in zip(pts, pts[1:] + pts[:1], strict=True):
            if (e0 > e) != (e1 > e) and n < n0 + (e - e0) * (n1 - n0) / (e1 - e0):
                inside = not inside
        return inside

    def contains_many(self, n: np.ndarray, e: np.ndarray) -> np.ndarray:
        """:meth:`contains` for arrays of points."""
        inside = np.zeros(np.broadcast(n, e).shape, dtype=bool)
        pts = self.points
        with np.errstate(divide="ignore", invalid="ignore"):
            for (n0, e0), (n1, e1) in zip(pts, pts[1:] + pts[:1], strict=True):
                if e0 == e1:
                    continue  # a horizontal edge is never crossed
                crosses = (e0 > e) != (e1 > e)
                inside ^= crosses & (n < n0 + (e - e0) * ((n1 - n0) / (e1 - e0)))
        return inside

    def distance(self, n: float, e: float) -> float:
        """Distance from (n, e) to the nearest edge, m (unsigned)."""
        best = INF
        for (pn, pe), (un, ue), length in zip(self.p, self.u, self.length, strict=True):
            s = min(max((n - pn) * un + (e - pe) * ue, 0.0), length)
            best = min(best, math.hypot(n - pn - s * un, e - pe - s * ue))
        return best


@dataclass(frozen=True)
class Floor:
    """A raised region of the floor: solid below the plane d = k + g_n n + g_e e over
    ``polygon`` (m; g in m/m).  ``depth`` and ``along`` are as the file gives them."""

    polygon: Polygon
    k: float
    g_n: float = 0.0
    g_e: float = 0.0
    depth: float | tuple[float, float] = 0.0
    along: tuple[tuple[float, float], tuple[float, float]] | None = None

    def depth_at(self, n, e):
        """Depth of the region's floor at (n, e), m (floats or arrays)."""
        return self.k + self.g_n * n + self.g_e * e


@dataclass
class Hits:
    """The first surface along each ray (arrays of the rays' shape, the directions' dtype)."""

    t: np.ndarray  #: range along the ray, m; max_range where nothing is hit
    kind: np.ndarray  #: WATER, FLOOR, WALL, ... (int8)
    normal_n: np.ndarray  #: unit normal of the surface into the water, NED, north component
    normal_e: np.ndarray  #: east component
    normal_d: np.ndarray  #: down component


def rectangle(north: tuple[float, float], east: tuple[float, float]
              ) -> tuple[tuple[float, float], ...]:
    """The outline of a rectangular pool with walls at n = north[0], north[1] and e = east[...],
    m, counter-clockwise."""
    (n0, n1), (e0, e1) = north, east
    return ((n0, e0), (n1, e0), (n1, e1), (n0, e1))


@dataclass(frozen=True)
class World:
    """The pool's outline, floor and obstacles.  The surface (d = 0) reflects SONAR; it is not a
    wall.

    ``floor_depth`` is the floor where no region of ``floors`` raises it, m; ``outline`` the
    walls' corners (n, e), m, in order around the pool (``walls``: the same as a
    :class:`Polygon`); ``boxes`` and ``cylinders`` include the parts of the ``ladders``.
    """

    floor_depth: float = 4.0
    outline: tuple[tuple[float, float], ...] = rectangle((-12.5, 12.5), (-6.25, 6.25))
    boxes: tuple[Box, ...] = ()
    cylinders: tuple[Cylinder, ...] = ()
    floors: tuple[Floor, ...] = ()
    ladders: tuple[Ladder, ...] = ()
    origin: tuple[float, float] = DEFAULT_ORIGIN  #: latitude, longitude of (0, 0), deg
    walls: Polygon = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "walls", Polygon(self.outline))

    @property
    def north(self) -> tuple[float, float]:
        """The outline's extent in n, m."""
        ns = [p[0] for p in self.outline]
        return (min(ns), max(ns))

    @property
    def east(self) -> tuple[float, float]:
        """The outline's extent in e, m."""
        es = [p[1] for p in self.outline]
        return (min(es), max(es))

    @classmethod
    def load(cls, path: str | Path | None = None) -> World:
        """Read a world file (default: the packaged pool).

        Raises
        ------
        WorldFileError
            With one line per mistake in the file, each naming its ``file:line``.
        """
        from rovcore.world_file import read_world  # (it builds Worlds: imported when used)

        return read_world(Path(path) if path else DEFAULT_WORLD)

    # --- the Earth ---------------------------------------------------------------------------

    def latlon(self, n: float, e: float) -> tuple[float, float]:
        """Latitude and longitude, deg, of the point (n, e), m (flat Earth at the origin)."""
        lat0, lon0 = self.origin
        return (lat0 + math.degrees(n / EARTH_RADIUS_M),
                lon0 + math.degrees(e / (EARTH_RADIUS_M * math.cos(math.radians(lat0)))))

    def ned(self, latitude: float, longitude: float) -> tuple[float, float]:
        """(n, e), m, of a latitude and longitude, deg: the inverse of :meth:`latlon`."""
        lat0, lon0 = self.origin
        return (math.radians(latitude - lat0) * EARTH_RADIUS_M,
                math.radians(longitude - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0)))

    # --- rays ----------------------------------------------------------------------------------

    def ray(self, origin, direction, max_range: float) -> float:
        """Distance along a unit ``direction`` (NED) from ``origin`` to the first surface, m.

        Returns ``inf`` when nothing is within ``max_range``.  The water surface reflects too.
        """
        return float(self.rays(origin, np.asarray(direction, dtype=float)[None], max_range)[0])

    def rays(self, origins, directions, max_range: float) -> np.ndarray:
        """:meth:`ray` for many rays at once.

        Parameters
        ----------
        origins : array_like, shape (3,) or (..., 3)
            Start points, NED, m: one for all rays, or one per ray.
        directions : ndarray, shape (..., 3)
            Unit directions, NED; the arithmetic is in their dtype (float32 is faster), to
            which an array of origins is rounded.
        max_range : float
            How far to look, m.

        Returns
        -------
        ndarray, shape (...)
            Distance to the first surface, m; ``inf`` where nothing is within ``max_range``.
        """
        t, _, _ = self._nearest(origins, directions, max_range)
        return np.where(t < max_range, t, np.inf)

    def cast(self, origins, directions, max_range: float) -> Hits:
        """:meth:`rays` and what each ray hit, with the surface's normal (for the camera)."""
        t, which, (o, d, surfaces) = self._nearest(origins, directions, max_range)
        dd = d[2]
        # The planes' kinds and normals by table, all rays at once; the curved and the
        # many-faced below, where they were hit.
        kinds = np.zeros(len(surfaces), dtype=np.int8)
        normals = np.zeros((3, len(surfaces)), dtype=t.dtype)
        for k, (what, obj) in enumerate(surfaces):
            if what == "level":  # the floor going down; the surface going up, below
                kinds[k], normals[2, k] = FLOOR, -1.0
            elif isinstance(what, int):
                kinds[k], normals[:, k] = what, obj
            else:
                kinds[k] = obj.kind
        kind, nn, ne, nd = kinds[which], normals[0][which], normals[1][which], normals[2][which]
        up = (which == 0) & (dd < 0)
        kind[up], nd[up] = SURFACE, 1.0
        for k, (what, obj) in enumerate(surfaces):
            if what not in ("box", "cylinder"):
                continue
            idx = np.flatnonzero(which == k)  # nearer than max_range: it beat the clip
            if not idx.size:
                continue
            tk = t.ravel()[idx]
            hit = [_at(o[j], t.shape, idx) + tk * _at(d[j], t.shape, idx) for j in range(3)]
            if what == "box":  # the face hit is the one the hit point lies on
                faces = np.stack([np.minimum(np.abs(hit[j] - obj.lo[j]),
                                             np.abs(hit[j] - obj.hi[j])) for j in range(3)])
                axis = faces.argmin(axis=0)
                for j, comp in enumerate((nn, ne, nd)):
                    face = idx[axis == j]
                    comp.ravel()[face] = -np.sign(_at(d[j], t.shape, face))
            else:
                nn.ravel()[idx] = (hit[0] - obj.n) / obj.radius
                ne.ravel()[idx] = (hit[1] - obj.e) / obj.radius
        far = t >= max_range
        kind[far] = WATER
        for comp in (nn, ne, nd):
            comp[far] = 0.0
        return Hits(t, kind, nn, ne, nd)

    def _nearest(self, origins, directions, max_range: float):
        """The nearest hit of each ray: (t clipped to max_range, index of the surface hit,
        (origin components, direction components, the surfaces in index order))."""
        d = np.asarray(directions)
        if d.dtype.kind != "f":
            d = d.astype(float)
        dn, de, dd = d[..., 0], d[..., 1], d[..., 2]
        origins = np.asarray(origins, dtype=float)
        # One origin: Python floats, which keep the arithmetic in the directions' dtype.
        o = ([float(v) for v in origins] if origins.ndim == 1
             else [origins[..., i].astype(d.dtype) for i in range(3)])
        on, oe, od = o
        real = d.dtype.type
        surfaces = []
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            # The container, seen from the inside: the floor or the surface, and the walls.
            t = np.where(np.abs(dd) > _PARALLEL,
                         np.where(dd > 0, real(self.floor_depth - od), real(-od)) / dd, np.inf)
            which = np.zeros(t.shape, dtype=np.int16)
            surfaces.append(("level", None))
            w = self.walls
            for (pn, pe), (un, ue), length, (mn, me), c in zip(
                    w.p, w.u, w.length, w.left, w.offset, strict=True):
                ahead = c - _dot2(mn, me, on, oe)
                if mn == 0.0:  # a wall along n or e (me = ±1): one division, exactly as
                    t_k = (ahead * me) / de  # a rectangle's walls always were
                    ok = de < -_PARALLEL if me > 0 else de > _PARALLEL
                elif me == 0.0:
                    t_k = (ahead * mn) / dn
                    ok = dn < -_PARALLEL if mn > 0 else dn > _PARALLEL
                else:
                    facing = mn * dn + me * de  # < 0: the ray goes towards this wall
                    t_k = ahead / facing
                    ok = facing < -_PARALLEL
                if not w.is_convex:  # a convex pool's nearest wall ahead is always in reach
                    s = _dot2(un, ue, on - pn + t_k * dn, oe - pe + t_k * de)
                    ok = ok & (t_k >= 0) & (s >= -_EDGE_SLACK_M) & (s <= length + _EDGE_SLACK_M)
                _keep_nearer(t, which, np.where(ok, t_k, np.inf), len(surfaces))
                surfaces.append((WALL, (mn, me, 0.0)))
            # A start outside the container (a SONAR above the water) sees it at once.
            np.maximum(t, 0.0, out=t)
            np.minimum(t, max_range, out=t)
            for region in self.floors:
                for cand, surface in _floor_candidates(region, o, (dn, de, dd)):
                    _keep_nearer(t, which, cand, len(surfaces))
                    surfaces.append(surface)
            for box in self.boxes:
                _keep_nearer(t, which, _box_t(box, o, (dn, de, dd)), len(surfaces))
                surfaces.append(("box", box))
            a = dn * dn + de * de
            for cyl in self.cylinders:
                _keep_nearer(t, which, _cylinder_t(cyl, o, (dn, de, dd), a), len(surfaces))
                surfaces.append(("cylinder", cyl))
        return t, which, (o, (dn, de, dd), surfaces)

    # --- the plant's: a point at a time --------------------------------------------------------

    def clearance(self, p: tuple[float, float, float]) -> float:
        """A lower bound of the distance from ``p`` (NED, m) to the floor, walls and
        obstacles, m; not above 0 where ``p`` is inside one."""
        n, e, d = p
        best = self.floor_depth - d
        w = self.walls
        if w.is_convex:
            for (mn, me), c in zip(w.left, w.offset, strict=True):
                best = min(best, mn * n + me * e - c)
        else:
            gap = w.distance(n, e)
            best = min(best, gap if w.contains(n, e) else -gap)
        for region in self.floors:
            poly = region.polygon
            plan = 0.0 if poly.contains(n, e) else poly.distance(n, e)
            above = (region.depth_at(n, e) - d) / math.sqrt(1 + region.g_n ** 2
                                                            + region.g_e ** 2)
            best = min(best, max(plan, above))
        for b in self.boxes:
            gap = max(b.lo[0] - n, n - b.hi[0], b.lo[1] - e, e - b.hi[1], b.lo[2] - d,
                      d - b.hi[2])
            best = min(best, gap)
        for c in self.cylinders:
            best = min(best, max(math.hypot(n - c.n, e - c.e) - c.radius, c.top - d,
                                 d - c.bottom))
        return best

    def contacts(self, points: list[tuple[float, float, float]], radius: float
                 ) -> list[tuple[tuple[float, float, float], float]]:
        """Penetrations of spheres of ``radius`` (m) at ``points`` (NED, m) into the pool's
        floor, walls and obstacles.

        Returns
        -------
        list of (normal, depth)
            Unit normal (NED) pointing out of the obstacle into the water, and how deep
            the sphere is in it, m.  Empty when nothing touches.
        """
        out = []
        for p in points:
            n, e, d = p
            # The floor (the surface is not a wall: the hull may breach it).
            pen = d + radius - self.floor_depth
            if pen > 0:
                out.append(((0.0, 0.0, -1.0), pen))
            _wall_contacts(self.walls, n, e, radius, out)
            for region in self.floors:
                hit = _sphere_floor(p, radius, region)
                if hit:
                    out.append(hit)
            for box in self.boxes:
                hit = _sphere_box(p, radius, box)
                if hit:
                    out.append(hit)
            for cyl in self.cylinders:
                hit = _sphere_cylinder(p, radius, cyl)
                if hit:
                    out.append(hit)
        return out


# --- ray casting, every ray at once ----------------------------------------------------------

def _beam_direction(yaw: float, pitch: float) -> np.ndarray:
    """Body-frame unit vector at ``yaw`` (to starboard) and ``pitch`` (up) from forward."""
    c = math.cos(pitch)
    return np.array([c * math.cos(yaw), c * math.sin(yaw), -math.sin(pitch)])


def cone_rays(yaw: float, pitch: float, width_h: float, width_v: float) -> np.ndarray:
    """A beam's axis and :data:`RING_RAYS` rays on its edge, body-frame unit vectors.

    Parameters
    ----------
    yaw, pitch : float
        The axis, rad from forward: to starboard, and up.
    width_h, width_v : float
        Full beam angles across (in the plane of yaw) and up and down, rad.

    Returns
    -------
    ndarray, shape (1 + RING_RAYS, 3)
        The axis first; the ring starts across to starboard and goes round by 45°, so the
        upper and lower edges (what sees the floor and the surface) are among its rays.
    """
    axis = _beam_direction(yaw, pitch)
    across = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    up = _beam_direction(yaw, pitch + math.pi / 2)
    phi = 2 * math.pi * np.arange(RING_RAYS) / RING_RAYS
    ring = (axis + math.tan(width_h / 2) * np.cos(phi)[:, None] * across
            + math.tan(width_v / 2) * np.sin(phi)[:, None] * up)
    ring /= np.linalg.norm(ring, axis=1, keepdims=True)
    return np.vstack([axis, ring])


def _dot2(an, ae, bn, be):
    """an bn + ae be, exact where a is an axis (a rectangle's walls: ranges as they were)."""
    if an == 0.0:
        return ae * be
    if ae == 0.0:
        return an * bn
    return an * bn + ae * be


def _at(x, shape, idx):
    """x, one float for every ray or an array that broadcasts to the rays' ``shape``, at the
    rays' flat indices ``idx``."""
    return x if isinstance(x, float) else np.broadcast_to(x, shape).ravel()[idx]


def _keep_nearer(t: np.ndarray, which: np.ndarray, cand: np.ndarray, k: int) -> None:
    """Where ``cand`` is nearer than ``t``, take it and mark surface ``k`` (a running
    minimum: cheaper than an argmin over a stack)."""
    np.putmask(which, cand < t, k)
    np.minimum(t, cand, out=t)


def _box_t(box: Box, o, d) -> np.ndarray:
    """Slab method: entry distance of each ray into an axis-aligned box (inf if it misses, or
    if it starts inside).  A ray along a face's plane divides by zero into ±inf, which the
    slabs take as they should; one starting exactly on that plane gets NaN: a miss."""
    near = far = None
    for j in range(3):
        t1, t2 = (box.lo[j] - o[j]) / d[j], (box.hi[j] - o[j]) / d[j]
        lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
        near = lo if near is None else np.maximum(near, lo)
        far = hi if far is None else np.minimum(far, hi)
    return np.where((near <= far) & (far >= 0) & (near >= 0), near, np.inf)


def _cylinder_t(c: Cylinder, o, d, a) -> np.ndarray:
    """Distance to the side of a vertical cylinder (the caps are ignored: pillars)."""
    dn, de, dd = d
    pn, pe = o[0] - c.n, o[1] - c.e
    b = pn * dn + pe * de
    disc = b * b - a * (pn * pn + pe * pe - c.radius * c.radius)
    t = (-b - np.sqrt(np.maximum(disc, 0.0))) / a
    depth = o[2] + t * dd
    ok = (a >= _PARALLEL) & (disc >= 0) & (t >= 0) & (depth >= c.top) & (depth <= c.bottom)
    return np.where(ok, t, np.inf)


def _floor_candidates(region: Floor, o, d):
    """(distances, surface) of a floor region's top and of each face of its sides."""
    dn, de, dd = d
    on, oe, od = o
    poly = region.polygon
    # The top: o_d + t d_d = k + g_n (o_n + t d_n) + g_e (o_e + t d_e).
    down = dd - region.g_n * dn - region.g_e * de  # > 0: the ray goes down through the plane
    t = (region.depth_at(on, oe) - od) / down
    ok = (down > _PARALLEL) & (t >= 0) & poly.contains_many(on + t * dn, oe + t * de)
    norm = math.sqrt(1 + region.g_n ** 2 + region.g_e ** 2)
    yield np.where(ok, t, np.inf), (FLOOR, (region.g_n / norm, region.g_e / norm, -1 / norm))
    # The sides: vertical faces, from the top down, facing out of the polygon.
    for (pn, pe), (un, ue), length, (ln, le), c in zip(
            poly.p, poly.u, poly.length, poly.left, poly.offset, strict=True):
        mn, me = -ln, -le  # out of the region, into the water
        facing = _dot2(mn, me, dn, de)
        t = (-c - _dot2(mn, me, on, oe)) / facing
        hn, he = on + t * dn, oe + t * de
        s = _dot2(un, ue, hn - pn, he - pe)
        ok = ((facing < -_PARALLEL) & (t >= 0) & (s >= -_EDGE_SLACK_M)
              & (s <= length + _EDGE_SLACK_M) & (od + t * dd >= region.depth_at(hn, he)))
        yield np.where(ok, t, np.inf), (WALL, (mn, me, 0.0))


# --- contacts, a sphere at a time ------------------------------------------------------------

def _wall_contacts(w: Polygon, n: float, e: float, radius: float, out: list) -> None:
    """The walls a sphere at (n, e) of ``radius`` reaches into (or has crossed)."""
    count = len(w.p)
    for k in range(count):
        (pn, pe), (un, ue), (mn, me), c = w.p[k], w.u[k], w.left[k], w.offset[k]
        pen = c - (_dot2(mn, me, n, e) - radius)  # radius - (distance into the water)
        if pen <= 0:
            continue
        if not w.is_convex:  # a convex pool's walls are half-planes; here they end
            s = (n - pn) * un + (e - pe) * ue
            # Beyond a corner that turns inwards the wall's solid goes on; at one that turns
            # outwards (an L's inner corner) the corner itself is what the sphere meets.
            lo = -radius if w.convex[k] else 0.0
            hi = w.length[k] + (radius if w.convex[(k + 1) % count] else 0.0)
            # A centre more than a radius behind a wall is in another part of the pool.
            if not lo <= s <= hi or pen >= 2 * radius:
                continue
        out.append(((mn, me, 0.0), pen))
    for k in range(count):
        if w.convex[k]:
            continue
        vn, ve = w.p[k]
        (an, ae), (bn, be) = w.u[k - 1], w.u[k]
        if (n - vn) * an + (e - ve) * ae <= 0 or (n - vn) * bn + (e - ve) * be >= 0:
            continue  # not in the corner's wedge: an edge is nearer
        dist = math.hypot(n - vn, e - ve)
        if 1e-9 < dist < radius:
            out.append((((n - vn) / dist, (e - ve) / dist, 0.0), radius - dist))


def _sphere_floor(p, radius: float, region: Floor):
    """Contact of a sphere with a floor region: its top, a side face, or the lip between."""
    n, e, d = p
    poly = region.polygon
    norm = math.sqrt(1 + region.g_n ** 2 + region.g_e ** 2)
    above = (region.depth_at(n, e) - d) / norm  # distance above the top's plane, m
    top_normal = (region.g_n / norm, region.g_e / norm, -1 / norm)
    if poly.contains(n, e):
        if above >= radius:
            return None
        side = poly.distance(n, e)
        if above < 0 and side < -above:  # sunk in through a side: out the way it came
            k = nearest_edge(poly, n, e)
            ln, le = poly.left[k]
            return (-ln, -le, 0.0), side + radius
        return top_normal, radius - above
    k = nearest_edge(poly, n, e)
    (pn, pe), (un, ue) = poly.p[k], poly.u[k]
    s = min(max((n - pn) * un + (e - pe) * ue, 0.0), poly.length[k])
    qn, qe = pn + s * un, pe + s * ue  # the nearest point of the outline, in plan
    lip = region.depth_at(qn, qe)
    dn, de, dd = n - qn, e - qe, min(d - lip, 0.0)  # below the lip: straight out of the face
    dist = math.sqrt(dn * dn + de * de + dd * dd)
    if not 1e-9 < dist < radius:
        return None
    return (dn / dist, de / dist, dd / dist), radius - dist


def nearest_edge(poly: Polygon, n: float, e: float) -> int:
    """The index of the edge of ``poly`` nearest the point (n, e), m."""
    best, best_k = INF, 0
    for k, ((pn, pe), (un, ue), length) in enumerate(zip(poly.p, poly.u, poly.length,
                                                         strict=True)):
        s = min(max((n - pn) * un + (e - pe) * ue, 0.0), length)
        dist = math.hypot(n - pn - s * un, e - pe - s * ue)
        if dist < best:
            best, best_k = dist, k
    return best_k


def _sphere_box(p, radius: float, box: Box):
    closest = [min(max(p[i], box.lo[i]), box.hi[i]) for i in range(3)]
    delta = [p[i] - closest[i] for i in range(3)]
    dist = math.sqrt(sum(x * x for x in delta))
    if dist >= radius:
        return None
    if dist > 1e-9:
        return tuple(x / dist for x in delta), radius - dist
    # Centre inside the box: push out through the nearest face.
    faces = [(p[i] - box.lo[i], i, -1.0) for i in range(3)] + [
        (box.hi[i] - p[i], i, 1.0) for i in range(3)]
    gap, i, sign = min(faces)
    normal = [0.0, 0.0, 0.0]
    normal[i] = sign
    return tuple(normal), gap + radius


def _sphere_cylinder(p, radius: float, c: Cylinder):
    if not c.top - radius < p[2] < c.bottom + radius:
        return None
    dn, de = p[0] - c.n, p[1] - c.e
    dist = math.hypot(dn, de)
    pen = c.radius + radius - dist
    if pen <= 0:
        return None
    if dist < 1e-9:
        return (1.0, 0.0, 0.0), pen
    return (dn / dist, de / dist, 0.0), pen


def signed_area(pts) -> float:
    """The signed area of the polygon ``pts`` ((n, e), m), m²: positive when its corners run
    clockwise seen from above (n up, e right), as an outline's are kept."""
    return 0.5 * sum(n0 * e1 - n1 * e0
                     for (n0, e0), (n1, e1) in zip(pts, pts[1:] + pts[:1], strict=True))


__all__ = ["BOX", "CYLINDER", "DEFAULT_ORIGIN", "DEFAULT_WORLD", "FLOOR", "LADDER", "SURFACE",
           "WALL", "WATER", "Box", "Cylinder", "Floor", "Hits", "Ladder", "Polygon", "World",
           "WorldFileError", "rectangle"]

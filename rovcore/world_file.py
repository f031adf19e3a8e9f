"""Reading a world file (:mod:`rovcore.world` has its format): every mistake in it, a line
each, naming its ``file:line`` and what to do, then the :class:`~rovcore.world.World`.
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

from rovcore.world import (
    DEFAULT_ORIGIN,
    LADDER,
    RAIL_RADIUS_M,
    Box,
    Cylinder,
    Floor,
    Ladder,
    Polygon,
    World,
    WorldFileError,
    nearest_edge,
    rectangle,
    signed_area,
)


def read_world(path: Path) -> World:
    """The world in the file at ``path``.

    Raises
    ------
    WorldFileError
        With one line per mistake in the file, each naming its ``file:line``.
    """
    return _Reader(path).world()


def _segments_cross(a, b, c, d) -> bool:
    """Whether segments ab and cd cross (touching ends do not count)."""
    def side(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
    return (side(a, b, c) * side(a, b, d) < 0) and (side(c, d, a) * side(c, d, b) < 0)


# --- reading the file ------------------------------------------------------------------------

_KEYS = {
    "origin": {"latitude", "longitude"},
    "pool": {"depth", "outline", "north", "east"},
    "floor": {"polygon", "depth", "along"},
    "box": {"center", "size"},
    "cylinder": {"center", "radius", "top", "bottom"},
    "ladder": {"at", "top", "bottom", "width", "standoff", "rung_spacing"},
}


class _Reader:
    """One world file read: every mistake is collected, with its line, before refusing."""

    def __init__(self, path: Path) -> None:
        self.path, self.errors = path, []
        self.lines: list[str] = []

    def where(self, table: str, index: int = 0, key: str | None = None) -> str:
        """'path:line' of the index-th [table] / [[table]] header, or of key inside it."""
        headers = [i for i, ln in enumerate(self.lines)
                   if re.match(rf"\s*\[\[?\s*{table}\s*\]\]?", ln)]
        if index >= len(headers):
            return f"{self.path}:1"
        start = headers[index]
        if key:
            for i in range(start + 1, len(self.lines)):
                if self.lines[i].lstrip().startswith("["):
                    break
                if re.match(rf"\s*{key}\s*=", self.lines[i]):
                    return f"{self.path}:{i + 1}"
        return f"{self.path}:{start + 1}"

    def error(self, table: str, index: int, key: str | None, text: str) -> None:
        self.errors.append(f"{self.where(table, index, key)}: {text}")

    def name(self, table: str, index: int) -> str:
        return f"[{table}]" if table in ("pool", "origin") else f"[[{table}]] {index + 1}"

    def numbers(self, table, index, doc, key, count, default=None):
        """``count`` finite numbers at ``key`` (a float if count is 1), or None (noted)."""
        v = doc.get(key, default)
        if v is None:
            self.error(table, index, None, f"{self.name(table, index)} needs {key}")
            return None
        vals = v if isinstance(v, list) else [v]
        if len(vals) != count or not all(_finite(x) for x in vals):
            self.error(table, index, key, f"{key} must be {count} finite number"
                       f"{'s' if count > 1 else ''}, got {v!r}")
            return None
        return float(vals[0]) if count == 1 else tuple(float(x) for x in vals)

    def polygon(self, table, index, doc, key):
        """A polygon at ``key``: three or more [n, e] points, not crossing itself."""
        v = doc.get(key)
        if v is None:
            self.error(table, index, None, f"{self.name(table, index)} needs {key}")
            return None
        if (not isinstance(v, list) or len(v) < 3
                or not all(isinstance(p, list) and len(p) == 2 and all(_finite(x) for x in p)
                           for p in v)):
            self.error(table, index, key, f"{key} must be 3 or more [n, e] points (m), "
                       f"e.g. [[0, 0], [10, 0], [10, 5]]")
            return None
        pts = [(float(a), float(b)) for a, b in v]
        edges = list(zip(pts, pts[1:] + pts[:1], strict=True))
        if (abs(signed_area(pts)) < 1e-6 or any(a == b for a, b in edges)
                or any(_segments_cross(*edges[i], *edges[j]) for i in range(len(edges))
                       for j in range(i + 2, len(edges)))):
            self.error(table, index, key, f"{key} must not cross itself, repeat a point or "
                       "have no area: list the corners once, in order around it")
            return None
        return Polygon(pts)

    def world(self) -> World:
        try:
            text = self.path.read_text()
        except OSError as e:
            raise WorldFileError([f"{self.path}: cannot read it ({e.strerror})"]) from None
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            m = re.search(r"at line (\d+)", str(e))
            raise WorldFileError([f"{self.path}:{m.group(1) if m else 1}: not valid TOML "
                                  f"({e}); see the example in `rovcore/world.py`"]) from None
        self.lines = text.splitlines()
        for name in sorted(set(doc) - set(_KEYS)):
            self.error(name, 0, None, f"unknown table [{name}]; use "
                       + ", ".join(f"[{t}]" if t in ("pool", "origin") else f"[[{t}]]"
                                   for t in _KEYS))
        tables = {}
        for name, allowed in _KEYS.items():
            v = doc.get(name, [] if name not in ("pool", "origin") else {})
            single = name in ("pool", "origin")
            if single != isinstance(v, dict):
                self.error(name, 0, None, f"write [{name}] with {'one' if single else 'two'} "
                           f"pair{'' if single else 's of'} brackets: "
                           + (f"[{name}]" if single else f"[[{name}]]"))
                v = {} if single else []
            tables[name] = [v] if single else v
            for i, t in enumerate(tables[name]):
                for key in sorted(set(t) - allowed):
                    self.error(name, i, key, f"unknown key {key} in {self.name(name, i)}; "
                               f"the keys are {', '.join(sorted(allowed))}")

        origin = tables["origin"][0]
        lat = self.numbers("origin", 0, origin, "latitude", 1, DEFAULT_ORIGIN[0])
        lon = self.numbers("origin", 0, origin, "longitude", 1, DEFAULT_ORIGIN[1])
        if lat is not None and not -89.0 <= lat <= 89.0:
            self.error("origin", 0, "latitude", "latitude must be within ±89 deg")
        if lon is not None and not -180.0 <= lon <= 180.0:
            self.error("origin", 0, "longitude", "longitude must be within ±180 deg")

        pool = tables["pool"][0]
        depth = self.numbers("pool", 0, pool, "depth", 1, World.floor_depth)
        if depth is not None and depth <= 0:
            self.error("pool", 0, "depth", "depth must be > 0 m (d is down)")
            depth = None
        outline = None
        if "outline" in pool:
            if "north" in pool or "east" in pool:
                self.error("pool", 0, "outline", "give either outline or north and east, "
                           "not both")
            outline = self.polygon("pool", 0, pool, "outline")
        else:
            north = self.numbers("pool", 0, pool, "north", 2, [-12.5, 12.5])
            east = self.numbers("pool", 0, pool, "east", 2, [-6.25, 6.25])
            for key, v in (("north", north), ("east", east)):
                if v is not None and v[0] >= v[1]:
                    self.error("pool", 0, key, f"{key} must be [low, high] (m)")
            if north and east and north[0] < north[1] and east[0] < east[1]:
                outline = Polygon(rectangle(north, east))

        floors = []
        for i, t in enumerate(tables["floor"]):
            poly = self.polygon("floor", i, t, "polygon")
            region = self.floor(i, t, poly, depth)
            if region:
                floors.append(region)
        boxes = []
        for i, b in enumerate(tables["box"]):
            c, s = self.numbers("box", i, b, "center", 3), self.numbers("box", i, b, "size", 3)
            if s is not None and min(s) <= 0:
                self.error("box", i, "size", "a box's sizes must be > 0 m")
            elif c is not None and s is not None:
                self.inside(outline, "box", i, "center", c)
                boxes.append(Box(tuple(ci - si / 2 for ci, si in zip(c, s, strict=True)),
                                 tuple(ci + si / 2 for ci, si in zip(c, s, strict=True))))
        cylinders = []
        for i, c in enumerate(tables["cylinder"]):
            ne = self.numbers("cylinder", i, c, "center", 2)
            r = self.numbers("cylinder", i, c, "radius", 1)
            top, bottom = (self.numbers("cylinder", i, c, k, 1) for k in ("top", "bottom"))
            if r is not None and r <= 0:
                self.error("cylinder", i, "radius", "radius must be > 0 m")
            elif top is not None and bottom is not None and bottom <= top:
                self.error("cylinder", i, "bottom", "bottom must be deeper than top (d is "
                           "down)")
            elif None not in (ne, r, top, bottom):
                self.inside(outline, "cylinder", i, "center", ne)
                cylinders.append(Cylinder(ne[0], ne[1], r, top, bottom))
        ladders = []
        for i, t in enumerate(tables["ladder"]):
            ladder = self.ladder(i, t, outline)
            if ladder:
                ladders.append(ladder)
                b, c = _ladder_parts(ladder, outline)
                boxes += b
                cylinders += c
        if self.errors:
            raise WorldFileError(self.errors)
        return World(depth, outline.points, tuple(boxes), tuple(cylinders), tuple(floors),
                     tuple(ladders), (lat, lon))

    def inside(self, outline, table, index, key, point) -> None:
        if outline is not None and not outline.contains(point[0], point[1]):
            self.error(table, index, key, f"{key} is outside the pool's outline: check the "
                       "numbers (n e, m)")

    def floor(self, i: int, t: dict, poly: Polygon | None, base: float | None) -> Floor | None:
        v = t.get("depth")
        if v is None:
            self.error("floor", i, None, "[[floor]] needs depth (m, or [m, m] with along)")
            return None
        if "along" in t or isinstance(v, list):
            depths = self.numbers("floor", i, t, "depth", 2)
            along = t.get("along")
            if along is None:
                self.error("floor", i, "depth", "a sloping floor needs along = [[n, e], "
                           "[n, e]]: where it is at each of its two depths")
                return None
            if (not isinstance(along, list) or len(along) != 2
                    or not all(isinstance(p, list) and len(p) == 2
                               and all(_finite(x) for x in p) for p in along)
                    or along[0] == along[1]):
                self.error("floor", i, "along", "along must be two different [n, e] points "
                           "(m), e.g. [[0, 0], [10, 0]]")
                return None
            if depths is None or poly is None:
                return None
            (an, ae), (bn, be) = ((float(x) for x in p) for p in along)
            span2 = (bn - an) ** 2 + (be - ae) ** 2
            g_n = (depths[1] - depths[0]) * (bn - an) / span2
            g_e = (depths[1] - depths[0]) * (be - ae) / span2
            region = Floor(poly, depths[0] - g_n * an - g_e * ae, g_n, g_e, depths,
                           ((an, ae), (bn, be)))
        else:
            d = self.numbers("floor", i, t, "depth", 1)
            if d is None or poly is None:
                return None
            region = Floor(poly, d, depth=d)
        corners = [region.depth_at(n, e) for n, e in poly.points]
        if min(corners) <= 0 or (base is not None and max(corners) > base + 1e-9):
            self.error("floor", i, "depth", "the region's floor must stay between the surface "
                       "and [pool] depth over its polygon: here it goes from "
                       f"{min(corners):.2f} to {max(corners):.2f} m (a diving pit is a deep "
                       "[pool] depth with the floor raised around it)")
            return None
        return region

    def ladder(self, i: int, t: dict, outline: Polygon | None) -> Ladder | None:
        at = self.numbers("ladder", i, t, "at", 2)
        top = self.numbers("ladder", i, t, "top", 1, 0.0)
        bottom = self.numbers("ladder", i, t, "bottom", 1)
        width = self.numbers("ladder", i, t, "width", 1, 0.5)
        standoff = self.numbers("ladder", i, t, "standoff", 1, 0.12)
        spacing = self.numbers("ladder", i, t, "rung_spacing", 1, 0.3)
        if None in (at, top, bottom, width, standoff, spacing):
            return None
        if bottom <= top or top < 0:
            self.error("ladder", i, "bottom", "bottom must be deeper than top, and top >= 0 m")
            return None
        if min(width, spacing) <= 0 or standoff <= RAIL_RADIUS_M:
            self.error("ladder", i, None, f"width and rung_spacing must be > 0 and standoff > "
                       f"{RAIL_RADIUS_M} m (the rails stand off the wall)")
            return None
        if outline is None:
            return None
        k = nearest_edge(outline, *at)
        un, ue = outline.u[k]
        if outline.distance(*at) > 0.05:
            self.error("ladder", i, "at", "at must be on a wall (within 5 cm): the ladder "
                       "hangs on it")
            return None
        if abs(un) > 1e-9 and abs(ue) > 1e-9:
            self.error("ladder", i, "at", "a ladder must be on a wall along n or e (its rungs "
                       "are boxes)")
            return None
        return Ladder(at, top, bottom, width, standoff, spacing)


def _ladder_parts(ladder: Ladder, outline: Polygon) -> tuple[list[Box], list[Cylinder]]:
    """A ladder's rails (cylinders) and rungs (boxes) at its wall."""
    k = nearest_edge(outline, *ladder.at)
    (un, ue), (mn, me) = outline.u[k], outline.left[k]
    cn, ce = ladder.at[0] + mn * ladder.standoff, ladder.at[1] + me * ladder.standoff
    half = ladder.width / 2
    rails = [Cylinder(cn + side * half * un, ce + side * half * ue, RAIL_RADIUS_M, ladder.top,
                      ladder.bottom, LADDER) for side in (-1, 1)]
    r = RAIL_RADIUS_M
    ext_n, ext_e = abs(un) * half + abs(mn) * r, abs(ue) * half + abs(me) * r
    count = int((ladder.bottom - ladder.top) / ladder.rung_spacing + 1e-9)
    rungs = [Box((cn - ext_n, ce - ext_e, d - r), (cn + ext_n, ce + ext_e, d + r), LADDER)
             for d in (ladder.top + ladder.rung_spacing * j for j in range(1, count + 1))]
    return rungs, rails


def _finite(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)

"""``rov map check FILE`` and ``rov map show FILE``: the world file, checked and drawn."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rovcore.world import LADDER, World, WorldFileError


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``map`` to ``rov``."""
    m = sub.add_parser("map", help="check or draw a pool's world file (rovcore/world.py)",
                       description="The pool's world file: the SITL's truth, the vehicle's map. "
                                   "Its format is in rovcore/world.py.")
    jobs = m.add_subparsers(dest="job", metavar="JOB", required=True)
    c = jobs.add_parser("check", help="say every mistake in FILE, one line each (exit 1)")
    c.add_argument("file")
    c.set_defaults(func=_check)
    s = jobs.add_parser("show", help="draw FILE from above as a PNG")
    s.add_argument("file")
    s.add_argument("-o", "--out", metavar="OUT.png",
                   help="the picture (default: FILE with .png for .toml)")
    s.set_defaults(func=_show)


def _load(path: str) -> World | None:
    try:
        return World.load(path)
    except WorldFileError as e:
        for line in e.lines:
            print(line, file=sys.stderr)
        return None


def _check(args: argparse.Namespace) -> int:
    world = _load(args.file)
    if world is None:
        return 1
    print(f"{args.file}: ok ({summary(world)})")
    return 0


def summary(world: World) -> str:
    """One line: the pool's size and what is in it."""
    (n0, n1), (e0, e1) = world.north, world.east
    lat, lon = world.origin
    parts = (f"{len(world.floors)} floor regions", f"{len(world.ladders)} ladders",
             f"{len(world.boxes)} boxes and {len(world.cylinders)} cylinders (a ladder's parts "
             "among them)")
    return (f"{n1 - n0:g} m x {e1 - e0:g} m, {len(world.outline)} corners, floor "
            f"{world.floor_depth:g} m, {', '.join(parts)}; (0, 0) at {lat:.6f}, {lon:.6f} deg")


def _show(args: argparse.Namespace) -> int:
    world = _load(args.file)
    if world is None:
        return 1
    out = Path(args.out) if args.out else Path(args.file).with_suffix(".png")
    draw_top_view(world, out, title=Path(args.file).name)
    print(f"rov map: {out}")
    return 0


def draw_top_view(world: World, out: Path, title: str = "") -> None:
    """A PNG of the pool from above: outline, floor depth shaded, objects, the origin."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.patches import Circle, Polygon, Rectangle

    (n0, n1), (e0, e1) = world.north, world.east
    # The floor's depth on a grid, seen as the first hit of a ray straight down.
    n = np.linspace(n0, n1, 200)
    e = np.linspace(e0, e1, max(2, int(200 * (e1 - e0) / (n1 - n0))))
    nn, ee = np.meshgrid(n, e)
    origins = np.stack([nn.ravel(), ee.ravel(), np.full(nn.size, 1e-3)], axis=-1)
    down = np.broadcast_to(np.array([0.0, 0.0, 1.0]), origins.shape)
    world_no_objects = World(world.floor_depth, world.outline, floors=world.floors)
    depth = world_no_objects.rays(origins, down, 1e3).reshape(nn.shape) + 1e-3
    inside = world.walls.contains_many(nn, ee)
    depth = np.where(inside, depth, np.nan)

    fig, ax = plt.subplots(figsize=(7, min(12.0, 1.0 + 6.0 * (n1 - n0) / (e1 - e0))))
    # East to the right, north up: a map.
    mesh = ax.pcolormesh(ee, nn, depth, cmap="Blues", vmin=0.0, vmax=world.floor_depth,
                         shading="auto")
    fig.colorbar(mesh, ax=ax, label="floor depth, m")
    ax.add_patch(Polygon([(p[1], p[0]) for p in world.outline], closed=True, fill=False,
                         lw=2, color="k"))
    for region in world.floors:
        ax.add_patch(Polygon([(p[1], p[0]) for p in region.polygon.points], closed=True,
                             fill=False, lw=1, ls="--", color="0.3"))
    for b in world.boxes:
        ax.add_patch(Rectangle((b.lo[1], b.lo[0]), b.hi[1] - b.lo[1], b.hi[0] - b.lo[0],
                               color="0.4" if b.kind == LADDER else "tab:orange"))
    for c in world.cylinders:
        ax.add_patch(Circle((c.e, c.n), max(c.radius, 0.05), color="0.4"))
    lat, lon = world.origin
    ax.plot([0.0], [0.0], "r+", ms=12, mew=2)
    ax.annotate(f"(0, 0): {lat:.6f}°, {lon:.6f}°", (0.0, 0.0), textcoords="offset points",
                xytext=(6, 6), color="r")
    ax.set_aspect("equal")
    ax.set_xlabel("east, m")
    ax.set_ylabel("north, m")
    ax.set_title(f"{title}  (floor {world.floor_depth:g} m)")
    margin = 0.05 * max(n1 - n0, e1 - e0)
    ax.set_xlim(e0 - margin, e1 + margin)
    ax.set_ylim(n0 - margin, n1 + margin)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)

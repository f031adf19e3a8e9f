"""The pool's world file and its geometry: the format, its mistakes, rays, clearance, contacts.

The hits are computed by hand on ``rovcore/worlds/l_pool.toml`` (an L: a basin n 0..20,
e 0..8 and an arm n 12..20, e 8..14, 3 m deep; a 1.2 m step to n = 4, a slope from 1.8 m at
n = 4 to 3 m at n = 8; a ladder on the arm's east wall at n = 16; a 0.5 m box at n 10, e 4).
"""

import math
import textwrap
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

import rovcore.world as world_module
from autopilot.cli import main as rov
from rovcore.vehicle import Vehicle
from rovcore.world import (
    CYLINDER,
    DEFAULT_ORIGIN,
    FLOOR,
    LADDER,
    SURFACE,
    WALL,
    WATER,
    Box,
    Cylinder,
    World,
    WorldFileError,
    rectangle,
)
from sitl.plant import Plant

L_POOL = Path(__file__).parents[2] / "rovcore" / "worlds" / "l_pool.toml"
S = math.sqrt(0.5)


@pytest.fixture(scope="module")
def lpool() -> World:
    return World.load(L_POOL)


def refusal(tmp_path, text: str) -> list[str]:
    f = tmp_path / "w.toml"
    f.write_text(text)
    with pytest.raises(WorldFileError) as e:
        World.load(f)
    return e.value.lines


# --- the format ------------------------------------------------------------------------------

def test_the_packaged_pool_is_the_rectangle_it_was_with_the_default_origin():
    w = World.load()
    assert w.floor_depth == 4.0 and w.north == (-12.5, 12.5) and w.east == (-6.25, 6.25)
    assert len(w.outline) == 4 and w.walls.is_convex
    assert w.boxes == (Box((5.5, -2.5, 3.0), (6.5, -1.5, 4.0)),)
    assert w.cylinders == (Cylinder(-5.0, 3.0, 0.25, 0.0, 4.0),)
    assert w.origin == DEFAULT_ORIGIN  # the file has no [origin]


def test_the_l_pool_reads_every_shape(lpool):
    assert lpool.floor_depth == 3.0 and lpool.origin == (52.2053, 0.1218)
    assert not lpool.walls.is_convex and lpool.walls.convex.count(False) == 1  # (12, 8)
    step, slope = lpool.floors
    assert step.depth_at(2.0, 5.0) == 1.2
    assert slope.depth_at(6.0, 1.0) == pytest.approx(2.4)  # half-way down the slope
    (ladder,) = lpool.ladders
    rails = [c for c in lpool.cylinders if c.kind == LADDER]
    rungs = [b for b in lpool.boxes if b.kind == LADDER]
    assert sorted(c.n for c in rails) == [15.75, 16.25]  # width 0.5 about n = 16
    assert all(c.e == pytest.approx(14 - 0.12) for c in rails)  # standoff from the e = 14 wall
    assert [round((b.lo[2] + b.hi[2]) / 2, 6) for b in rungs] == [0.3, 0.6, 0.9, 1.2, 1.5]


def test_the_example_in_the_module_docstring_is_a_valid_file(tmp_path):
    doc = world_module.__doc__
    example = textwrap.dedent(doc[doc.index("::\n") + 3:doc.index("The **outline**")])
    (tmp_path / "doc.toml").write_text(example)
    w = World.load(tmp_path / "doc.toml")
    assert [len(w.floors), len(w.ladders), len(w.cylinders)] == [2, 1, 3]  # a pillar, 2 rails


def test_the_origin_places_the_pool_on_earth(lpool):
    lat, lon = lpool.latlon(111.0, 68.0)
    assert lat == pytest.approx(52.2053 + 111.0 / 111319.5, abs=1e-6)  # ~111 km a degree
    assert lpool.ned(lat, lon) == pytest.approx((111.0, 68.0), abs=1e-6)


@pytest.mark.parametrize("text, line, words", [
    ("[pool]\ndepth = 4\nnorth = [1]\n", 3, "north must be 2"),
    ("[pool]\ndepth = -1\n", 2, "depth must be > 0"),
    ("[pool]\ndepth = 4\n\n[[box]]\ncenter = [0, 0, 1]\n", 4, "needs size"),
    ("[pool]\n[[box]]\ncenter = [0, 0, 1]\nsize = [1, 1, 1]\n[[box]]\ncenter = [1, 1]\n"
     "size = [1, 1, 1]\n", 6, "center must be 3"),
    ("[[cylinder]]\ncenter = [0, 0]\nradius = 0.2\ntop = 3\nbottom = 1\n", 5, "bottom must be"),
    ("[[cylinder]]\ncenter = [0, 0]\nradius = 1\nradus = 0.2\ntop = 0\nbottom = 1\n", 4,
     "unknown key radus in [[cylinder]] 1; the keys are bottom, center, radius, top"),
    ("[pools]\ndepth = 3\n", 1, "unknown table [pools]"),
    ("[pool\ndepth = 3\n", 1, "not valid TOML"),
    ("[[pool]]\ndepth = 3\n", 1, "one pair"),
    ("[pool]\noutline = [[0, 0], [10, 10], [10, 0], [0, 10]]\n", 2, "must not cross itself"),
    ("[pool]\noutline = [[0, 0], [10, 0]]\n", 2, "3 or more"),
    ("[pool]\nnorth = [0, 5]\noutline = [[0, 0], [5, 0], [5, 5]]\n", 3, "not both"),
    ("[pool]\ndepth = 2\n[[floor]]\npolygon = [[0, 0], [5, 0], [5, 5]]\ndepth = 3\n", 5,
     "between the surface and [pool] depth"),
    ("[[floor]]\npolygon = [[0, 0], [5, 0], [5, 5]]\ndepth = [1, 2]\n", 3, "needs along"),
    ("[[floor]]\npolygon = [[0, 0], [5, 0], [5, 5]]\ndepth = [1, 2]\nalong = [[1, 1], [1, 1]]\n",
     4, "two different"),
    ("[[ladder]]\nat = [0, 0]\nbottom = 1\n", 2, "on a wall"),
    ("[pool]\noutline = [[0, 0], [10, 0], [0, 10]]\n[[ladder]]\nat = [5, 5]\nbottom = 1\n", 4,
     "along n or e"),
    ("[[box]]\ncenter = [20, 0, 1]\nsize = [1, 1, 1]\n", 2, "outside the pool"),
    ("[origin]\nlatitude = 95\nlongitude = 0\n", 2, "within ±89"),
])
def test_each_mistake_is_refused_naming_its_line(tmp_path, text, line, words):
    (msg,) = refusal(tmp_path, text)
    assert msg.startswith(f"{tmp_path / 'w.toml'}:{line}: ") and words in msg, msg


def test_every_mistake_is_told_at_once_one_line_each(tmp_path):
    lines = refusal(tmp_path, "[pool]\ndepth = 0\n"            # 2
                              "\n[[box]]\ncenter = [0, 0, 1]\nsize = [1, -1, 1]\n"  # 6
                              "\n[[cylinder]]\ncenter = [1, 1]\nradius = 0.1\ntop = 0\n"  # 8
                              "\n[lamp]\n")                     # 13
    f = tmp_path / "w.toml"
    assert [ln.split(": ")[0] for ln in lines] == [f"{f}:13", f"{f}:2", f"{f}:6", f"{f}:8"]
    assert "unknown table [lamp]" in lines[0] and "needs bottom" in lines[3]


# --- rays ------------------------------------------------------------------------------------

@pytest.mark.parametrize("origin, direction, expected", [
    ((6.0, 6.0, 1.0), (S, S, 0.0), 2 * math.sqrt(2)),  # 45 deg at the basin's e = 8 wall
    ((6.0, 4.0, 1.5), (-1.0, 0.0, 0.0), 2.0),  # the step's face at n = 4 (1.2 .. 1.8 m)
    ((2.0, 4.0, 0.5), (0.0, 0.0, 1.0), 0.7),  # down onto the step
    ((6.0, 4.0, 0.5), (0.0, 0.0, 1.0), 1.9),  # down onto the slope: 1.8 + 0.3 * 2
    ((10.0, 4.0, 2.0), (-1.0, 0.0, 0.0), 10.0 - (4.0 + 0.2 / 0.3)),  # along it, into it
    ((16.0, 10.0, 0.6), (0.0, 1.0, 0.0), 13.86 - 10.0),  # a rung, in front of the wall
    ((16.25, 10.0, 1.0), (0.0, 1.0, 0.0), 13.86 - 10.0),  # a rail
    ((16.0, 10.0, 1.0), (0.0, 1.0, 0.0), 4.0),  # between the rungs: the wall
    ((10.9, 7.0, 2.5), (S, S, 0.0), math.sqrt(2)),  # just short of the inner corner: e = 8
    ((11.1, 7.0, 2.5), (S, S, 0.0), 7 * math.sqrt(2)),  # just past it: on to e = 14
    ((16.0, 10.0, 2.5), (-1.0, 0.0, 0.0), 4.0),  # the arm's n = 12 wall
    ((10.0, 2.0, 2.0), (0.0, 0.0, -1.0), 2.0),  # the surface
    ((10.0, 6.0, 2.4), (0.0, -1.0, 0.0), 6.0),  # over the box (e 3.75 .. 4.25, d 2.5 .. 3)
    ((10.0, 6.0, 2.7), (0.0, -1.0, 0.0), 1.75),  # its face
])
def test_rays_hit_what_a_hand_computes(lpool, origin, direction, expected):
    assert lpool.ray(origin, direction, 30.0) == pytest.approx(expected, abs=1e-9)
    assert lpool.rays(np.array(origin), np.array([direction]), 30.0)[0] == lpool.ray(
        origin, direction, 30.0)
    assert lpool.ray(origin, direction, expected - 0.01) == math.inf  # beyond the range


def test_the_camera_learns_what_was_hit_and_its_normal(lpool):
    o = np.array([6.0, 4.0, 1.5])
    d = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0],
                  [0.0, 0.0, 1.0]])
    d[4] = (0.6, 0.0, 0.8)
    hits = lpool.cast(o, d, 50.0)
    assert hits.kind.tolist() == [WALL, FLOOR, SURFACE, WALL, FLOOR]
    assert (hits.normal_n[0], hits.normal_e[0], hits.normal_d[0]) == (1.0, 0.0, 0.0)  # step
    slope = np.array([0.3, 0.0, -1.0]) / math.sqrt(1.09)
    got = [(hits.normal_n[i], hits.normal_e[i], hits.normal_d[i]) for i in (1, 4)]
    assert got == [pytest.approx(tuple(slope))] * 2
    assert (hits.normal_e[3], hits.normal_d[3]) == (-1.0, 0.0)  # the e = 8 wall
    far = lpool.cast(o, np.array([[0.0, 1.0, 0.0]]), 1.0)
    assert far.kind[0] == WATER and far.t[0] == 1.0
    rail = lpool.cast(np.array([16.25, 10.0, 1.0]), np.array([[0.0, 1.0, 0.0]]), 30.0)
    assert rail.kind[0] == LADDER and rail.normal_e[0] == pytest.approx(-1.0)
    pool = World.load()
    pillar = pool.cast(np.array([-5.0, 0.0, 2.0]), np.array([[0.0, 1.0, 0.0]]), 30.0)
    assert pillar.kind[0] == CYLINDER and pillar.t[0] == pytest.approx(2.75)


def test_ray_and_rays_agree_one_origin_or_many_and_in_float32(lpool):
    rng = np.random.default_rng(3)
    origins = np.column_stack([rng.uniform(0.5, 19.5, 400), rng.uniform(0.5, 7.5, 400),
                               rng.uniform(0.05, 1.15, 400)])
    dirs = rng.standard_normal((400, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    one_by_one = np.array([lpool.ray(o, d, 25.0) for o, d in zip(origins, dirs, strict=True)])
    assert np.array_equal(lpool.rays(origins, dirs, 25.0), one_by_one)
    assert np.array_equal(lpool.rays(origins[7], dirs, 25.0),
                          [lpool.ray(origins[7], d, 25.0) for d in dirs])
    # A localiser's shape: P candidate positions by B beams, in one call.
    grid = lpool.rays(origins[:5, None, :], dirs[:40], 25.0)
    assert grid.shape == (5, 40)
    assert np.array_equal(grid[3], lpool.rays(origins[3], dirs[:40], 25.0))
    kinds = lpool.cast(origins[:5, None, :], dirs[:40], 25.0).kind
    assert np.array_equal(kinds[3], lpool.cast(origins[3], dirs[:40], 25.0).kind)
    f32 = lpool.rays(origins[7], dirs.astype(np.float32), 25.0)
    assert f32.dtype == np.float32
    assert np.allclose(f32, lpool.rays(origins[7], dirs, 25.0), atol=1e-3, equal_nan=False)
    assert np.isfinite(one_by_one).mean() > 0.8  # most rays meet something within 25 m


# --- clearance and contacts ------------------------------------------------------------------

def test_clearance_is_never_more_than_the_nearest_ray_hit(lpool):
    """The surface is no obstacle: only the rays that hit something else count."""
    rng = np.random.default_rng(5)
    dirs = rng.standard_normal((500, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    points = np.column_stack([rng.uniform(0, 20, 300), rng.uniform(0, 14, 300),
                              rng.uniform(0.0, 3.0, 300)])
    water = 0
    for p in points:
        c = lpool.clearance(tuple(p))
        in_water = lpool.walls.contains(p[0], p[1]) and lpool.rays(p, dirs, 30.0).min() > 0
        if in_water and not any(b.lo[0] <= p[0] <= b.hi[0] and b.lo[1] <= p[1] <= b.hi[1]
                                and b.lo[2] <= p[2] <= b.hi[2] for b in lpool.boxes):
            if all(p[2] < f.depth_at(p[0], p[1]) or not f.polygon.contains(p[0], p[1])
                   for f in lpool.floors):
                water += 1
                hits = lpool.cast(p, dirs, 30.0)
                assert c <= hits.t[hits.kind != SURFACE].min() + 1e-9, p
        if not lpool.walls.contains(p[0], p[1]):  # in the solid of the L's notch
            assert c <= 0.0, p
    assert water > 150


@pytest.mark.parametrize("point, normal, depth", [
    ((11.95, 7.95, 2.0), (0.0, -1.0, 0.0), 0.05),  # beside the inner corner: the e = 8 wall
    ((12.05, 8.05, 2.0), (1.0, 0.0, 0.0), 0.05),  # in the arm beside it: the n = 12 wall
    ((12.05, 7.95, 2.0), (S, -S, 0.0), 0.1 - math.hypot(0.05, 0.05)),  # facing it: the corner
    ((4.05, 4.0, 1.5), (1.0, 0.0, 0.0), 0.05),  # the step's face
    ((4.05, 4.0, 1.1), None, None),  # above the step's lip: the lip
    ((2.0, 4.0, 1.15), (0.0, 0.0, -1.0), 0.05),  # on the step
])
def test_contacts_at_an_inner_corner_and_a_step(lpool, point, normal, depth):
    hits = lpool.contacts([point], 0.1)
    if normal is None:  # the lip (4, 4, 1.2) is 0.112 m away: nothing
        assert hits == []
        assert lpool.contacts([(4.05, 4.0, 1.15)], 0.1)[0][0] == pytest.approx((S, 0.0, -S))
        return
    assert len(hits) == 1, hits
    assert hits[0][0] == pytest.approx(normal) and hits[0][1] == pytest.approx(depth)


def test_contacts_on_a_slope_and_a_ladder_rung(lpool):
    (normal, depth), = lpool.contacts([(6.0, 1.0, 2.35)], 0.1)
    assert normal == pytest.approx((0.3 / math.sqrt(1.09), 0.0, -1 / math.sqrt(1.09)))
    assert depth == pytest.approx(0.1 - 0.05 / math.sqrt(1.09))
    (normal, depth), = lpool.contacts([(16.0, 13.8, 0.6)], 0.1)  # the rung at 0.6 m
    assert normal == pytest.approx((0.0, -1.0, 0.0)) and depth == pytest.approx(0.04)


def test_the_plant_cannot_leave_the_l_through_its_inner_corner(lpool):
    """A current pushes the vehicle at the inner corner, towards the solid between the arms."""
    vehicle = Vehicle.load()
    plant = Plant(vehicle, lpool)
    plant.reset((13.0, 7.0, 2.0), euler=(0.0, 0.0, math.radians(135)))
    plant.current_ned = (-0.8, 0.8, 0.0)
    r = vehicle.diameter / 2
    for _ in range(100 * 30):
        plant.advance(0.01, [0.0] * 5)
        n, e, _ = plant.truth().pos_ned
        assert lpool.walls.contains(n, e), (n, e)
        assert math.hypot(n - 12.0, e - 8.0) > r - 0.02, (n, e)  # the hull stops at the corner
    assert plant.collisions > 0
    assert lpool.clearance(plant.truth().pos_ned) < vehicle.length / 2  # pressed into it


def test_a_rectangle_as_an_outline_is_the_same_pool():
    box, cyl = Box((4.0, -1.0, 1.0), (5.0, 1.0, 3.0)), Cylinder(-4.0, 0.0, 0.5, 0.0, 4.0)
    w = World(4.0, rectangle((-10.0, 10.0), (-5.0, 5.0)), (box,), (cyl,))
    o = (0.0, 0.0, 2.0)
    assert w.ray(o, (1, 0, 0), 30) == 4.0 and w.ray(o, (-1, 0, 0), 30) == 3.5
    assert w.ray((0.0, 0.9, 2.0), (1, 0, 0), 30) == 4.0  # grazing the box
    assert w.ray((0.0, 1.1, 2.0), (1, 0, 0), 30) == 10.0  # just past it
    assert w.ray((0.0, 0.0, 0.5), (S, 0, S), 30) == pytest.approx(3.5 / S)  # floor, not box
    assert w.ray((0.0, 0.0, -0.1), (0, 0, -1), 30) == 0.0  # out of the water: at once


# --- rov map, rov autopilot --map --------------------------------------------------------------

def test_rov_map_check_says_ok_or_every_mistake(tmp_path, capsys):
    assert rov(["map", "check", str(L_POOL)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{L_POOL}: ok (20 m x 14 m, 6 corners, floor 3 m, 2 floor regions")
    assert out.count("\n") == 1
    bad = tmp_path / "bad.toml"
    bad.write_text("[pool]\ndepth = -3\n[[box]]\ncenter = [0, 0]\nsize = [1, 1, 1]\n")
    assert rov(["map", "check", str(bad)]) == 1
    err = capsys.readouterr().err.splitlines()
    assert [ln.split(": ")[0] for ln in err] == [f"{bad}:2", f"{bad}:4"]


def test_rov_map_show_draws_the_pool(tmp_path, capsys):
    out = tmp_path / "l.png"
    assert rov(["map", "show", str(L_POOL), "-o", str(out)]) == 0
    image = matplotlib.image.imread(out)
    assert image.shape[0] > 400 and image.shape[1] > 400
    # Shaded: the step, the slope and the deep floor are different blues.
    colours = np.unique((image[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 50


def test_rov_autopilot_refuses_a_bad_map_one_line_per_mistake(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[pool]\ndepth = -3\n[[cylinder]]\ncenter = [0, 0]\nradius = 0\ntop = 0\n"
                   "bottom = 1\n")
    # The board address would fail to open if it were ever reached.
    assert rov(["autopilot", "--map", str(bad), "--board", "carrier-pigeon"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"rov autopilot: {bad}:2: depth must be > 0 m (d is down)",
                   f"rov autopilot: {bad}:5: radius must be > 0 m"]

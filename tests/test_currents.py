"""Current fields: analytic fields' properties, ROMS (Vtransform 1 and 2) and CF files written
here with xarray, the real CROCO Benguela model, and bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.cost import TravelTime
from bench.errors import CurrentsError, UsageError, WorldError
from bench.lattice_problem import get_lattice_problem
from bench.plugins import load_registry
from bench.problem import Budget, Problem
from bench.status import PlanStatus
from currents.file import FileCurrents
from currents.ocean_files import roms_level_elevations
from planners.aco import ACOPSO
from planners.lattice_optimum import LatticeOptimum
from tests.conftest import shared_file
from tests.test_costs import dijkstra
from worlds.ocean_model import OceanModelWorld

REGISTRY = load_registry()


def paper():
    return REGISTRY.make_world_factory("paper").build()


# -- analytic fields ------------------------------------------------------------------------------
@settings(max_examples=20, deadline=None)
@given(
    name=st.sampled_from(["uniform", "shear", "double_gyre", "eddy", "tidal"]),
    speed=st.floats(0.05, 2.0),
    t=st.floats(0.0, 2e5),
)
def test_max_speed_bounds_every_field(name: str, speed: float, t: float) -> None:
    world = paper()
    key = {"uniform": "u", "shear": "u", "tidal": "u"}.get(name, "speed")
    field = REGISTRY.make_currents(name, **{key: speed}).build(world)
    rng = np.random.default_rng(0)
    pts = rng.uniform(world.bounds[0], world.bounds[1], (2000, 3))
    c = field.velocity(pts, t)
    assert c.shape == (2000, 3) and np.all(np.isfinite(c))
    assert np.linalg.norm(c, axis=1).max() <= field.max_speed * (1 + 1e-12)
    assert field.max_speed == pytest.approx(speed) or name == "tidal"


def test_double_gyre_is_divergence_free_and_periodic() -> None:
    world = paper()
    field = REGISTRY.make_currents("double_gyre", speed=0.8, period_s=7200.0).build(world)
    rng = np.random.default_rng(1)
    pts = rng.uniform(world.bounds[0] + 500, world.bounds[1] - 500, (300, 3))
    h = 1.0
    for t in (0.0, 1800.0, 5000.0):
        du = field.velocity(pts + [h, 0, 0], t)[:, 0] - field.velocity(pts - [h, 0, 0], t)[:, 0]
        dv = field.velocity(pts + [0, h, 0], t)[:, 1] - field.velocity(pts - [0, h, 0], t)[:, 1]
        assert np.abs((du + dv) / (2 * h)).max() < 1e-8
    np.testing.assert_allclose(field.velocity(pts, 100.0), field.velocity(pts, 7300.0), atol=1e-12)
    assert not field.steady and field.time_scale_s == 7200.0
    deep = pts.copy()
    deep[:, 2] = world.surface_z - 2000.0
    shallow = deep.copy()
    shallow[:, 2] = world.surface_z - 1000.0
    ratio = np.linalg.norm(field.velocity(deep, 0), axis=1) / np.linalg.norm(field.velocity(shallow, 0), axis=1)
    np.testing.assert_allclose(ratio, math.exp(-1.0), rtol=1e-9)  # decay depth 1000 m


def test_eddy_peak_and_direction() -> None:
    world = paper()
    field = REGISTRY.make_currents("eddy", speed=0.7, core_radius_m=2000.0, centre="11000,10000", decay_depth_m=None).build(world)
    r = np.linspace(10.0, 10_000.0, 4000)
    pts = np.column_stack([11000.0 + r, np.full_like(r, 10000.0), np.full_like(r, 1000.0)])
    c = field.velocity(pts)
    speed = np.linalg.norm(c, axis=1)
    assert speed.max() == pytest.approx(0.7, rel=1e-4)
    assert r[speed.argmax()] == pytest.approx(1.1209 * 2000.0, rel=2e-3)
    assert np.all(c[:, 1] > 0) and np.allclose(c[:, 0], 0)  # counter-clockwise: east of it, north
    far = 1.0 / (2 * np.pi * r[-1]) * field.gamma
    assert speed[-1] == pytest.approx(far, rel=1e-6)  # a point vortex far away


def test_shear_and_tidal() -> None:
    world = paper()
    shear = REGISTRY.make_currents("shear", u=0.6, bottom_u=0.1).build(world)
    z = np.array([world.surface_z, world.surface_z / 2, 0.0])
    c = shear.velocity(np.column_stack([np.full(3, 5000.0), np.full(3, 5000.0), z]))
    np.testing.assert_allclose(c[:, 0], [0.6, 0.35, 0.1])
    tidal = REGISTRY.make_currents("tidal", u=0.5, mean_v=0.1, period_s=1000.0).build(world)
    c = tidal.velocity(np.zeros((3, 3)), np.array([0.0, 250.0, 500.0]))
    np.testing.assert_allclose(c[:, :2], [[0.5, 0.1], [0.0, 0.1], [-0.5, 0.1]], atol=1e-12)
    assert tidal.uniform and not tidal.steady


# -- synthetic ROMS and CF files --------------------------------------------------------------------
NY, NX, NK = 8, 9, 3
S_RHO = np.array([-5 / 6, -1 / 2, -1 / 6])
CS_RHO = np.array([-0.7, -0.3, -0.05])
HC, H, ZETA1 = 50.0, 1500.0, 0.4
ANGLE = 0.3


def east_north(t: int, k: int) -> tuple[float, float]:
    """The synthetic model's current at record t, level k (uniform in space)."""
    return 0.2 + 0.1 * k, -0.1 * (1 + t)


def write_roms(path: Path, vtransform: int, engine: str = "scipy", nan_in_water: bool = False) -> None:
    lon1 = 10.0 + 0.1 * np.arange(NX)
    lat1 = -30.0 + 0.1 * np.arange(NY)
    lon, lat = np.meshgrid(lon1, lat1)
    mask = np.ones((NY, NX))
    mask[:, 7:] = 0.0  # land along the east
    mask_u = mask[:, :-1] * mask[:, 1:]
    mask_v = mask[:-1] * mask[1:]
    u = np.zeros((2, NK, NY, NX - 1))
    v = np.zeros((2, NK, NY - 1, NX))
    for t in range(2):
        for k in range(NK):
            e, n = east_north(t, k)
            # grid components: the inverse of the rotation by the XI axis' angle to east
            u[t, k] = (e * math.cos(ANGLE) + n * math.sin(ANGLE)) * mask_u
            v[t, k] = (-e * math.sin(ANGLE) + n * math.cos(ANGLE)) * mask_v
    if nan_in_water:
        u[1, 1, 3, 2] = np.nan
    ds = xr.Dataset(
        {
            "u": (("time", "s_rho", "eta_rho", "xi_u"), u, {"units": "meter second-1"}),
            "v": (("time", "s_rho", "eta_v", "xi_rho"), v, {"units": "meter second-1"}),
            "h": (("eta_rho", "xi_rho"), np.full((NY, NX), H), {"units": "meter"}),
            "mask_rho": (("eta_rho", "xi_rho"), mask),
            "angle": (("eta_rho", "xi_rho"), np.full((NY, NX), ANGLE), {"units": "radians"}),
            "zeta": (("time", "eta_rho", "xi_rho"), np.stack([np.zeros((NY, NX)), np.full((NY, NX), ZETA1)])),
            "lon_rho": (("eta_rho", "xi_rho"), lon),
            "lat_rho": (("eta_rho", "xi_rho"), lat),
            "Cs_rho": (("s_rho",), CS_RHO),
            "hc": HC,
            "Vtransform": float(vtransform),
            "time": (("time",), np.array([0.0, 2.0]), {"units": "hours since 2020-01-01"}),
        },
        coords={"s_rho": S_RHO},
    )
    ds.to_netcdf(path, engine=engine)


def level_z(vtransform: int, k: int, zeta: float) -> float:
    """Independent s-coordinate formulas (Shchepetkin and McWilliams; ROMS wiki)."""
    s, cs = S_RHO[k], CS_RHO[k]
    if vtransform == 1:
        z0 = HC * s + (H - HC) * cs
        return z0 + zeta * (1 + z0 / H)
    z0 = (HC * s + H * cs) / (HC + H)
    return zeta + (zeta + H) * z0


@pytest.mark.parametrize("vtransform, engine", [(1, "scipy"), (2, "h5netcdf")])
def test_synthetic_roms(tmp_path: Path, vtransform: int, engine: str) -> None:
    path = tmp_path / f"roms{vtransform}.nc"
    write_roms(path, vtransform, engine)
    world = OceanModelWorld(path=str(path)).build()
    assert world.summary(100.0)["land_fraction"] == pytest.approx(2 / 9, abs=0.08)
    field = world.currents.build(world)
    assert field.time_scale_s == 7200.0  # "hours since": two hours
    lon, lat, surface = 10.3, -29.65, world.surface_z
    x, y = world.geo.to_world(lon, lat)
    # the world's +y is true north turned by the meridian convergence: measured by projecting
    x2, y2 = world.geo.to_world(lon, lat + 1e-4)
    gamma = math.atan2(-(x2 - x), y2 - y)
    for t_index, t in ((0, 0.0), (1, 7200.0)):
        zeta = ZETA1 * t_index
        for k in range(NK):
            z = surface + level_z(vtransform, k, zeta)
            c = field.velocity(np.array([[x, y, z]]), t)[0]
            e, n = east_north(t_index, k)
            want = [e * math.cos(gamma) - n * math.sin(gamma), e * math.sin(gamma) + n * math.cos(gamma)]
            np.testing.assert_allclose(c[:2], want, atol=1e-6)
        mid = surface + (level_z(vtransform, 0, zeta) + level_z(vtransform, 1, zeta)) / 2
        c = field.velocity(np.array([[x, y, mid]]), t)[0]
        assert math.hypot(*c[:2]) == pytest.approx(math.hypot(0.25, east_north(t_index, 0)[1]), rel=1e-6)
    # half-way in time: the mean of the records (level 2, whose depth moves little)
    z2 = surface + level_z(vtransform, 2, ZETA1 / 2)
    c = field.velocity(np.array([[x, y, z2]]), 3600.0)[0]
    assert math.hypot(*c[:2]) == pytest.approx(math.hypot(0.4, -0.15), rel=1e-3)
    # land is land (NaN), and the coast is not slowed by the zeros the model stores on land
    xl, yl = world.geo.to_world(10.75, -29.65)
    assert np.isnan(field.velocity(np.array([[xl, yl, surface - 500]]))).all()
    xc, yc = world.geo.to_world(10.58, -29.65)
    c = field.velocity(np.array([[xc, yc, surface + level_z(vtransform, 2, 0.0)]]), 0.0)[0]
    # (1e-6: the grid nodes' east/north are turned by slightly different convergence angles)
    assert math.hypot(*c[:2]) == pytest.approx(math.hypot(*east_north(0, 2)), rel=1e-6)
    assert world.heightfield.height_at(xl, yl) >= surface  # solid up to the surface and above


def test_roms_level_formulas_match_the_wiki() -> None:
    h = np.array([[80.0, 1500.0]])
    zeta = np.array([[[0.3, -0.2]]])
    for vt in (1, 2):
        z = roms_level_elevations(h, zeta, S_RHO, CS_RHO, HC, vt)
        for k in range(NK):
            for i, (hh, zz) in enumerate(zip(h[0], zeta[0, 0], strict=True)):
                s, cs = S_RHO[k], CS_RHO[k]
                if vt == 1:
                    z0 = HC * s + (hh - HC) * cs
                    want = z0 + zz * (1 + z0 / hh)
                else:
                    want = zz + (zz + hh) * (HC * s + hh * cs) / (HC + hh)
                assert z[0, k, 0, i] == pytest.approx(want)


def write_cf(path: Path, depth_units: str = "m", engine: str = "h5netcdf", hole: bool = False) -> None:
    """CMEMS-like: uo/vo (time, depth, latitude, longitude), land and below-seabed as fill."""
    lon = np.linspace(4.6, 5.4, 9)
    lat = np.linspace(49.8, 50.2, 9)
    depth_m = np.array([5.0, 500.0, 1500.0])
    uo = np.zeros((2, 3, 9, 9))
    vo = np.zeros((2, 3, 9, 9))
    for t in range(2):
        for k in range(3):
            uo[t, k] = 0.3 - 0.1 * k + 0.2 * t
            vo[t, k] = 0.1
    uo[:, :, :, -2:] = np.nan  # land along the east edge
    vo[:, :, :, -2:] = np.nan
    uo[:, 2, :2, :] = np.nan  # the seabed is shallower than 1500 m in the south
    vo[:, 2, :2, :] = np.nan
    if hole:
        uo[0, 1, 4, 4] = np.nan
    scale = {"m": 1.0, "km": 1e-3}[depth_units]
    ds = xr.Dataset(
        {
            "uo": (("time", "depth", "latitude", "longitude"), uo, {"units": "m s-1", "standard_name": "eastward_sea_water_velocity"}),
            "vo": (("time", "depth", "latitude", "longitude"), vo, {"units": "m s-1", "standard_name": "northward_sea_water_velocity"}),
        },
        coords={
            "time": ("time", [0.0, 24.0], {"units": "hours since 1950-01-01"}),
            "depth": ("depth", depth_m * scale, {"units": depth_units, "positive": "down"}),
            "latitude": ("latitude", lat, {"units": "degrees_north"}),
            "longitude": ("longitude", lon, {"units": "degrees_east"}),
        },
    )
    encoding = {v: {"_FillValue": -999.0} for v in ("uo", "vo")}
    ds.to_netcdf(path, engine=engine, encoding=encoding)


@pytest.mark.parametrize("units", ["m", "km"])
def test_synthetic_cf_product(tmp_path: Path, units: str) -> None:
    path = tmp_path / f"cmems_{units}.nc"
    write_cf(path, units)
    world = paper()  # 22 x 20 km, anchored at 5 E, 50 N: inside the product
    field = REGISTRY.make_currents("file", path=str(path), anchor="5,50").build(world)
    surface = world.surface_z
    centre = (world.bounds[0] + world.bounds[1]) / 2
    for depth, k in ((5.0, 0), (500.0, 1)):
        c = field.velocity(np.array([[centre[0], centre[1], surface - depth]]), 0.0)[0]
        assert math.hypot(*c[:2]) == pytest.approx(math.hypot(0.3 - 0.1 * k, 0.1), rel=1e-9)
    c = field.velocity(np.array([[centre[0], centre[1], surface - 250.0]]), 12 * 3600.0)[0]
    u = 0.3 - 0.1 * (250.0 - 5.0) / (500.0 - 5.0) + 0.2 * 0.5  # linear in depth and in time
    assert math.hypot(*c[:2]) == pytest.approx(math.hypot(u, 0.1), rel=1e-9)
    # deeper than the deepest level the column holds its deepest value (here 1500 m, 0.1 m/s)
    c = field.velocity(np.array([[centre[0], centre[1], 10.0]]), 0.0)[0]
    assert c[0] == pytest.approx(0.1, abs=1e-3)
    assert field.describe()["world_coverage"] == 1.0


def test_bad_current_files(tmp_path: Path) -> None:
    world = paper()
    no_uv = tmp_path / "no_uv.nc"
    xr.Dataset({"temp": (("y", "x"), np.zeros((3, 3)))}).to_netcdf(no_uv, engine="scipy")
    cases = [
        ({"path": str(no_uv), "anchor": "5,50"}, "no current velocities"),
        ({"path": str(tmp_path / "missing.nc"), "anchor": "5,50"}, "not found"),
    ]
    far = tmp_path / "far.nc"
    write_cf(far)
    cases.append(({"path": str(far), "anchor": "120,-10"}, "does not overlap"))
    cases.append(({"path": str(far)}, "anchor=lon,lat"))
    hole = tmp_path / "hole.nc"
    write_cf(hole, hole=True)
    cases.append(({"path": str(hole), "anchor": "5,50"}, "NaN"))
    roms_nan = tmp_path / "roms_nan.nc"
    write_roms(roms_nan, 2, nan_in_water=True)
    cases.append(({"path": str(roms_nan), "anchor": "10.4,-29.6"}, "NaN or missing in the water"))
    garbage = tmp_path / "garbage.nc"
    garbage.write_bytes(b"\x00garbage" * 40)
    cases.append(({"path": str(garbage), "anchor": "5,50"}, "not a netCDF"))
    for params, needle in cases:
        with pytest.raises(CurrentsError) as info:
            FileCurrents(**params).build(world)
        assert isinstance(info.value, UsageError)
        assert needle in str(info.value) and "\n" not in str(info.value), str(info.value)
    with pytest.raises(WorldError, match="ROMS/CROCO"):
        OceanModelWorld(path=str(far)).build()


# -- the real CROCO Benguela model -----------------------------------------------------------------
def croco_world(**kwargs):
    return OceanModelWorld(path=str(shared_file("croco_his.nc")), **kwargs).build()


def test_croco_land_and_defaults() -> None:
    world = croco_world()
    world.check_endpoints(100.0)
    summary = world.summary(100.0)
    assert 0.2 < summary["land_fraction"] < 0.3 and summary["max_scale_error_pct"] < 0.5
    land_x, land_y = world.geo.to_world(20.0, -30.0)  # the Northern Cape
    sea_x, sea_y = world.geo.to_world(10.0, -35.0)  # the Cape Basin
    assert world.heightfield.height_at(land_x, land_y) >= world.surface_z
    assert world.surface_z - world.heightfield.height_at(sea_x, sea_y) > 3000.0
    with pytest.raises(WorldError, match="on land"):
        croco_world(start_geo="20,-30,100")
    goal = croco_world(start_geo="9,-32,500", goal_geo="12,-34,800")
    assert goal.start[2] == pytest.approx(goal.surface_z - 500.0)
    # 20 planes between the endpoints: the goal's plane is within a plane of the goal
    assert abs(goal.goal[0] - goal.start[0]) / goal.lattice_spacing[0] == pytest.approx(round(abs(goal.goal[0] - goal.start[0]) / goal.lattice_spacing[0]))


def test_croco_currents_on_water_points() -> None:
    path = shared_file("croco_his.nc")
    world = croco_world()
    field = world.currents.build(world)
    raw = xr.open_dataset(path, engine="scipy", decode_times=False)
    u, v, mask = raw.u.values[1], raw.v.values[1], raw.mask_rho.values
    angle = raw.angle.values
    hits = 0
    for j, i in ((10, 10), (20, 15), (30, 25), (35, 8), (15, 30)):
        if not mask[j - 1 : j + 2, i - 1 : i + 2].all():
            continue
        x, y = world.geo.to_world(float(raw.lon_rho[j, i]), float(raw.lat_rho[j, i]))
        z_top = world.surface_z + float(roms_level_elevations(raw.h.values[j:j+1, i:i+1], raw.zeta.values[1:2, j:j+1, i:i+1], raw.s_rho.values, raw.Cs_rho.values, float(raw.hc), 2)[0, -1, 0, 0])
        c = field.velocity(np.array([[x, y, z_top]]), float(raw.time[1]))[0]
        # independent: average the staggered points around each rho point, rotate by `angle`,
        # then compare speeds with the range over the 3 x 3 neighbourhood (interpolation bound)
        ur = (u[-1, j - 1 : j + 2, i - 1 : i + 2] + u[-1, j - 1 : j + 2, i - 2 : i + 1]) / 2
        vr = (v[-1, j - 1 : j + 2, i - 1 : i + 2] + v[-1, j - 2 : j + 1, i - 1 : i + 2]) / 2
        a = angle[j - 1 : j + 2, i - 1 : i + 2]
        speed = np.hypot(ur * np.cos(a) - vr * np.sin(a), ur * np.sin(a) + vr * np.cos(a))
        assert speed.min() - 1e-6 <= math.hypot(*c[:2]) <= speed.max() + 1e-6
        hits += 1
    assert hits >= 3
    assert field.max_speed == pytest.approx(0.42, abs=0.03)


def test_croco_time_optimum_is_exact_and_not_beaten() -> None:
    world = croco_world(steady=True)  # the 3-day record, frozen: a steady anisotropic cost
    field = world.currents.build(world)
    assert field.steady
    problem = Problem(world, world.start, world.goal, cost=TravelTime(), currents=field,
                      budget=Budget(max_iterations=15))  # fmt: skip
    best = LatticeOptimum().plan(problem)
    assert best.status is PlanStatus.EXACT
    lp = get_lattice_problem(problem, best.stats["window"][0], best.stats["window"][1])
    assert best.stats["lattice_cost"] == pytest.approx(dijkstra(lp, problem), rel=1e-12)
    ants = ACOPSO(n_iterations=15).plan(problem)
    assert ants.cost >= best.cost - 1e-6
    for point in best.path:
        assert world.heightfield.height_at(point[0], point[1]) < world.surface_z  # never on land


def test_ocean_figures(tmp_path: Path) -> None:
    from bench.report.ocean import arrow_grid, arrows_3d, plan_view

    path = tmp_path / "roms.nc"
    write_roms(path, 2)
    world = OceanModelWorld(path=str(path)).build()
    field = world.currents.build(world)
    gx, gy, u, v = arrow_grid(world, field, 500.0, 0.0, n=8)
    land = world.heightfield.height_at(gx, gy) >= world.surface_z
    assert np.isnan(u[land]).all() and np.isfinite(u[~land]).all()
    fig = plan_view(world, {"straight": np.stack([world.start, world.goal])}, field, "time")
    fig.savefig(tmp_path / "plan.png")
    assert "cost optimised: time" in fig.axes[0].get_title()
    assert len(arrows_3d(world, field)) == 1

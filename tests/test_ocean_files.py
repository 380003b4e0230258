"""Ocean files as they come (issue 18): ROMS/CROCO velocities on the rho points (an A-grid)
against the same data on the Arakawa-C points, with and without `angle` and masks; CF surface
products in either longitude convention, across the antimeridian, with descending latitudes and
CF times; the depth and time policies, their one-line warnings and what the field records; land
in a current file reported as land; bad files as one line and exit 2; the real CROCO file
written as an A-grid."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.currents import ExtrapolationWarning
from bench.errors import ConfigError, CurrentsError
from bench.experiment import Entry, Experiment
from bench.harness import prepare_campaign, run_experiment
from bench.plugins import load_registry
from bench.vehicle import Vehicle
from currents.file import FileCurrents, load_model
from currents.ocean_files import read_model
from tests.conftest import shared_file
from tests.test_currents import (
    ANGLE,
    CS_RHO,
    HC,
    NK,
    NX,
    NY,
    S_RHO,
    ZETA1,
    H,
    east_north,
    write_roms,
)
from worlds.ocean_model import OceanModelWorld

REGISTRY = load_registry()
ROOT = Path(__file__).resolve().parents[1]


def paper():
    return REGISTRY.make_world_factory("paper").build()


# -- ROMS on the rho points (A-grid) ---------------------------------------------------------------
def write_roms_rho(path: Path, *, angle: bool = True, mask: bool = True, nan_land: bool = False,
                   engine: str = "scipy", lonlat: tuple[np.ndarray, np.ndarray] | None = None,
                   angle_value: float = ANGLE) -> None:
    """The data of `test_currents.write_roms` with u/v already on the rho points (grid
    components), as subsetting tools write them; land is 0 (ROMS) or NaN (a fill value)."""
    if lonlat is None:
        lon, lat = np.meshgrid(10.0 + 0.1 * np.arange(NX), -30.0 + 0.1 * np.arange(NY))
    else:
        lon, lat = lonlat
    land = np.zeros((NY, NX), bool)
    land[:, 7:] = True
    u = np.zeros((2, NK, NY, NX))
    v = np.zeros((2, NK, NY, NX))
    for t in range(2):
        for k in range(NK):
            e, n = east_north(t, k)
            u[t, k] = e * math.cos(angle_value) + n * math.sin(angle_value)
            v[t, k] = -e * math.sin(angle_value) + n * math.cos(angle_value)
    u[..., land] = np.nan if nan_land else 0.0
    v[..., land] = np.nan if nan_land else 0.0
    rho = ("eta_rho", "xi_rho")
    variables = {
        "u": (("time", "s_rho", *rho), u, {"units": "meter second-1"}),
        "v": (("time", "s_rho", *rho), v, {"units": "meter second-1"}),
        "h": (rho, np.full((NY, NX), H), {"units": "meter"}),
        "zeta": (("time", *rho), np.stack([np.zeros((NY, NX)), np.full((NY, NX), ZETA1)])),
        "lon_rho": (rho, lon),
        "lat_rho": (rho, lat),
        "Cs_rho": (("s_rho",), CS_RHO),
        "hc": HC,
        "Vtransform": 2.0,
        "time": (("time",), np.array([0.0, 2.0]), {"units": "hours since 2020-01-01"}),
    }
    if mask:
        variables["mask_rho"] = (rho, (~land).astype(float))
    if angle:
        variables["angle"] = (rho, np.full((NY, NX), angle_value), {"units": "radians"})
    xr.Dataset(variables, coords={"s_rho": S_RHO}).to_netcdf(path, engine=engine)


def sample_points(world, n: int = 400, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = world.bounds[0].copy(), world.bounds[1].copy()
    lo[2] = world.surface_z - H
    return rng.uniform(lo, hi, (n, 3))


@pytest.mark.parametrize("mask, nan_land, engine", [(True, False, "scipy"), (False, True, "h5netcdf"), (True, True, "scipy")])
def test_rho_point_roms_is_the_c_grid_field(tmp_path: Path, mask: bool, nan_land: bool, engine: str) -> None:
    """The same model state written on the C-grid and on the rho points gives one world and one
    field (the synthetic state is uniform in space, so averaging loses nothing)."""
    c_path, a_path = tmp_path / "c.nc", tmp_path / "a.nc"
    write_roms(c_path, 2)
    write_roms_rho(a_path, mask=mask, nan_land=nan_land, engine=engine)
    assert "A-grid" in read_model(a_path).layout and "Arakawa-C" in read_model(c_path).layout
    worlds = [OceanModelWorld(path=str(p)).build() for p in (c_path, a_path)]
    np.testing.assert_array_equal(worlds[0].heightfield.z, worlds[1].heightfield.z)
    fields = [w.currents.build(w) for w in worlds]
    points = sample_points(worlds[0])
    for t in (0.0, 3600.0, 7200.0, 9000.0):
        c, a = (f.velocity(points, t) for f in fields)
        np.testing.assert_allclose(a, c, atol=1e-9)
        assert np.isnan(c).any() and np.isfinite(c).any()  # land and water both met
    # the known state at a water point (level 2 of record 0), through the A-grid file
    x, y = worlds[1].geo.to_world(10.3, -29.65)
    z = worlds[1].surface_z + (HC * S_RHO[2] + H * CS_RHO[2]) / (HC + H) * H
    got = fields[1].velocity(np.array([[x, y, z]]), 0.0)[0]
    assert math.hypot(*got[:2]) == pytest.approx(math.hypot(*east_north(0, 2)), rel=1e-6)


def test_roms_without_angle_turns_by_the_grid_geometry(tmp_path: Path) -> None:
    """A grid rotated by 0.3 rad: without `angle` the reader measures the xi lines' direction
    from lon_rho/lat_rho and gets east/north within the grid's curvature."""
    a = 0.3
    j, i = np.mgrid[0:NY, 0:NX].astype(float)
    step, lat0 = 0.05, -30.0
    lat = lat0 + step * (i * math.sin(a) + j * math.cos(a))
    lon = 10.0 + step * (i * math.cos(a) - j * math.sin(a)) / np.cos(np.radians(lat))
    with_angle, without = tmp_path / "angle.nc", tmp_path / "no_angle.nc"
    write_roms_rho(with_angle, lonlat=(lon, lat), angle_value=a)
    write_roms_rho(without, lonlat=(lon, lat), angle=False, angle_value=a)
    for path, tol in ((with_angle, 1e-9), (without, 2e-3)):
        data = read_model(path)
        for t in range(2):
            for k in range(NK):
                e, n = east_north(t, k)
                water = data.water
                assert np.abs(data.east[t, k + 1][water] - e).max() < tol
                assert np.abs(data.north[t, k + 1][water] - n).max() < tol
    assert "the file has no angle" in read_model(without).layout


def test_real_croco_as_an_a_grid_loads_to_the_same_currents(tmp_path: Path) -> None:
    """The Benguela CROCO file, averaged onto its rho points the way xroms/OpenDrift do (edge
    values repeated, land zeros included) and written as an A-grid: the same currents wherever
    the averaging saw only water, and close to them at the coast."""
    his = shared_file("croco_his.nc")
    ds = xr.open_dataset(his, decode_times=False)
    u, v = ds["u"].values, ds["v"].values
    u_pad = np.concatenate([u[..., :1], u, u[..., -1:]], axis=-1)
    v_pad = np.concatenate([v[..., :1, :], v, v[..., -1:, :]], axis=-2)
    u_rho = 0.5 * (u_pad[..., :-1] + u_pad[..., 1:])
    v_rho = 0.5 * (v_pad[..., :-1, :] + v_pad[..., 1:, :])
    staggered = [n for n in ds.variables if {"xi_u", "eta_v"} & set(ds[n].dims)]
    rho = ("time", "s_rho", "eta_rho", "xi_rho")
    subset = ds.drop_vars(staggered).assign(
        u=(rho, u_rho, dict(ds["u"].attrs)), v=(rho, v_rho, dict(ds["v"].attrs)))
    a_path = tmp_path / "croco_rho.nc"
    subset.to_netcdf(a_path, engine="scipy")
    ds.close()
    original, a_grid = (OceanModelWorld(path=str(p)).build() for p in (his, a_path))
    assert "A-grid" in read_model(a_path).layout
    fc, fa = original.currents.build(original), a_grid.currents.build(a_grid)
    mask = xr.open_dataset(his, decode_times=False)["mask_rho"].values > 0.5
    lon = xr.open_dataset(his, decode_times=False)["lon_rho"].values
    lat = xr.open_dataset(his, decode_times=False)["lat_rho"].values
    interior = np.zeros_like(mask)  # a 5 x 5 block of water: no coastal average reaches it
    for jj in range(2, mask.shape[0] - 2):
        for ii in range(2, mask.shape[1] - 2):
            interior[jj, ii] = mask[jj - 2 : jj + 3, ii - 2 : ii + 3].all()
    x, y = original.geo.to_world(lon[interior], lat[interior])
    depth = np.full(x.shape, original.surface_z - 150.0)  # in the water column everywhere
    (x0, y0), (x1, y1) = original.bounds[0, :2], original.bounds[1, :2]
    inside = (x > x0) & (x < x1) & (y > y0) & (y < y1)
    deep = inside & (original.heightfield.height_at(np.clip(x, x0, x1), np.clip(y, y0, y1)) < depth - 50.0)
    pts = np.column_stack([x, y, depth])[deep]
    assert len(pts) > 100
    for t in (0.0, 259200.0):  # record 0 is the model at rest
        c, a = fc.velocity(pts, t), fa.velocity(pts, t)
        assert np.isfinite(c).all() and (t == 0.0 or np.abs(c).max() > 0.05)
        assert np.abs(a - c).max() < 1e-5  # float32 data: the same numbers
    everywhere = sample_points(original, 2000)
    c, a = fc.velocity(everywhere, 259200.0), fa.velocity(everywhere, 259200.0)
    both = np.isfinite(c).all(axis=1) & np.isfinite(a).all(axis=1)
    np.testing.assert_array_equal(np.isfinite(c).all(axis=1), np.isfinite(a).all(axis=1))
    # the coast: the naive average halves a current next to land (|c| <= 0.42 m/s)
    assert np.abs(a[both] - c[both]).max() < 0.25 and np.median(np.abs(a[both] - c[both])) < 1e-5


# -- CF products -----------------------------------------------------------------------------------
def pattern(lon: np.ndarray, lat: np.ndarray, lon_c: float, lat_c: float) -> tuple[np.ndarray, np.ndarray]:
    """A current linear in lon/lat (bilinear interpolation is exact): east, north in m/s."""
    dlon = (np.asarray(lon) - lon_c + 180.0) % 360.0 - 180.0
    dlat = np.asarray(lat) - lat_c
    return 0.25 + 0.2 * dlon + 0.1 * dlat, -0.1 + 0.15 * dlon - 0.05 * dlat


def write_surface_cf(path: Path, lon: np.ndarray, lat: np.ndarray, lon_c: float, lat_c: float, *,
                     days: np.ndarray | None = None, depths=(0.494025,), engine: str = "h5netcdf",
                     land=None, speed_units: str = "m s-1", scale: float = 1.0, names=("uo", "vo"),
                     packed: bool = True, standard: bool = True, time_units: str = "days since 1950-01-01",
                     ) -> None:
    """A Copernicus-Marine-like file: int16 uo/vo with scale_factor and _FillValue, `depth` in
    m (positive down), `time` in days since 1950-01-01; the same currents at every level and
    record unless `days` says otherwise (record r adds 0.1 r m/s to east)."""
    days = np.array([26663.0]) if days is None else np.asarray(days, float)
    lon2, lat2 = np.meshgrid(lon, lat)
    e, n = pattern(lon2, lat2, lon_c, lat_c)
    shape = (len(days), len(depths), len(lat), len(lon))
    uo = np.broadcast_to(e, shape) + 0.1 * np.arange(len(days))[:, None, None, None]
    vo = np.broadcast_to(n, shape).copy()
    uo = uo * scale
    vo = vo * scale
    if land is not None:
        uo[..., land(lon2, lat2)] = np.nan
        vo[..., land(lon2, lat2)] = np.nan
    dims = ("time", "depth", "latitude", "longitude")
    east_attrs, north_attrs = {"units": speed_units}, {"units": speed_units}
    if standard:
        east_attrs["standard_name"] = "eastward_sea_water_velocity"
        north_attrs["standard_name"] = "northward_sea_water_velocity"
    ds = xr.Dataset(
        {names[0]: (dims, uo, east_attrs), names[1]: (dims, vo, north_attrs)},
        coords={
            "time": ("time", days, {"units": time_units, "calendar": "gregorian"}),
            "depth": ("depth", np.asarray(depths, float), {"units": "m", "positive": "down"}),
            "latitude": ("latitude", lat, {"units": "degrees_north"}),
            "longitude": ("longitude", lon, {"units": "degrees_east"}),
        },
    )
    encoding = {"dtype": "int16", "scale_factor": 0.001 * scale, "_FillValue": -32767} if packed else {}
    ds.to_netcdf(path, engine=engine, encoding={names[0]: encoding, names[1]: encoding})


def field_on_paper(path: Path, anchor: str, **params):
    return FileCurrents(path=str(path), anchor=anchor, **params).build(paper())


def speeds_against_pattern(field, world, anchor_lon: float, anchor_lat: float) -> float:
    """Largest |speed - pattern speed| over the world's water (rotation invariant)."""
    pts = sample_points(world, 300, seed=3)
    c = field.velocity(pts, 0.0)
    lon, lat = field_frame(world, anchor_lon, anchor_lat).to_lonlat(pts[:, 0], pts[:, 1])
    e, n = pattern(lon, lat, anchor_lon, anchor_lat)
    return float(np.abs(np.hypot(c[:, 0], c[:, 1]) - np.hypot(e, n)).max())


def field_frame(world, lon: float, lat: float):
    from currents.file import world_frame

    return world_frame(world, f"{lon},{lat}")


@settings(max_examples=8, deadline=None)
@given(centre=st.floats(-179.0, 359.0), lat_c=st.floats(-60.0, 60.0), descending=st.booleans())
def test_longitude_conventions_give_one_field(tmp_path_factory, centre: float, lat_c: float, descending: bool) -> None:
    """A region written in 0..360, in -180..180 (across the antimeridian where it is one) and
    with either latitude order is one field, and that field is the file's values (a current
    linear in lon/lat, which bilinear interpolation reproduces), not its first column."""
    folder = tmp_path_factory.mktemp("conventions")
    east360 = (centre % 360.0) + np.arange(-0.4, 0.41, 0.05)
    lat = lat_c + np.arange(-0.3, 0.31, 0.05)
    lat = lat[::-1] if descending else lat
    files = []
    for label, lon in (("0_360", east360 % 360.0), ("180", (east360 + 180.0) % 360.0 - 180.0)):
        path = folder / f"{label}.nc"
        write_surface_cf(path, lon, lat, centre, lat_c, packed=False)  # the same numbers in both
        files.append(path)
    world = paper()
    anchor = f"{(centre + 180.0) % 360.0 - 180.0},{lat_c}"
    fields = [FileCurrents(path=str(p), anchor=anchor).build(world) for p in files]
    pts = sample_points(world, 200, seed=1)
    np.testing.assert_allclose(fields[0].velocity(pts, 0.0), fields[1].velocity(pts, 0.0), atol=1e-12)
    assert fields[0].describe()["world_coverage"] == 1.0
    assert speeds_against_pattern(fields[1], world, centre, lat_c) < 1e-4  # the projection bends lon/lat lines a little


def test_cf_times_are_dates_and_interpolate(tmp_path: Path) -> None:
    path = tmp_path / "daily.nc"
    days = 26663.0 + np.arange(25)  # 2023-01-01 .. 2023-01-25, daily
    write_surface_cf(path, np.linspace(4.6, 5.4, 9), np.linspace(50.2, 49.8, 9), 5.0, 50.0, days=days)
    field = field_on_paper(path, "5,50")
    assert field.info["time_span"] == "25 records, 2023-01-01 00:00 .. 2023-01-25 00:00 (24.0 d)"
    assert field.time_scale_s == 86400.0 and not field.steady
    centre = np.array([[11000.0, 10000.0, 1999.8]])
    u0 = field.velocity(centre, 0.0)[0]
    u_half = field.velocity(centre, 43200.0)[0]
    u1 = field.velocity(centre, 86400.0)[0]
    np.testing.assert_allclose(u_half, (u0 + u1) / 2, atol=1e-12)
    assert math.hypot(*(u1 - u0)[:2]) == pytest.approx(0.1, abs=2e-3)  # record 1 adds 0.1 m/s east


@pytest.mark.parametrize("names, standard", [(("uo", "vo"), False), (("water_u", "water_v"), False),
                                             (("east_current", "north_current"), True)])
def test_cf_names_many_levels_and_hours(tmp_path: Path, names, standard: bool) -> None:
    """CMEMS uo/vo, HYCOM water_u/water_v (by name alone) and any pair with the standard names;
    40 levels down to 3,900 m, HYCOM's "hours since 2000-01-01 00:00:00"."""
    path = tmp_path / "product.nc"
    depths = np.r_[0.0, np.geomspace(2.0, 3900.0, 39)]
    write_surface_cf(path, np.linspace(4.6, 5.4, 9), np.linspace(49.8, 50.2, 9), 5.0, 50.0, depths=depths,
                     days=np.array([201624.0, 201630.0]), names=names, standard=standard,
                     time_units="hours since 2000-01-01 00:00:00", engine="scipy", packed=False)
    field = field_on_paper(path, "5,50")
    assert field.info["levels"] == "40 levels, 0 .. 3,900 m"
    assert field.info["time_span"] == "2 records, 2023-01-01 00:00 .. 2023-01-01 06:00 (6.0 h)"
    assert field.extrapolations(paper(), Vehicle(), 0.0, 1.5) == []  # the levels reach the seabed
    e, n = pattern(5.0, 50.0, 5.0, 50.0)
    c = field.velocity(np.array([[11000.0, 10000.0, 500.0]]), 0.0)[0]
    assert math.hypot(*c[:2]) == pytest.approx(math.hypot(e, n), rel=1e-6)


# -- the depth and time policies -------------------------------------------------------------------
def two_level_file(tmp_path: Path) -> Path:
    path = tmp_path / "two_levels.nc"
    write_surface_cf(path, np.linspace(4.6, 5.4, 9), np.linspace(49.8, 50.2, 9), 5.0, 50.0,
                     days=26663.0 + np.arange(3), depths=(5.0, 100.0))
    return path


def test_depth_policies(tmp_path: Path) -> None:
    path = two_level_file(tmp_path)
    world = paper()
    at = lambda depth: np.array([[11000.0, 10000.0, world.surface_z - depth]])  # noqa: E731
    hold = field_on_paper(path, "5,50")
    level = hold.velocity(at(100.0), 0.0)[0]
    assert np.isfinite(level).all() and math.hypot(*level[:2]) > 0.2
    np.testing.assert_allclose(hold.velocity(at(1500.0), 0.0)[0], level, atol=1e-12)
    refuse = field_on_paper(path, "5,50", depth_policy="refuse")
    np.testing.assert_allclose(refuse.velocity(at(60.0), 0.0)[0], hold.velocity(at(60.0), 0.0)[0])
    assert np.isnan(refuse.velocity(at(101.0), 0.0)).all()
    assert "beyond the levels" in refuse.no_data_reasons(at(500.0), 0.0)[0]
    layer = field_on_paper(path, "5,50", depth_policy="surface_layer", surface_layer_m=300.0)
    np.testing.assert_allclose(layer.velocity(at(250.0), 0.0)[0], level, atol=1e-12)
    np.testing.assert_array_equal(layer.velocity(at(350.0), 0.0)[0], 0.0)
    assert layer.max_speed == hold.max_speed
    with pytest.raises(CurrentsError, match=r"surface_layer_m = 50 m is above the deepest level .*100 m"):
        field_on_paper(path, "5,50", depth_policy="surface_layer", surface_layer_m=50.0)


def test_time_policies(tmp_path: Path) -> None:
    path = two_level_file(tmp_path)  # records at 0, 1 and 2 days; record r adds 0.1 r m/s east
    centre = np.array([[11000.0, 10000.0, 1990.0]])
    hold = field_on_paper(path, "5,50")
    first, last = hold.velocity(centre, 0.0)[0], hold.velocity(centre, 2 * 86400.0)[0]
    np.testing.assert_allclose(hold.velocity(centre, 5 * 86400.0)[0], last)
    np.testing.assert_allclose(hold.velocity(centre, -86400.0)[0], first)
    refuse = field_on_paper(path, "5,50", time_policy="refuse")
    assert np.isnan(refuse.velocity(centre, 2 * 86400.0 + 1.0)).all()
    assert "outside the records" in refuse.no_data_reasons(centre, 3 * 86400.0)[0]
    periodic = field_on_paper(path, "5,50", time_policy="periodic")  # period: 3 days
    assert periodic.info["policies"]["time_period_s"] == 3 * 86400.0
    np.testing.assert_allclose(periodic.velocity(centre, 2.5 * 86400.0)[0], (first + last) / 2, atol=1e-12)
    for t in (0.25, 1.6):
        np.testing.assert_allclose(periodic.velocity(centre, (t + 3) * 86400.0)[0],
                                   periodic.velocity(centre, t * 86400.0)[0], atol=1e-12)
        np.testing.assert_allclose(periodic.velocity(centre, (t - 6) * 86400.0)[0],
                                   periodic.velocity(centre, t * 86400.0)[0], atol=1e-12)
    with pytest.raises(CurrentsError, match="shorter than the records"):
        field_on_paper(path, "5,50", time_policy="periodic", time_period_s=86400.0)


def test_extrapolations_are_stated_recorded_or_refused(tmp_path: Path) -> None:
    path = two_level_file(tmp_path)
    world, vehicle = paper(), Vehicle()
    hold = field_on_paper(path, "5,50")
    lines = hold.extrapolations(world, vehicle, 0.0, vehicle.speed)
    assert len(lines) == 1 and "below the deepest level" in lines[0] and "depth_policy 'hold'" in lines[0]
    assert hold.info["warnings"] == lines
    assert hold.info["policies"] == {"depth_policy": "hold", "surface_layer_m": None, "time_policy": "hold",
                                     "time_period_s": None, "steady": False}
    assert hold.info["inputs"] == [str(path.resolve())]
    assert field_on_paper(path, "5,50", depth_policy="refuse").extrapolations(world, vehicle, 0.0, 1.5) == []
    # t = 0 one hour before the last record: a 4-hour crossing outlasts the records
    late = field_on_paper(path, "5,50", depth_policy="refuse", time_origin_s=(26665.0 * 86400.0) - 3600.0)
    (line,) = late.extrapolations(world, vehicle, 0.0, vehicle.speed)
    assert "outlasts them" in line and "time_policy 'hold'" in line and "2023-01-02 23:00" in line
    strict = field_on_paper(path, "5,50", depth_policy="refuse", time_policy="refuse",
                            time_origin_s=(26665.0 * 86400.0) - 3600.0)
    with pytest.raises(CurrentsError, match="even the fastest passage"):
        strict.extrapolations(world, vehicle, 0.0, vehicle.speed)
    with pytest.raises(CurrentsError, match="is outside its records"):
        strict.extrapolations(world, vehicle, -3 * 86400.0, vehicle.speed)  # before the first record
    inside = field_on_paper(path, "5,50", depth_policy="refuse", time_policy="refuse")
    assert inside.extrapolations(world, vehicle, 3600.0, vehicle.speed) == []


# -- planning for time: the harness, the warnings once, the command line ---------------------------
def test_one_level_cf_file_plans_for_time_and_warns_once(tmp_path: Path) -> None:
    path = tmp_path / "cmems_surface.nc"
    write_surface_cf(path, np.linspace(4.6, 5.4, 17), np.linspace(50.2, 49.8, 17), 5.0, 50.0,
                     days=26663.0 + np.arange(25))
    exp = Experiment(planners=(Entry("lattice_optimum"), Entry("aco", {"n_iterations": 5})), trials=2, jobs=1,
                     time_limit=20.0, currents=Entry("file", {"path": str(path), "anchor": "5,50"}),
                     cost=Entry("time"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_dir, trials = run_experiment(exp, REGISTRY, tmp_path / "runs")
    said = [str(w.message) for w in caught if issubclass(w.category, ExtrapolationWarning)]
    assert len(said) == 1, said
    assert "1 level, at 0.494 m" in said[0] and "below the deepest level" in said[0]
    assert trials["success"].all() and (trials["status"] == "exact").all()
    assert np.isfinite(trials["travel_time_s"]).all()
    optimum = trials.loc[trials["planner"] == "lattice_optimum", "travel_time_s"].iloc[0]
    assert (trials["travel_time_s"] >= optimum * (1 - 1e-9)).all()
    still = Experiment(planners=(Entry("lattice_optimum"),), trials=1, jobs=1, reference="none", cost=Entry("time"))
    _, calm = run_experiment(still, REGISTRY, tmp_path / "still")
    assert not math.isclose(calm["travel_time_s"].iloc[0], optimum, rel_tol=1e-3)  # the current matters
    field = FileCurrents(path=str(path), anchor="5,50").build(paper())
    assert field.info["warnings"] == said
    recorded = json.loads((run_dir / "manifest.json").read_text())
    assert recorded["currents"]["paper"]["currents"]["extrapolations"] == said  # and in the manifest
    assert recorded["currents"]["paper"]["currents"]["policies"]["depth_policy"] == "hold"
    assert str(path.resolve()) in [f["path"] for f in recorded["inputs"]]


def test_rho_point_roms_plans_for_time_from_the_command_line(tmp_path: Path) -> None:
    """`bench run --world ocean_model --world-param path=<A-grid ROMS>` plans for time, warns
    once (its 2 hours of records against a half-day crossing) and finds the C-grid's optimum."""
    a_path, c_path = tmp_path / "roms_rho.nc", tmp_path / "roms_c.nc"
    write_roms_rho(a_path)
    write_roms(c_path, 2)
    proc = subprocess.run(
        [sys.executable, "-m", "bench.cli", "run", "--planners", "lattice_optimum", "--world", "ocean_model",
         "--world-param", f"path={a_path}", "--cost", "time", "--trials", "2", "--quiet",
         "--results-dir", str(tmp_path / "runs"), "--name", "rho"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300, env={"PYTHONPATH": str(ROOT), "PATH": ""},
    )
    assert proc.returncode == 0, proc.stderr
    said = [line for line in proc.stderr.splitlines() if line.startswith("warning: currents ")]
    assert len(said) == 1 and "outlasts them" in said[0] and "time_policy 'hold'" in said[0], proc.stderr
    (run_dir,) = (tmp_path / "runs").iterdir()
    rows = pd.read_parquet(run_dir / "runs.parquet")
    assert rows["success"].all() and (rows["currents"] == "file").all()
    exp = Experiment(planners=(Entry("lattice_optimum"),), trials=1, jobs=1, reference="none", cost=Entry("time"),
                     worlds=(Entry("ocean_model", {"path": str(c_path)}),))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        _, c_rows = run_experiment(exp, REGISTRY, tmp_path / "c")
    assert rows["travel_time_s"].iloc[0] == pytest.approx(c_rows["travel_time_s"].iloc[0], rel=1e-9)


# -- land in a current file ------------------------------------------------------------------------
@pytest.mark.parametrize("days", [(26663.0,), (26663.0, 26664.0)], ids=["steady", "time-varying"])
def test_land_in_a_current_file_is_reported_as_land(tmp_path: Path, days) -> None:
    lon, lat = np.linspace(4.6, 5.4, 33), np.linspace(49.8, 50.2, 17)
    wall, cape = tmp_path / "wall.nc", tmp_path / "cape.nc"
    full = (0.5, 2500.0)  # the levels cover the paper world's water: nothing to extrapolate
    write_surface_cf(wall, lon, lat, 5.0, 50.0, depths=full, days=days, land=lambda x, y: np.abs(x - 5.0) < 0.02)
    write_surface_cf(cape, lon, lat, 5.0, 50.0, depths=full, days=days, land=lambda x, y: x < 4.9)
    quiet: dict = {}
    exp = Experiment(planners=(Entry("lattice_optimum"),), trials=1, jobs=1, reference="none", cost=Entry("time"),
                     currents=Entry("file", {"path": str(wall), "anchor": "5,50", **quiet}))
    _, rows = run_experiment(exp, REGISTRY, tmp_path / "wall")
    row = rows.iloc[0]
    assert row["status"] == "infeasible" and not row["success"]
    assert "no current data (land in the current data (wall.nc: no water there))" in row["error"], row["error"]
    assert "stronger than the vehicle" not in row["error"]
    start_on_land = Experiment(planners=(Entry("lattice_optimum"),), trials=1,
                               currents=Entry("file", {"path": str(cape), "anchor": "5,50", **quiet}))
    with pytest.raises(ConfigError) as info:
        prepare_campaign(start_on_land, REGISTRY)
    assert "no current at the start" in str(info.value) and "land in the current data (cape.nc" in str(info.value)


def test_a_path_across_land_of_the_current_file_says_so(tmp_path: Path) -> None:
    """A planner that ignores the currents (t_over: up, across, down) flies through a band of
    the file's land across test_hills: the row says that its segment 2 meets land of the
    current data, not that the current is too strong."""
    faulty = load_registry([Path(__file__).parent / "plugins" / "faulty.py"])
    band = tmp_path / "band.nc"  # x = 4,300 .. 5,700 m of the 10 km world is land in the file
    write_surface_cf(band, np.linspace(4.9, 5.1, 81), np.linspace(49.95, 50.05, 41), 5.0, 50.0,
                     depths=(0.5, 2000.0), land=lambda x, y: np.abs(x - 5.0) < 0.01)
    exp = Experiment(planners=(Entry("t_over"),), worlds=(Entry("test_hills"),), trials=1, jobs=1, time_limit=1.0,
                     reference="none", cost=Entry("time"),
                     currents=Entry("file", {"path": str(band), "anchor": "5,50"}))
    _, rows = run_experiment(exp, faulty, tmp_path / "runs")
    row = rows.iloc[0]
    assert row["status"] == "infeasible" and row["collision_free"] and not row["success"]
    assert ("segment 2 of 3 meets no current data (land in the current data (band.nc: no water there))"
            in row["error"]), row["error"]


# -- bad input: one line, exit 2 -------------------------------------------------------------------
def cli(monkeypatch, capsys, *args: str) -> tuple[int, str, str]:
    """`bench ARGS` in this process (nothing here starts a trial): exit code, stdout, stderr."""
    from bench.cli import main

    monkeypatch.setattr(sys, "argv", ["bench", *args])
    code = 0
    try:
        main()
    except SystemExit as exc:
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def bad_files(tmp_path: Path) -> list[tuple[Path, str]]:
    lon, lat = np.linspace(4.6, 5.4, 9), np.linspace(49.8, 50.2, 9)
    cases = []
    empty = tmp_path / "zero_bytes.nc"
    empty.write_bytes(b"")
    cases.append((empty, "is empty (0 bytes)"))
    no_records = tmp_path / "no_records.nc"
    dims = ("time", "latitude", "longitude")
    xr.Dataset({"uo": (dims, np.zeros((0, 9, 9))), "vo": (dims, np.zeros((0, 9, 9)))},
               coords={"latitude": lat, "longitude": lon}).to_netcdf(no_records, engine="h5netcdf")
    cases.append((no_records, "uo is empty (time 0, latitude 9, longitude 9)"))
    hole = tmp_path / "hole.nc"
    write_surface_cf(hole, lon, lat, 5.0, 50.0, depths=(5.0, 50.0, 100.0), engine="scipy")
    with xr.open_dataset(hole, decode_times=False) as ds:
        holed = ds.load()
    holed["uo"][0, 1, 4, 4] = np.nan
    holed.to_netcdf(tmp_path / "holed.nc", engine="scipy")
    cases.append((tmp_path / "holed.nc", "NaN current values inside water columns"))
    infinite = tmp_path / "infinite.nc"
    ds = holed.copy(deep=True)
    ds["uo"][0, 0, 2, 2] = np.inf
    ds.to_netcdf(infinite, engine="scipy", encoding={"uo": {"dtype": "float64"}})
    cases.append((infinite, "1 uo values are infinite"))
    centimetres = tmp_path / "cm_as_m.nc"
    write_surface_cf(centimetres, lon, lat, 5.0, 50.0, scale=100.0)  # cm/s values, "m s-1" declared
    cases.append((centimetres, "are the units wrong (cm/s declared as m/s)?"))
    furlongs = tmp_path / "furlongs.nc"
    write_surface_cf(furlongs, lon, lat, 5.0, 50.0, speed_units="furlongs/fortnight")
    cases.append((furlongs, "has units 'furlongs/fortnight', which seabench does not know"))
    metres = tmp_path / "projected.nc"
    write_surface_cf(metres, 500_000.0 + 1000.0 * np.arange(9), lat, 5.0, 50.0)
    cases.append((metres, "longitudes 500,000 .. 508,000 are outside -180..360 degrees"))
    roms_nan = tmp_path / "roms_nan.nc"
    write_roms_rho(roms_nan)
    with xr.open_dataset(roms_nan, decode_times=False) as ds:
        bad = ds.load()
    bad["u"][1, 1, 3, 2] = np.nan
    bad.to_netcdf(tmp_path / "roms_rho_nan.nc", engine="scipy")
    cases.append((tmp_path / "roms_rho_nan.nc", "1 u values are NaN or missing in the water"))
    odd = tmp_path / "roms_odd.nc"
    bad.isel(xi_rho=slice(0, 5)).rename({"xi_rho": "xi_x"}).assign(
        lon_rho=bad["lon_rho"], lat_rho=bad["lat_rho"]).drop_vars(["mask_rho", "angle", "h", "zeta"]).to_netcdf(odd)
    cases.append((odd, "are neither on the rho points of lon_rho (8 x 9: an A-grid) nor on its Arakawa-C"))
    return cases


def test_bad_current_files_are_one_line_and_exit_2(tmp_path: Path, monkeypatch, capsys) -> None:
    for path, needle in bad_files(tmp_path):
        code, _, err = cli(monkeypatch, capsys, "world", "show", "paper", "--currents", "file",
                           "--current-param", f"path={path}", "--current-param", "anchor=5,50")
        lines = [line for line in err.splitlines() if line.strip()]
        assert code == 2 and len(lines) == 1 and lines[0].startswith("error: "), (path.name, err)
        assert needle in lines[0], (needle, lines[0])


@pytest.mark.parametrize("params, needle", [
    (["depth_policy='deep'"], "depth_policy must be one of ['hold', 'refuse', 'surface_layer'], got 'deep'"),
    (["depth_policy='surface_layer'"], "depth_policy 'surface_layer' needs surface_layer_m=<depth in m>"),
    (["surface_layer_m=50"], "surface_layer_m goes with depth_policy 'surface_layer' only"),
    (["depth_policy='surface_layer'", "surface_layer_m=nan"], "surface_layer_m must be a number, got NaN"),
    (["depth_policy='surface_layer'", "surface_layer_m=-5"], "surface_layer_m must be in (0, 11000], got -5"),
    (["time_policy='periodic'", "time_period_s=inf"], "time_period_s must be finite, got inf"),
    (["time_period_s=3600"], "time_period_s goes with time_policy 'periodic' only"),
    (["time_policy='sometimes'"], "time_policy must be one of ['hold', 'refuse', 'periodic']"),
])
def test_bad_policies_are_one_line_and_exit_2(tmp_path: Path, monkeypatch, capsys, params, needle) -> None:
    path = tmp_path / "ok.nc"
    write_surface_cf(path, np.linspace(4.6, 5.4, 9), np.linspace(49.8, 50.2, 9), 5.0, 50.0)
    extra = [x for p in params for x in ("--current-param", p)]
    code, _, err = cli(monkeypatch, capsys, "run", "--planners", "lattice_optimum", "--currents", "file",
                       "--current-param", f"path={path}", "--current-param", "anchor=5,50", *extra,
                       "--results-dir", str(tmp_path / "runs"))
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and needle in lines[0], err
    assert not (tmp_path / "runs").exists()


def test_a_start_outside_the_records_with_refuse_is_one_line(tmp_path: Path, monkeypatch, capsys) -> None:
    path = tmp_path / "daily.nc"
    write_surface_cf(path, np.linspace(4.6, 5.4, 9), np.linspace(49.8, 50.2, 9), 5.0, 50.0,
                     days=26663.0 + np.arange(5))
    before = (26663.0 - 1.0) * 86400.0  # t = 0 a day before the first record
    code, _, err = cli(monkeypatch, capsys, "run", "--planners", "lattice_optimum", "--currents", "file",
                       "--current-param", f"path={path}", "--current-param", "anchor=5,50",
                       "--current-param", "time_policy='refuse'", "--current-param", f"time_origin_s={before}",
                       "--current-param", "depth_policy='refuse'", "--results-dir", str(tmp_path / "runs"))
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1, err
    assert lines[0] == ("error: currents 'file' on world 'paper': no current at the start (1,000, 10,000, 800) at "
                        "start_time_s = 0 s: outside the records of daily.nc (5 records, 2023-01-01 00:00 .. "
                        "2023-01-05 00:00 (4.0 d); time_policy 'refuse')")


# -- bench world show ------------------------------------------------------------------------------
def test_world_show_lists_levels_records_and_what_it_extrapolates(tmp_path: Path, monkeypatch, capsys) -> None:
    path = tmp_path / "cmems.nc"
    write_surface_cf(path, np.linspace(4.6, 5.4, 9), np.linspace(49.8, 50.2, 9), 5.0, 50.0,
                     days=26663.0 + np.arange(25))
    code, out, err = cli(monkeypatch, capsys, "world", "show", "paper", "--currents", "file",
                         "--current-param", f"path={path}", "--current-param", "anchor=5,50")
    text = " ".join(out.split())
    assert code == 0, err
    for needle in ("current levels", "1 level, at 0.494 m", "current records",
                   "25 records, 2023-01-01 00:00 .. 2023-01-25 00:00 (24.0 d)", "depth_policy=hold",
                   "below the deepest level"):
        assert needle in text, needle
    roms = tmp_path / "roms.nc"
    write_roms_rho(roms)
    code, out, _ = cli(monkeypatch, capsys, "world", "show", "ocean_model", "--world-param", f"path={roms}")
    text = " ".join(out.split())
    assert code == 0 and "3 s-levels" in text and "(the whole water column)" in text
    assert "2 records, 2020-01-01 00:00 .. 2020-01-01 02:00 (2.0 h)" in text


def test_load_model_reads_the_ocean_model_world_policies(tmp_path: Path) -> None:
    """The ocean_model world passes its policies to its currents and records them."""
    roms = tmp_path / "roms.nc"
    write_roms_rho(roms)
    world = OceanModelWorld(path=str(roms), time_policy="periodic", time_period_s=86400.0).build()
    field = world.currents.build(world)
    assert field.info["policies"]["time_policy"] == "periodic" and field.period_s == 86400.0
    assert field.info["inputs"] == [str(roms.resolve())]
    assert load_model(str(roms)).n_levels == NK


def test_the_ocean_model_world_checks_its_current_policies(tmp_path: Path, monkeypatch, capsys) -> None:
    roms = tmp_path / "roms.nc"
    write_roms_rho(roms)
    for param, needle in (("time_period_s=3600", "time_period_s goes with time_policy 'periodic' only"),
                          ("depth_policy='deep'", "depth_policy must be one of"),
                          ("surface_layer_m=-1", "surface_layer_m must be in (0, 11000]")):
        code, _, err = cli(monkeypatch, capsys, "world", "show", "ocean_model", "--world-param", f"path={roms}",
                           "--world-param", param)
        lines = [line for line in err.splitlines() if line.strip()]
        assert code == 2 and len(lines) == 1 and needle in lines[0], err

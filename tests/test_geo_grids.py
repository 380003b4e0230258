"""Geographic grids in any longitude convention (issue 18, item 2).

The same region written as -180..180 or 0..360, across the antimeridian or the prime meridian,
with ascending or descending axes, must give the same world; its heights at known lon/lat points
must be the file's values within the resampling error; grids that one azimuthal projection cannot
serve are refused in one line.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.errors import WorldError
from bench.geo import GeoFrame, in_convention, lon_near, unwrap_longitudes
from tests.conftest import shared_file
from worlds.grid import GridWorld


def write_grid(path: Path, lon: np.ndarray, lat: np.ndarray, z: np.ndarray) -> Path:
    """netCDF-3 through xarray's scipy engine, CF degree units, `z(lat, lon)` as given."""
    import xarray as xr

    xr.Dataset(
        {"z": (("lat", "lon"), np.asarray(z, dtype=float), {"units": "m"})},
        coords={
            "lon": ("lon", np.asarray(lon, dtype=float), {"units": "degrees_east"}),
            "lat": ("lat", np.asarray(lat, dtype=float), {"units": "degrees_north"}),
        },
    ).to_netcdf(path, engine="scipy")
    return path


def as_180(lon: np.ndarray) -> np.ndarray:
    """Longitudes as a -180..180 file writes them (a grid across 180 is not monotonic then)."""
    return np.where(lon >= 180.0, lon - 360.0, lon)


def build(path: Path, **params) -> tuple:
    """The world and the warnings its build gave."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        world = GridWorld(path=str(path), **params).build()
    return world, [str(w.message) for w in caught]


def bounded_by_neighbours(world, lon: np.ndarray, lat: np.ndarray, z: np.ndarray,
                          points: list[tuple[int, int]], reach: int = 2) -> np.ndarray:
    """World elevation at source nodes (i, j), checked against the resampling bound, returned.

    The world is resampled bilinearly from the file and the seabed is linear on its triangles,
    so its height at a point is a convex combination of file values within two cells: it must
    lie between their minimum and maximum. A world that lost its columns (clamped longitudes)
    breaks this at once."""
    out = []
    for i, j in points:
        x, y = world.geo.to_world(lon[i], lat[j])
        height = float(world.heightfield.height_at(x, y)) - world.surface_z
        near = z[max(j - reach, 0): j + reach + 1, max(i - reach, 0): i + reach + 1]
        assert near.min() - 1e-6 <= height <= near.max() + 1e-6, (lon[i], lat[j], height, near)
        out.append(height)
    return np.array(out)


def inner_nodes(lon: np.ndarray, lat: np.ndarray, world, step: int = 3) -> list[tuple[int, int]]:
    """Source nodes well inside the world rectangle."""
    hf = world.heightfield
    out = []
    for j in range(2, len(lat) - 2, step):
        for i in range(2, len(lon) - 2, step):
            x, y = world.geo.to_world(lon[i], lat[j])
            if hf.x[0] + 1 < x < hf.x[-1] - 1 and hf.y[0] + 1 < y < hf.y[-1] - 1:
                out.append((i, j))
    return out


# -- synthetic: one region in every way of writing it -------------------------------------------
LON = np.round(170.0 + 0.1 * np.arange(201), 10)  # 170E .. 190E (170W): across the antimeridian
LAT = np.round(-5.0 + 0.1 * np.arange(81), 10)


def relief(lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """A deep basin with an island east of 180 (at 184E = 176W) and a seamount west of it."""
    lo, la = np.meshgrid(lon, lat)
    island = 6000.0 * np.exp(-((lo - 184.0) ** 2 + (la - 1.0) ** 2) / (2 * 0.8**2))
    mount = 2500.0 * np.exp(-((lo - 175.0) ** 2 + (la + 1.0) ** 2) / (2 * 0.6**2))
    return -4000.0 + island + mount + 40.0 * np.sin(3.0 * lo) * np.cos(2.0 * la)


@pytest.fixture(scope="module")
def antimeridian(tmp_path_factory) -> dict[str, tuple]:
    """The same grid as 0..360 and as -180..180, each with ascending and descending axes."""
    folder = tmp_path_factory.mktemp("antimeridian")
    z = relief(LON, LAT)
    files = {
        "0..360": (LON, LAT, z),
        "-180..180": (as_180(LON), LAT, z),
        "0..360 descending": (LON[::-1], LAT[::-1], z[::-1, ::-1]),
        "-180..180 descending lon": (as_180(LON)[::-1], LAT, z[:, ::-1]),
    }
    return {name: build(write_grid(folder / f"{k}.nc", *axes)) for k, (name, axes) in enumerate(files.items())}


def test_one_region_in_every_convention_is_one_world(antimeridian) -> None:
    reference, _ = antimeridian["0..360"]
    for name, (world, _) in antimeridian.items():
        np.testing.assert_allclose(world.heightfield.z, reference.heightfield.z, atol=1e-6, err_msg=name)
        np.testing.assert_allclose(world.bounds, reference.bounds, atol=1e-6)
        np.testing.assert_allclose(world.start, reference.start, atol=1e-6)
        np.testing.assert_allclose(world.goal, reference.goal, atol=1e-6)
        # the same frame: the same lon/lat lands on the same world x/y in each
        lon, lat = np.array([171.3, 180.0, -178.2, 189.5]), np.array([-4.1, 0.0, 2.2, 4.9])
        np.testing.assert_allclose(np.column_stack(world.geo.to_world(lon, lat)),
                                   np.column_stack(reference.geo.to_world(lon, lat)), atol=1e-6)


def test_the_range_is_reported_in_the_files_convention(antimeridian) -> None:
    for name, (world, _) in antimeridian.items():
        summary = world.summary(100.0)
        west, east = summary["lon_range"]
        assert summary["lon_convention"] == name.split()[0]
        if name.startswith("0..360"):
            assert 170.0 <= west < east <= 190.0
        else:  # crossing the antimeridian: west > east, both in -180..180
            assert 170.0 <= west <= 180.0 and -180.0 <= east <= -170.0
        assert (east - west) % 360.0 == pytest.approx(20.0, abs=0.2)  # the inscribed rectangle
        assert summary["lat_range"][0] >= -5.0 and summary["lat_range"][1] <= 5.0 + 1e-9
        start_lon, goal_lon = summary["start_geo"][0], summary["goal_geo"][0]
        low = -180.0 if name.startswith("-180") else 0.0
        assert low <= start_lon < low + 360.0 and low <= goal_lon < low + 360.0
        assert float(in_convention(start_lon, low)) == start_lon


def test_the_island_east_of_180_keeps_its_land(antimeridian) -> None:
    """The issue's bug: np.interp clamped 176W to the first column and the island vanished."""
    z = relief(LON, LAT)
    for name, (world, _) in antimeridian.items():
        assert world.summary(100.0)["land_fraction"] > 0.005, name
        island_i, island_j = int(np.argmin(np.abs(LON - 184.0))), int(np.argmin(np.abs(LAT - 1.0)))
        heights = bounded_by_neighbours(world, LON, LAT, z, [(island_i, island_j)])
        assert heights[0] > 0.0  # above sea level: land
        points = inner_nodes(LON, LAT, world, step=7)
        assert len(points) > 50
        values = bounded_by_neighbours(world, LON, LAT, z, points)
        expected = np.array([z[j, i] for i, j in points])
        assert np.median(np.abs(values - expected)) < 15.0  # 11 km cells on a smooth relief


@settings(max_examples=8, deadline=None)
@given(west=st.floats(-179.0, 359.0), lat0=st.floats(-60.0, 60.0))
def test_any_longitude_in_both_conventions_gives_one_world(tmp_path_factory, west: float,
                                                           lat0: float) -> None:
    """Wherever a 3 x 2 degree grid lies (across 0, across 180, or neither), writing it in the
    other convention (and unwrapping it as a file would) changes nothing."""
    folder = tmp_path_factory.mktemp("anywhere")
    lon = west + 0.25 * np.arange(13)
    lat = lat0 + 0.25 * np.arange(9)
    z = -3000.0 + 800.0 * np.sin(np.arange(13))[None, :] * np.cos(np.arange(9))[:, None]
    written_360 = np.where(lon < 0.0, lon + 360.0, np.where(lon >= 360.0, lon - 360.0, lon))
    a, _ = build(write_grid(folder / "a.nc", written_360, lat, z))
    b, _ = build(write_grid(folder / "b.nc", as_180(written_360), lat, z))
    np.testing.assert_allclose(a.heightfield.z, b.heightfield.z, atol=1e-6)
    np.testing.assert_allclose(a.bounds, b.bounds, atol=1e-6)
    ra, rb = a.summary(100.0)["lon_range"], b.summary(100.0)["lon_range"]
    np.testing.assert_allclose(np.mod(np.subtract(ra, rb) + 180.0, 360.0) - 180.0, 0.0, atol=1e-6)
    values = bounded_by_neighbours(a, lon, lat, z, [(6, 4), (3, 2), (9, 6)])
    assert np.all(np.isfinite(values))


def test_longitude_helpers() -> None:
    assert unwrap_longitudes(np.array([170.0, 180.0, -170.0, -160.0])).tolist() == [170, 180, 190, 200]
    assert unwrap_longitudes(np.array([-160.0, -170.0, 180.0, 170.0])).tolist() == [-160, -170, -180, -190]
    plain = np.array([0.1, 0.2, 0.3])
    assert unwrap_longitudes(plain) is plain or np.array_equal(unwrap_longitudes(plain), plain)
    assert lon_near(np.array([-170.0, 10.0, 350.0]), 180.0).tolist() == [190.0, 10.0, 350.0]
    exact = np.array([2.123456789, 4.99])
    assert np.array_equal(lon_near(exact, 2.5), exact)  # nothing to move: bit for bit
    frame = GeoFrame(190.0, 20.0, lon_west=0.0)
    assert frame.lon_range([185.0, 195.0]) == [185.0, 195.0]
    assert GeoFrame(-170.0, 20.0).lon_range([185.0, 195.0]) == [-175.0, -165.0]
    assert GeoFrame(-175.0, 0.0).lon_range([170.0, 180.0]) == [170.0, 180.0]  # east edge 180


# -- a real grid moved into other conventions ------------------------------------------------------
def guinea_bay() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The file's own axes and values (lon 0..5 E, lat 0..5 N, 5 arc-minute ETOPO5)."""
    import xarray as xr

    with xr.open_dataset(shared_file("guinea_bay.nc"), engine="scipy") as ds:
        return (np.asarray(ds.x.values, float), np.asarray(ds.y.values, float),
                np.asarray(ds.z.values, float))


@pytest.mark.parametrize("shift", [177.5, -2.5], ids=["across-180", "across-0"])
def test_guinea_bay_moved_across_a_seam_keeps_the_files_heights(tmp_path, shift: float) -> None:
    """ETOPO5's Gulf of Guinea moved to 177.5E..177.5W (across the antimeridian) or to
    2.5W..2.5E (across the prime meridian), written in both conventions (one of which is not
    monotonic as written) and descending: the world's heights at the file's nodes are the file's
    values within the resampling bound, and equal those of the world from the original file (the
    projection depends on longitude differences only)."""
    lon, lat, z = guinea_bay()
    original, _ = build(shared_file("guinea_bay.nc"))
    moved = lon + shift  # 177.5..182.5 or -2.5..2.5, continuous
    in_360 = np.where(moved < 0.0, moved + 360.0, moved)  # 177.5..182.5 / 357.5..360, 0..2.5
    in_180 = as_180(moved)  # 177.5..180, -179.9..-177.5 / -2.5..2.5
    variants = {"0..360": (in_360, lat, z), "-180..180": (in_180, lat, z),
                "descending": (in_180[::-1], lat[::-1], z[::-1, ::-1])}
    for k, (name, axes) in enumerate(variants.items()):
        world, _ = build(write_grid(tmp_path / f"g{k}.nc", *axes))
        np.testing.assert_allclose(world.heightfield.z, original.heightfield.z, atol=1e-6, err_msg=name)
        np.testing.assert_allclose(world.bounds, original.bounds, atol=1e-6)
        points = inner_nodes(moved, lat, world, step=4)
        assert len(points) > 150
        values = bounded_by_neighbours(world, moved, lat, z, points)
        expected = np.array([z[j, i] for i, j in points])
        assert np.median(np.abs(values - expected)) < 60.0, name  # ETOPO5 relief, 9 km cells
        summary = world.summary(100.0)
        west, east = summary["lon_range"]
        assert (west - (lon[0] + shift)) % 360.0 < 0.01 or (west - (lon[0] + shift)) % 360.0 > 359.99
        assert (east - (lon[-1] + shift)) % 360.0 < 0.01 or (east - (lon[-1] + shift)) % 360.0 > 359.99
        assert summary["max_scale_error_pct"] == pytest.approx(
            original.summary(100.0)["max_scale_error_pct"], rel=1e-6)
    # land: ETOPO5 has none here, so put the sea surface at -4,000 m (`surface`, a datum): the
    # shelf and the rises above it become land, the same land as in the original file's world
    datum = {"surface": -4000.0}
    land = build(shared_file("guinea_bay.nc"), **datum)[0].summary(100.0)["land_fraction"]
    assert 0.1 < land < 0.9
    for k in range(len(variants)):
        world, _ = build(tmp_path / f"g{k}.nc", **datum)
        assert world.summary(100.0)["land_fraction"] == land


# -- distortion: stated in percent, warned above 1 %, refused above the limit ----------------------
def test_scale_error_in_percent_with_a_warning_above_one_percent(tmp_path) -> None:
    small = write_grid(tmp_path / "small.nc", 10.0 + 0.1 * np.arange(21), 40.0 + 0.1 * np.arange(11),
                       np.full((11, 21), -2000.0))
    world, caught = build(small)
    assert world.summary(100.0)["max_scale_error_pct"] < 0.1
    assert not [m for m in caught if "scale error" in m]
    lon, lat = 0.5 * np.arange(61), 0.5 * np.arange(41)  # 30 x 20 degrees: about 2 % at the corners
    large = write_grid(tmp_path / "large.nc", lon, lat, np.full((41, 61), -3000.0))
    world, caught = build(large)
    error = world.summary(100.0)["max_scale_error_pct"]
    assert 1.0 < error < 5.0
    lines = [m for m in caught if "scale error" in m]
    assert len(lines) == 1 and f"{error:.1f} %" in lines[0] and "\n" not in lines[0]
    # the stated error is the projection's own (PROJ's scale factors) at the world's corners
    hf = world.heightfield
    corners = world.geo.to_lonlat(np.array([hf.x[0], hf.x[-1], hf.x[0], hf.x[-1]]),
                                  np.array([hf.y[0], hf.y[0], hf.y[-1], hf.y[-1]]))
    assert error == pytest.approx(100.0 * world.geo.scale_error(*corners), rel=0.05)


def test_scale_error_limit_is_a_parameter(tmp_path) -> None:
    lon, lat = 0.5 * np.arange(61), 0.5 * np.arange(41)
    path = write_grid(tmp_path / "large.nc", lon, lat, np.full((41, 61), -3000.0))
    with pytest.raises(WorldError, match=r"scale error reaches 1\.\d % .*limit 1 %"):
        GridWorld(path=str(path), scale_error_limit_pct=1.0).build()


# -- bad inputs: one line, exit 2, from `bench world show` -----------------------------------------
def cli(monkeypatch, capsys, *args: str) -> tuple[int, str, str]:
    import sys

    from bench.cli import main

    monkeypatch.setattr(sys, "argv", ["bench", *args])
    code = 0
    try:
        main()
    except SystemExit as exc:
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _bad_grids(folder: Path) -> dict[str, tuple[Path, str]]:
    lat = np.linspace(10.0, 12.0, 11)
    z = np.full((11, 11), -1000.0)
    out = {}

    def add(name: str, lon: np.ndarray, lat_: np.ndarray, needle: str, zz: np.ndarray = z) -> None:
        out[name] = (write_grid(folder / f"{name}.nc", lon, lat_, zz), needle)

    add("lon_400", np.linspace(398.0, 400.0, 11), lat, "longitude 400 is outside -180..360")
    add("lon_minus_200", np.linspace(-200.0, -198.0, 11), lat, "longitude -200 is outside")
    add("lat_95", np.linspace(10.0, 12.0, 11), np.linspace(93.0, 95.0, 11), "latitude 95 is outside -90..90")
    nan_axis = np.linspace(10.0, 12.0, 11)
    nan_axis[4] = np.nan
    add("nan_axis", nan_axis, lat, "missing (NaN)")
    add("not_monotonic", np.array([10, 10.2, 10.4, 10.3, 10.8, 11, 11.2, 11.4, 11.6, 11.8, 12]), lat,
        "longitude coordinates are not strictly monotonic")
    add("polar", np.linspace(0.0, 20.0, 11), np.linspace(85.0, 90.0, 11), "reaches a pole")
    add("global", np.arange(0.0, 360.0, 0.5), np.linspace(-10.0, 10.0, 11), "spans 360 degrees",
        np.full((11, 720), -1000.0))
    add("too_large", np.linspace(0.0, 0.9 * 80, 81), np.linspace(-30.0, 30.0, 61), "too large for one",
        np.full((61, 81), -1000.0))
    empty = folder / "empty.nc"
    import xarray as xr

    xr.Dataset().to_netcdf(empty, engine="scipy")
    out["empty_netcdf"] = (empty, "no variables")
    zero = folder / "zero.nc"
    zero.write_bytes(b"")
    out["zero_bytes"] = (zero, "empty (0 bytes)")
    return out


BAD = ["lon_400", "lon_minus_200", "lat_95", "nan_axis", "not_monotonic", "polar", "global",
       "too_large", "empty_netcdf", "zero_bytes"]


@pytest.mark.parametrize("case", BAD)
def test_bad_geographic_grids_are_one_line_exit_2(monkeypatch, capsys, tmp_path, case: str) -> None:
    path, needle = _bad_grids(tmp_path)[case]
    code, out, err = cli(monkeypatch, capsys, "world", "show", "grid", "--world-param", f"path={path}")
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: "), err
    assert needle in lines[0] and path.name in lines[0], lines[0]
    assert "Traceback" not in err + out


def test_world_show_states_the_unit_and_warns_in_one_line(monkeypatch, capsys, tmp_path) -> None:
    lon, lat = 0.5 * np.arange(61), 0.5 * np.arange(41)
    path = write_grid(tmp_path / "large.nc", lon, lat, np.full((41, 61), -3000.0))
    code, out, err = cli(monkeypatch, capsys, "world", "show", "grid", "--world-param", f"path={path}")
    assert code == 0, err
    assert "max_scale_error_pct" in out and "lon_convention" in out
    warned = [line for line in err.splitlines() if "scale error" in line]
    assert len(warned) == 1 and warned[0].startswith("warning: ") and " % " in warned[0]


@pytest.mark.parametrize("convention", ["0..360", "-180..180"])
def test_an_ocean_model_across_the_antimeridian_keeps_its_seabed(tmp_path, convention: str) -> None:
    """The Benguela CROCO model moved 170 degrees east (178E..168W): its seabed and coast are
    the original model's, in both conventions (the -180..180 one is not monotonic as written)."""
    import xarray as xr

    from worlds.ocean_model import OceanModelWorld

    his, grd = shared_file("croco_his.nc"), shared_file("croco_grd.nc")
    original = OceanModelWorld(path=str(his), grid=str(grd)).build()
    files = []
    for source, engine in ((his, "scipy"), (grd, "h5netcdf")):
        with xr.open_dataset(source, engine=engine, decode_times=False) as ds:
            ds = ds.load()
        for name in [v for v in ds.variables if str(v).startswith("lon_")]:
            lon = ds[name].values.astype(float) + 170.0
            ds[name] = (ds[name].dims, as_180(lon) if convention == "-180..180" else lon, ds[name].attrs)
        files.append(tmp_path / f"{source.stem}.nc")
        ds.to_netcdf(files[-1], engine=engine)
    moved = OceanModelWorld(path=str(files[0]), grid=str(files[1])).build()
    np.testing.assert_allclose(moved.heightfield.z, original.heightfield.z, atol=1e-6)
    np.testing.assert_allclose(moved.bounds, original.bounds, atol=1e-6)
    summary = moved.summary(100.0)
    assert summary["land_fraction"] == original.summary(100.0)["land_fraction"] > 0.2
    west, east = summary["lon_range"]
    assert west == pytest.approx(178.0, abs=0.05)
    assert east == pytest.approx(-168.0 if convention == "-180..180" else 192.0, abs=0.05)

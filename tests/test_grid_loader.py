"""The `grid` world: real files, round trips in all four formats, corrupt files."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.io import netcdf_file

from bench.errors import UsageError, WorldError
from tests.conftest import shared_file
from worlds.grid import GridWorld

HAS_COLLISION = importlib.util.find_spec("bench.collision") is not None
NY, NX, CELL = 7, 9, 250.0


def real(name: str) -> Path:
    return shared_file(name)


def elevations(seed: int = 0) -> np.ndarray:
    """A smooth basin with random detail (distinct values, so a transposed read would show)."""
    jj, ii = np.mgrid[0:NY, 0:NX]
    noise = np.random.default_rng(seed).uniform(-50.0, 50.0, (NY, NX))
    return np.round(-2500.0 + 400.0 * np.sin(ii / 3.0) * np.cos(jj / 4.0) + noise, 1)


def write_nc3(path: Path, z: np.ndarray, x: np.ndarray, y: np.ndarray, geo: bool = False) -> None:
    xn, yn = ("lon", "lat") if geo else ("x", "y")
    with netcdf_file(path, "w") as f:
        f.createDimension(xn, len(x))
        f.createDimension(yn, len(y))
        for name, values in ((xn, x), (yn, y)):
            var = f.createVariable(name, "d", (name,))
            var[:] = values
            var.units = ("degrees_east" if name == "lon" else "degrees_north") if geo else "m"
        var = f.createVariable("z", "f", (yn, xn))
        var[:] = z


def write_nc4(path: Path, z: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    """Packed int16 with scale, offset and a fill value, like GMT's files."""
    scale, offset = 0.1, -1500.0
    packed = np.round((z - offset) / scale).astype(np.int16)
    with h5py.File(path, "w") as f:
        f["x"], f["y"] = x, y
        f["x"].make_scale("x")
        f["y"].make_scale("y")
        f["x"].attrs["units"] = np.bytes_(b"meters")
        f["y"].attrs["units"] = np.bytes_(b"meters")
        ds = f.create_dataset("z", data=packed)
        ds.dims[0].attach_scale(f["y"])
        ds.dims[1].attach_scale(f["x"])
        ds.attrs["scale_factor"] = np.array([scale])
        ds.attrs["add_offset"] = np.array([offset])
        ds.attrs["_FillValue"] = np.array([-32768], dtype=np.int16)


def write_asc(path: Path, z: np.ndarray, corner: bool = True, nodata: float = -9999.0) -> None:
    key = "corner" if corner else "center"
    x0 = 1000.0 - (CELL / 2 if corner else 0.0)
    y0 = 5000.0 - (CELL / 2 if corner else 0.0)
    rows = "\n".join(" ".join(f"{v:g}" for v in row) for row in np.flipud(z))
    header = f"ncols {NX}\nnrows {NY}\nxll{key} {x0}\nyll{key} {y0}\ncellsize {CELL}\n"
    path.write_text(header + f"NODATA_value {nodata:g}\n" + rows + "\n")


def axes() -> tuple[np.ndarray, np.ndarray]:
    return 1000.0 + CELL * np.arange(NX), 5000.0 + CELL * np.arange(NY)


@pytest.fixture(params=["nc3", "nc4", "asc_corner", "asc_center", "npy"])
def grid_file(request: pytest.FixtureRequest, tmp_path: Path) -> tuple[Path, dict, np.ndarray]:
    z = elevations()
    x, y = axes()
    kind = request.param
    kwargs: dict = {}
    if kind == "nc3":
        path = tmp_path / "g.nc"
        write_nc3(path, z, x, y)
    elif kind == "nc4":
        path = tmp_path / "g4.nc"
        write_nc4(path, z, x, y)
    elif kind.startswith("asc"):
        path = tmp_path / "g.asc"
        write_asc(path, z, corner=kind == "asc_corner")
    else:
        path = tmp_path / "g.npy"
        np.save(path, z)
        kwargs = {"cell_size": CELL}
    return path, kwargs, z


def test_round_trip(grid_file: tuple[Path, dict, np.ndarray]) -> None:
    path, kwargs, z = grid_file
    world = GridWorld(path=str(path), **kwargs).build()
    hf = world.heightfield
    np.testing.assert_allclose(hf.x, CELL * np.arange(NX))
    np.testing.assert_allclose(hf.y, CELL * np.arange(NY))
    np.testing.assert_allclose(hf.z, z - z.min(), atol=0.051)  # nc4 packs to 0.1 m
    assert world.bounds[1, 2] == pytest.approx(-z.min(), abs=0.051)  # sea surface
    np.testing.assert_allclose(world.lattice_spacing[0], CELL * (NX - 1) / 20)
    for point in (world.start, world.goal):
        idx = (point - world.bounds[0]) / world.lattice_spacing
        np.testing.assert_allclose(idx, np.rint(idx), atol=1e-9)
        assert point[2] - 100.0 > hf.z.max() or point[2] > hf.height_at(point[0], point[1]) + 175


def test_options(tmp_path: Path) -> None:
    z = elevations()
    path = tmp_path / "g.npy"
    np.save(path, -z)
    depth = GridWorld(path=str(path), cell_size=CELL, positive="down", floor_margin=50.0).build()
    np.testing.assert_allclose(depth.heightfield.z, z - z.min() + 50.0)
    surface = GridWorld(path=str(path), cell_size=CELL, positive="down", surface=-100.0).build()
    assert surface.bounds[1, 2] == pytest.approx(-100.0 - z.min())
    small = GridWorld(path=str(path), cell_size=CELL, positive="down", max_cells=4).build()
    assert max(len(small.heightfield.x), len(small.heightfield.y)) - 1 <= 4
    assert small.heightfield.x[-1] == pytest.approx(CELL * (NX - 1))


def test_land_grid_gets_a_ceiling(tmp_path: Path) -> None:
    path = tmp_path / "land.npy"
    np.save(path, np.linspace(10.0, 1010.0, NX * NY).reshape(NY, NX))
    world = GridWorld(path=str(path), cell_size=CELL).build()
    assert world.bounds[1, 2] == pytest.approx(1000.0 + 100.0)


@settings(max_examples=15, deadline=None)
@given(lon0=st.floats(-170.0, 170.0), lat0=st.floats(-60.0, 60.0), cell=st.floats(0.01, 0.2))
def test_geographic_projection_distances(
    tmp_path_factory, lon0: float, lat0: float, cell: float
) -> None:
    """World distances between projected lon/lat points are geodesic distances (WGS84, Karney's
    algorithm in pyproj.Geod, independent of the projection) within the stated scale error, and
    the seabed at a projected grid node is the file's value there."""
    lon, lat = lon0 + cell * np.arange(NX), lat0 + cell * np.arange(NY)
    path = tmp_path_factory.mktemp("geo") / "geo.nc"
    jj, ii = np.mgrid[0:NY, 0:NX]
    z = -2500.0 + 40.0 * ii - 30.0 * jj  # linear in lon and lat: resampling must keep it
    write_nc3(path, z, lon, lat, geo=True)
    world = GridWorld(path=str(path)).build()
    error = world.summary(100.0)["max_scale_error_pct"] / 100.0  # a percentage
    assert 0 <= error < 1e-4  # under a degree and a half: far below 0.01 %
    pairs = [((0, 0), (NX - 1, NY - 1)), ((0, NY - 1), (NX - 1, 0)), ((1, 2), (NX - 2, NY - 3))]
    for (i0, j0), (i1, j1) in pairs:
        x0, y0 = world.geo.to_world(lon[i0], lat[j0])
        x1, y1 = world.geo.to_world(lon[i1], lat[j1])
        true = geodesic(lon[i0], lat[j0], lon[i1], lat[j1])
        assert math.hypot(x1 - x0, y1 - y0) == pytest.approx(true, rel=2 * error + 1e-9)
    hf = world.heightfield
    for i, j in ((3, 3), (4, 2), (NX - 3, NY - 3)):
        x, y = world.geo.to_world(lon[i], lat[j])
        assert float(hf.height_at(x, y)) - world.surface_z == pytest.approx(z[j, i], abs=0.5)


def geodesic(lon1: float, lat1: float, lon2: float, lat2: float) -> float:
    from pyproj import Geod

    return float(Geod(ellps="WGS84").inv(lon1, lat1, lon2, lat2)[2])


def test_range_heuristic_and_override(tmp_path: Path) -> None:
    path = tmp_path / "deg.asc"
    z = elevations()
    rows = "\n".join(" ".join(f"{v:g}" for v in row) for row in np.flipud(z))
    path.write_text(f"ncols {NX}\nnrows {NY}\nxllcenter 10\nyllcenter 40\ncellsize 0.05\n{rows}\n")
    projected = GridWorld(path=str(path)).build().heightfield
    # the inscribed rectangle is as wide as the grid's (narrower) northern edge
    width = geodesic(10.0, 40.3, 10.4, 40.3)
    assert projected.x[-1] == pytest.approx(width, rel=1e-3)
    raw, _, _ = GridWorld(path=str(path), geographic=False).heightfield()  # 0.4 m wide: no world
    assert raw.x[-1] == pytest.approx(0.4)


# -- real files -------------------------------------------------------------------------------------
def test_guinea_bay_netcdf3_degrees() -> None:
    world = GridWorld(path=str(real("guinea_bay.nc"))).build()
    hf = world.heightfield
    assert hf.z.shape == (61, 61)
    # the inscribed rectangle of the projected 5 x 5 degree grid: nearly the whole grid
    assert hf.x[-1] == pytest.approx(geodesic(0, 2.5, 5, 2.5), rel=0.005)  # 5 deg at 2.5 N
    assert hf.y[-1] == pytest.approx(geodesic(2.5, 0, 2.5, 5), rel=0.005)
    assert hf.z.min() == 0.0 and world.surface_z == pytest.approx(4994.0, abs=15.0)
    assert world.surface_z - hf.z.max() == pytest.approx(100.0, abs=15.0)  # shallowest 100 m
    summary = world.summary(100.0)
    assert summary["max_scale_error_pct"] == pytest.approx(0.032, abs=0.002)  # percent, not a fraction
    assert "azimuthal equidistant" in summary["projection"]
    assert summary["land_fraction"] == 0.0
    check_real_endpoints(world)


def test_multibeam_netcdf4_metres() -> None:
    world = GridWorld(path=str(real("mb.par.surf.1km.sq.nc"))).build()
    hf = world.heightfield
    assert hf.z.shape == (160, 160)
    np.testing.assert_allclose(np.diff(hf.x), 1000.0)
    assert hf.x[-1] == 159000.0 and hf.y[-1] == 159000.0
    assert world.bounds[1, 2] == pytest.approx(5021.01, abs=0.05)  # deepest point -5021.01 m
    assert hf.z.max() == pytest.approx(5021.01 - 2200.43, abs=0.05)
    check_real_endpoints(world)
    resampled = GridWorld(path=str(real("mb.par.surf.1km.sq.nc")), max_cells=50).build()
    assert len(resampled.heightfield.x) == 51


def check_real_endpoints(world) -> None:
    for point in (world.start, world.goal):
        seabed = world.heightfield.height_at(point[0], point[1])
        assert point[2] - 100.0 - 300.0 > seabed
    if HAS_COLLISION:
        world.check_endpoints(100.0)


# -- mistakes and corrupt files ---------------------------------------------------------------------
def one_line_error(path: Path | None, **kwargs) -> str:
    with pytest.raises(WorldError) as info:
        GridWorld(path=None if path is None else str(path), **kwargs).build()
    message = str(info.value)
    assert "\n" not in message
    if path is not None:
        assert path.name in message
    return message


def test_corrupt_files(tmp_path: Path) -> None:
    z = elevations()
    x, y = axes()
    good = tmp_path / "good.nc"
    write_nc3(good, z, x, y)
    truncated = tmp_path / "truncated.nc"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    one_line_error(truncated)
    good4 = tmp_path / "good4.nc"
    write_nc4(good4, z, x, y)
    truncated4 = tmp_path / "truncated4.nc"
    truncated4.write_bytes(good4.read_bytes()[:900])
    one_line_error(truncated4)
    garbage = tmp_path / "garbage.nc"
    garbage.write_bytes(bytes(range(256)) * 8)
    assert "unknown format" in one_line_error(garbage)
    bad_asc = tmp_path / "short.asc"
    write_asc(bad_asc, z)
    bad_asc.write_text(bad_asc.read_text()[:-40])
    one_line_error(bad_asc)
    words = tmp_path / "words.asc"
    words.write_text("ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\na b c\nd e f\n")
    one_line_error(words)


def test_wrong_shapes_and_variables(tmp_path: Path) -> None:
    for shape in [(5,), (2, 3, 4), (1, 5)]:
        path = tmp_path / f"shape{len(shape)}.npy"
        np.save(path, np.zeros(shape) - 10)
        one_line_error(path, cell_size=10.0)
    path = tmp_path / "nocell.npy"
    np.save(path, elevations())
    assert "cell_size" in one_line_error(path)
    no_z = tmp_path / "noz.nc"
    with netcdf_file(no_z, "w") as f:
        f.createDimension("x", 3)
        f.createDimension("y", 2)
        f.createVariable("x", "d", ("x",))[:] = [0, 1, 2]
        f.createVariable("y", "d", ("y",))[:] = [0, 1]
    assert "elevation variable" in one_line_error(no_z)
    mismatch = tmp_path / "mismatch.nc"
    with netcdf_file(mismatch, "w") as f:
        for name, n in (("x", 3), ("y", 2), ("a", 4)):
            f.createDimension(name, n)
        f.createVariable("x", "d", ("x",))[:] = [0, 1, 2]
        f.createVariable("y", "d", ("y",))[:] = [0, 1]
        f.createVariable("z", "d", ("y", "a"))[:] = np.zeros((2, 4)) - 5
    assert "shape" in one_line_error(mismatch)


def test_nodata(tmp_path: Path) -> None:
    z = elevations()
    z[3, 4] = np.nan
    path = tmp_path / "holes.npy"
    np.save(path, z)
    assert "fill_nodata" in one_line_error(path, cell_size=CELL)
    world = GridWorld(path=str(path), cell_size=CELL, fill_nodata=True).build()
    filled = world.heightfield.z[3, 4] + np.nanmin(z)
    neighbours = [z[2, 4], z[4, 4], z[3, 3], z[3, 5]]
    assert np.any(np.isclose(filled, neighbours))
    asc = tmp_path / "holes.asc"
    write_asc(asc, np.where(np.isnan(z), -9999.0, z))
    assert "missing" in one_line_error(asc)
    empty = tmp_path / "empty.npy"
    np.save(empty, np.full((3, 3), np.nan))
    assert "no valid values" in one_line_error(empty, cell_size=1.0, fill_nodata=True)


def test_path_mistakes(tmp_path: Path) -> None:
    assert "path=" in one_line_error(None)
    assert "not found" in one_line_error(tmp_path / "missing.nc")
    with pytest.raises(UsageError):
        GridWorld(path="x.nc", positive="sideways").validate_params()


def test_vertical_units_and_positive_from_the_file(tmp_path: Path) -> None:
    """A z in km is metres times 1000, and `positive = "down"` reads depths (CF attributes)."""
    import xarray as xr

    z = elevations()
    x, y = axes()
    path = tmp_path / "km.nc"
    depth_km = xr.DataArray(-z / 1000.0, dims=("y", "x"), attrs={"units": "km", "positive": "down"})
    xr.Dataset({"depth": depth_km}, coords={"x": ("x", x, {"units": "m"}), "y": ("y", y, {"units": "m"})}).to_netcdf(path, engine="h5netcdf")
    world = GridWorld(path=str(path)).build()
    np.testing.assert_allclose(world.heightfield.z, z - z.min(), atol=1e-6)
    assert world.surface_z == pytest.approx(-z.min())  # the 2.9 km ocean is 2,900 m, not 2.9 m


def test_summary_when_the_default_endpoints_cannot_be_placed(tmp_path: Path) -> None:
    """Mostly land and a 30 m pond: no room for a 100 m sphere, yet the world is summarised."""
    z = np.full((NY, NX), 50.0)
    z[2:5, 2:6] = -30.0
    path = tmp_path / "pond.npy"
    np.save(path, z)
    world = GridWorld(path=str(path), cell_size=CELL).build()
    summary = world.summary(100.0)
    assert summary["land_fraction"] > 0.6 and summary["extent_km"][0] == pytest.approx(2.0)
    assert "room for a 100 m sphere" in summary["endpoints"]
    with pytest.raises(WorldError, match="room for a 100 m sphere"):
        world.check_endpoints(100.0)
    with pytest.raises(WorldError, match="on land"):
        GridWorld(path=str(path), cell_size=CELL, start="100,100,20").build()


def test_a_roms_file_opened_as_a_grid_points_to_the_ocean_model_world(tmp_path: Path) -> None:
    from tests.conftest import shared_file
    from tests.test_cli import _one_line_error, bench

    croco = shared_file("croco_his.nc")
    line = _one_line_error(bench("world", "show", "grid", "--world-param", f"path={croco}", cwd=tmp_path))
    assert "ROMS/CROCO model output" in line and "--world ocean_model" in line, line
    assert len(line) < 300  # not the file's hundred variable names

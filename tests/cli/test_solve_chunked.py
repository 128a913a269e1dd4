"""`ibtree solve MAP.zarr` (chunked, optionally on Dask) and `ibtree synth` end to end."""

from __future__ import annotations

import json
import math
import socket

import numpy as np
import pytest

import ibtree
import ibtree.io.rasters
import ibtree.io.synthetic
import ibtree.scale.schedule
from cliutil import run

zarr = pytest.importorskip("zarr")


@pytest.fixture
def zarr_map(tmp_path):
    """A 100 x 140 uint8 zarr map and the in-memory solve of its occupancy v / 255."""
    shape = (100, 140)
    rng = np.random.default_rng(3)
    values = (ibtree.io.synthetic.synthetic_block(shape, (0, 0), shape, seed=8) // 32 * 32).astype(np.uint8)
    values[rng.random(shape) < 0.02] = 255
    path = tmp_path / "map.zarr"
    zarr.open_group(str(path), mode="w").create_array("occupancy", shape=shape, chunks=(32, 32), dtype="uint8")[...] = (
        values
    )
    return path, values / 255.0


def test_solve_zarr_json_equals_the_in_memory_solve(zarr_map, tmp_path, capsys):
    path, occupancy = zarr_map
    code, out, err = run(["solve", path, "--beta", "37", "--chunk", "32", "--json", tmp_path / "t.json"], capsys)
    assert code == 0 and err == ""
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 37)
    document = json.loads((tmp_path / "t.json").read_text())
    assert document["format"] == "ibtree.abstraction/1" and document["shape"] == [100, 140]
    assert document["leaves"] == tree.leaves.tolist()
    for key, value in tree.metrics.items():
        assert document["metrics"][key] == pytest.approx(value, rel=1e-12)
    assert f"leaves  {tree.n_leaves} of 14000 cells" in out and "chunks  20 of side 32" in out


def test_solve_zarr_json_loads_back_as_the_in_memory_abstraction(tmp_path, capsys):
    """The chunked --json is the in-memory ibtree.abstraction/1 document: ibtree.load reads it
    into the in-memory solve's leaves, p(t), p(y|t), display values, known mask and rendering."""
    shape = (64, 96)
    values = (ibtree.io.synthetic.synthetic_block(shape, (0, 0), shape, seed=5) // 16 * 16).astype(np.uint8)
    known = np.ones(shape, dtype=bool)
    known[5:20, 40:70] = False
    prior = np.ones(shape)
    prior[30:50, 10:30] = 0.0  # known cells without weight: shown with their leaf's mean
    path = tmp_path / "map.zarr"
    group = zarr.open_group(str(path), mode="w")
    for name, array in (("occupancy", values), ("known", known), ("prior", prior)):
        group.create_array(name, shape=shape, chunks=(16, 16), dtype=array.dtype)[...] = array
    code, _out, err = run(["solve", path, "--beta", "41", "--chunk", "16", "--json", tmp_path / "t.json"], capsys)
    assert code == 0 and err == ""
    loaded = ibtree.load(tmp_path / "t.json")
    problem = ibtree.Problem.from_occupancy(values / 255.0, prior=np.where(known, prior, 0.0), known=known)
    tree = ibtree.q_tree_search(problem, 41)
    assert loaded.leaves.tolist() == tree.leaves.tolist()
    np.testing.assert_allclose(loaded.p_t, tree.p_t, rtol=1e-12, atol=0)
    np.testing.assert_allclose(loaded.p_y_given_t_display, tree.p_y_given_t_display, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(loaded.known, known)
    np.testing.assert_array_equal(ibtree.render_image(loaded, borders=False), ibtree.render_image(tree, borders=False))


def test_solve_zarr_leaf_table_holds_every_leaf_with_its_mass(zarr_map, tmp_path, capsys):
    path, occupancy = zarr_map
    out_path = tmp_path / "leaves.zarr"
    code, _out, err = run(
        [
            "solve",
            path,
            "--beta",
            "37",
            "--algorithm",
            "greedy",
            "--chunk",
            "64",
            "--scheduler",
            "threads",
            "--leaves",
            out_path,
        ],
        capsys,
    )
    assert code == 0 and err == ""
    tree = ibtree.greedy_search(ibtree.Problem.from_occupancy(occupancy), 37)
    table = zarr.open_group(str(out_path), mode="r")
    rows, p_t, p_y = table["leaves"][...], table["p_t"][...], table["p_y_given_t"][...]
    order = np.lexsort(rows.T[::-1])
    np.testing.assert_array_equal(rows[order], tree.leaves)
    np.testing.assert_allclose(p_t[order], tree.p_t, rtol=1e-12)
    np.testing.assert_allclose(p_y[order], tree.p_y_given_t, rtol=1e-10)
    attrs = table.attrs["ibtree"]
    assert attrs["format"] == "ibtree.leaves/1" and attrs["algorithm"] == "greedy" and attrs["beta"] == 37.0
    assert attrs["metrics"]["I_TY"] == pytest.approx(tree.I_TY, rel=1e-12)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no staging left


def test_solve_zarr_on_a_distributed_scheduler_address(zarr_map, tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    path, occupancy = zarr_map
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), math.inf)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0", protocol="tcp://", host="127.0.0.1"
    ) as cluster:
        address = cluster.scheduler_address
        code, _out, err = run(
            ["solve", path, "--beta", "inf", "--chunk", "32", "--scheduler", address, "--json", tmp_path / "t.json"],
            capsys,
        )
    assert code == 0 and err == ""
    assert json.loads((tmp_path / "t.json").read_text())["leaves"] == tree.leaves.tolist()


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_bad_chunked_input_is_one_line_exit_2_and_writes_nothing(zarr_map, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(ibtree.scale.schedule, "CONNECT_TIMEOUT_S", 0.5)
    path, _occupancy = zarr_map
    no_occupancy = tmp_path / "other.zarr"
    zarr.open_group(str(no_occupancy), mode="w").create_array("p", shape=(4, 4), dtype="uint8")
    ints = tmp_path / "ints.zarr"
    zarr.open_group(str(ints), mode="w").create_array("occupancy", shape=(4, 4), dtype="int32")
    bad_values = tmp_path / "bad.zarr"
    zarr.open_group(str(bad_values), mode="w").create_array(
        "occupancy", shape=(40, 40), dtype="float64", fill_value=0.25
    )[7, 9] = 2.0
    out = tmp_path / "out.json"
    before = sorted(p.name for p in tmp_path.iterdir())
    cases = [
        (["solve", no_occupancy, "--beta", "5", "--json", out], "needs an array 'occupancy'"),
        (["solve", ints, "--beta", "5", "--json", out], "dtype int32 is not an occupancy"),
        (["solve", bad_values, "--beta", "5", "--json", out], r"value 2.0 outside [0, 1] at index (7, 9)"),
        (["solve", tmp_path / "missing.zarr", "--beta", "5", "--json", out], "no such zarr store"),
        (["solve", path, "--beta", "5", "--scheduler", "fast", "--json", out], "--scheduler: expected threads"),
        (
            ["solve", path, "--beta", "5", "--scheduler", f"tcp://127.0.0.1:{free_port()}", "--json", out],
            "cannot reach a dask scheduler",
        ),
        (["solve", path, "--beta", "5", "--chunk", "48", "--json", out], "--chunk: expected a power of two"),
        (["solve", path, "--beta", "5", "--ros-map", tmp_path / "t.png"], "a ROS map is written as a .yaml file"),
        (["solve", path, "--max-leaves", "5", "--json", out], "chunked maps take --beta"),
        (["solve", path, "--beta", "5", "--prior", "w.npy", "--json", out], "'prior' array"),
        (["solve", path, "--beta", "5", "--leaves", path], "exists already"),
        (["synth", "--shape", "64,x", "--out", tmp_path / "s.zarr"], "--shape: expected"),
        (["synth", "--shape", "4,4,4,4", "--out", tmp_path / "s.zarr"], "--shape: expected"),
        (["synth", "--shape", "0,4", "--out", tmp_path / "s.zarr"], "--shape: expected"),
        (["synth", "--shape", "8,8", "--out", path], "exists already"),
    ]
    for argv, message in cases:
        code, out_text, err = run(argv, capsys)
        assert code == 2, argv
        assert err.startswith("ibtree: error: ") and err.count("\n") == 1 and message in err, (argv, err)
        assert out_text == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_synth_writes_the_same_smooth_map_for_the_same_seed(tmp_path, capsys):
    for name, seed in (("a", 4), ("b", 4), ("c", 5)):
        code, out, _err = run(
            ["synth", "--shape", "150,90", "--out", tmp_path / f"{name}.zarr", "--seed", seed], capsys
        )
        assert code == 0 and out.startswith(f"wrote {tmp_path / name}.zarr: 150x90 cells, seed {seed}")
    a, b, c = (zarr.open_group(str(tmp_path / f"{n}.zarr"), mode="r")["occupancy"][...] for n in "abc")
    assert a.dtype == np.uint8 and a.shape == (150, 90)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.abs(np.diff(a.astype(int), axis=1)).max() <= 16


def test_solve_geotiff_chunked_gives_leaf_boxes_in_the_raster_crs(tmp_path, capsys):
    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import Affine

    shape = (40, 56)
    values = np.zeros(shape, dtype=np.uint8)
    values[8:24, 16:40] = 255
    values[30:, :5] = 128
    path = tmp_path / "map.tif"
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        height=40,
        width=56,
        count=1,
        dtype="uint8",
        transform=Affine(0.5, 0.0, 100.0, 0.0, -0.5, 300.0),
    ) as dataset:
        dataset.write(values, 1)
    code, _out, err = run(["solve", path, "--beta", "inf", "--chunk", "16", "--json", tmp_path / "t.json"], capsys)
    assert code == 0 and err == ""
    document = json.loads((tmp_path / "t.json").read_text())
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(values / 255.0), math.inf)
    assert document["leaves"] == tree.leaves.tolist()
    # Each box by hand: row r spans y in 300 - 0.5 * [r + 1, r], column c spans x in 100 + 0.5 * [c, c + 1].
    for (level, row, column), box in zip(document["leaves"], document["leaf_boxes"]):
        size = 1 << (6 - level)
        r0, c0 = row * size, column * size
        r1, c1 = min(r0 + size, 40), min(c0 + size, 56)
        assert box == [100 + 0.5 * c0, 300 - 0.5 * r1, 100 + 0.5 * c1, 300 - 0.5 * r0]


def test_solve_zarr_png_is_the_in_memory_rendering_at_full_size(zarr_map, tmp_path, capsys):
    from PIL import Image

    path, occupancy = zarr_map
    code, _out, err = run(["solve", path, "--beta", "37", "--chunk", "32", "--png", tmp_path / "t.png"], capsys)
    assert code == 0 and err == ""
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 37)
    with Image.open(tmp_path / "t.png") as image:
        assert image.mode == "P"
        picture = np.asarray(image.convert("RGB"))
    np.testing.assert_array_equal(picture, ibtree.render_image(tree, borders=False))


def test_solve_zarr_with_known_mask_writes_display_values_known_counts_and_unknown_pixels(tmp_path, capsys):
    from PIL import Image

    from ibtree.export.image import UNKNOWN_RGB

    shape = (100, 140)
    rng = np.random.default_rng(12)
    values = ibtree.io.synthetic.synthetic_block(shape, (0, 0), shape, seed=6)
    prior = np.ones(shape, dtype=np.float32)
    prior[:32, 64:96] = 0.0  # known, but without mass: shows its cells' mean
    known = rng.random(shape) > 0.1
    known[60:90, 10:50] = False
    path = tmp_path / "map.zarr"
    group = zarr.open_group(str(path), mode="w")
    group.create_array("occupancy", shape=shape, chunks=(32, 32), dtype="uint8")[...] = values
    group.create_array("prior", shape=shape, chunks=(32, 32), dtype="float32")[...] = prior
    group.create_array("known", shape=shape, chunks=(32, 32), dtype="bool")[...] = known
    code, _out, err = run(
        ["solve", path, "--beta", "300", "--chunk", "32", "--leaves", tmp_path / "t.zarr", "--png", tmp_path / "t.png"],
        capsys,
    )
    assert code == 0 and err == ""
    # The in-memory solve of the same map under --unknown ignore, built here by hand.
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(values / 255.0, prior=prior * known, known=known), 300)
    table = zarr.open_group(str(tmp_path / "t.zarr"), mode="r")
    rows = table["leaves"][...]
    order = np.lexsort(rows.T[::-1])
    np.testing.assert_array_equal(rows[order], tree.leaves)
    display = table["p_y_given_t_display"][...][order]
    np.testing.assert_allclose(display, tree.p_y_given_t_display, rtol=1e-10, atol=1e-15)
    massless = tree.p_t == 0
    assert (massless & (tree.leaf_known_cells > 0)).any() and not np.isnan(
        display[massless & (tree.leaf_known_cells > 0)]
    ).any()
    # Known cells per leaf, counted box by box on the mask.
    size = 1 << (tree.depth - tree.leaves[:, 0])
    counts = [known[r * s : (r + 1) * s, c * s : (c + 1) * s].sum() for (_, r, c), s in zip(tree.leaves, size)]
    np.testing.assert_array_equal(table["known_cells"][...][order], counts)
    with Image.open(tmp_path / "t.png") as image:
        picture = np.asarray(image.convert("RGB"))
    rendering = ibtree.render_image(tree, borders=False)
    np.testing.assert_array_equal(picture, rendering)
    np.testing.assert_array_equal((picture == UNKNOWN_RGB[0]).all(axis=-1), ~known)


def test_solve_zarr_geojson_and_ros_map_are_the_in_memory_writers_output(zarr_map, tmp_path, capsys):
    from PIL import Image

    path, occupancy = zarr_map
    geojson, ros = tmp_path / "m.geojson", tmp_path / "m.yaml"
    code, _out, err = run(
        ["solve", path, "--beta", "60", "--chunk", "32", "--geojson", geojson, "--ros-map", ros], capsys
    )
    assert code == 0 and err == ""
    direct = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 60)
    features = json.loads(geojson.read_text())["features"]
    expected = ibtree.export.geojson.geojson_document(direct)["features"]
    key = lambda f: (f["properties"]["level"], json.dumps(f["geometry"]))  # noqa: E731
    assert sorted(map(key, features)) == sorted(map(key, expected))
    pixels = np.asarray(Image.open(tmp_path / "m.pgm"))
    assert np.abs(pixels.astype(int) - ibtree.export.rosmap.ros_map_image(direct)).max() <= 1


@pytest.mark.parametrize("prior", ["gaussian:40,70:300", "gaussian:40,70:300:2"])
def test_solve_zarr_with_a_gaussian_prior_equals_the_in_memory_solve(zarr_map, tmp_path, capsys, prior):
    path, occupancy = zarr_map
    out = tmp_path / "t.json"
    code, _out, err = run(["solve", path, "--beta", "80", "--chunk", "32", "--prior", prior, "--json", out], capsys)
    assert code == 0 and err == ""
    parts = prior.split(":")
    weights = ibtree.gaussian_prior(
        occupancy.shape, [40.0, 70.0], 300.0, truncate=float(parts[3]) if len(parts) == 4 else None
    )
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior=weights), 80)
    document = json.loads(out.read_text())
    assert document["leaves"] == tree.leaves.tolist()
    assert document["metrics"]["I_TY"] == pytest.approx(tree.I_TY, rel=1e-11)

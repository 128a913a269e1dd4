"""Write the fuzz seeds: small valid files of every format, ``tests/data/fuzz/seeds/<target>/``.

Seeds are small so that a fuzz input reads in a millisecond: a 24 x 32 crop of the
``turtlebot3_world`` ROS map in ``tests/data`` (as PGM, PNG, BMP, TIFF, npy, npz, a MovingAI
``.map`` and its ``.scen``), ROS 1 and ROS 2 (mcap) bags of a corner of it, an OctoMap of a
few hundred nodes written by pyoctomap (OctoMap's own writer; as ``.bt`` and as ``.ot``, also
copied to ``tests/data/octomap/small.ot``), a GeoTIFF written by rasterio,
a bare zarr array, and the abstraction and beta-path documents ibtree writes for the crop.
Run from the repository root: ``python tests/fuzz/make_seeds.py`` (needs the ``octomap``,
``geotiff``, ``outofcore`` and ``bags`` extras).
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
from PIL import Image

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from targets import SEEDS  # noqa: E402

REPO_DATA = HERE.parent / "data"
_YAML = (
    "image: {image}\nresolution: 0.05\norigin: [-1.2, -0.8, 0.0]\nnegate: 0\n"
    "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
)


def _crop() -> np.ndarray:
    with Image.open(REPO_DATA / "ros" / "turtlebot3_world.pgm") as image:
        pixels = np.asarray(image)
    rows, columns = np.nonzero(pixels < 100)
    top, left = int(rows.min()), int(columns.min())
    return np.ascontiguousarray(pixels[top : top + 24, left : left + 32])


def _save_image(pixels: np.ndarray, target: Path, **options) -> None:
    Image.fromarray(pixels).save(target, **options)


def _folder(name: str) -> Path:
    folder = SEEDS / name
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    return folder


def main() -> None:
    import ibtree
    from ibtree.core.problem import Problem
    from ibtree.io import read_map

    pixels = _crop()
    occupancy = 1.0 - pixels / 255.0
    np.save(_folder("npy") / "map.npy", occupancy)
    np.save(SEEDS / "npy" / "bytes.npy", (pixels < 128).astype(np.uint8))
    np.save(SEEDS / "npy" / "fortran.npy", np.asfortranarray(occupancy.astype(np.float32)))
    three = np.stack([occupancy, 1.0 - occupancy], axis=-1)
    np.savez_compressed(
        _folder("npz") / "map.npz", p_y_given_x=three, p_x=np.ones(occupancy.shape), known=pixels != 205
    )
    np.savez(SEEDS / "npz" / "stored.npz", p_y_given_x=three.astype(np.float32))
    _save_image(pixels, _folder("png") / "map.png")
    _save_image((pixels < 128), SEEDS / "png" / "bilevel.png")
    _save_image(np.stack([pixels] * 3 + [np.full_like(pixels, 255)], axis=-1), SEEDS / "png" / "rgba.png")
    _save_image(pixels, _folder("pgm") / "map.pgm")
    (SEEDS / "pgm" / "plain.pgm").write_bytes(
        b"P2\n32 24\n255\n" + b"\n".join(b" ".join(b"%d" % v for v in row) for row in pixels) + b"\n"
    )
    _save_image((pixels.astype(np.uint16) * 257), SEEDS / "pgm" / "sixteen.pgm")
    _save_image(pixels, _folder("bmp_tiff") / "map.tif")
    _save_image(pixels, SEEDS / "bmp_tiff" / "deflate.tif", compression="tiff_deflate")
    _save_image(pixels, SEEDS / "bmp_tiff" / "map.bmp")
    for name, image in (("ros_yaml", "map.pgm"), ("ros_pgm", "map.pgm"), ("ros_png", "map.png")):
        folder = _folder(name)
        (folder / "map.yaml").write_text(_YAML.format(image=image))
        _save_image(pixels, folder / image)
    (SEEDS / "ros_yaml" / "scale.yaml").write_text(_YAML.format(image="map.pgm") + "mode: scale\n")
    (SEEDS / "ros_yaml" / "raw.yaml").write_text(_YAML.format(image="map.pgm") + "mode: raw\n")
    grid = np.where(pixels < 128, ord("@"), ord(".")).astype(np.uint8)
    grid[0, :3] = [ord("T"), ord("G"), ord("S")]
    text = b"type octile\nheight 24\nwidth 32\nmap\n" + b"\n".join(bytes(row) for row in grid) + b"\n"
    (_folder("movingai_map") / "map.map").write_bytes(text)
    (SEEDS / "movingai_map" / "crlf.map").write_bytes(text.replace(b"\n", b"\r\n"))
    scenarios = "version 1\n" + "".join(
        f"{b}\tmaps/map.map\t32\t24\t{x0}\t{y0}\t{x1}\t{y1}\t{length}\n"
        for b, (x0, y0, x1, y1, length) in enumerate(
            [(1, 1, 5, 3, "4.82843"), (0, 0, 31, 23, "40.5269"), (3, 2, 3, 2, "0")]
        )
    )
    (_folder("movingai_scen") / "map.map.scen").write_text(scenarios)
    (SEEDS / "movingai_scen" / "old.map.scen").write_text(
        scenarios.replace("version 1\n", "version 1.0\n").replace("4.82843", "4.83")
    )
    _octomap_seed(_folder("octomap_bt") / "small.bt")
    full_octomap_from_binary(SEEDS / "octomap_bt" / "small.bt", _folder("octomap_ot") / "small.ot")
    shutil.copy(SEEDS / "octomap_ot" / "small.ot", REPO_DATA / "octomap" / "small.ot")
    _geotiff_seed(_folder("geotiff") / "map.tif", pixels)
    _zarr_seed(_folder("zarr_metadata") / "store", pixels)
    data = read_map(SEEDS / "ros_yaml" / "map.yaml")
    problem = Problem.from_map(data)
    tree = ibtree.q_tree_search(problem, 30.0)
    ibtree.save(tree.with_frame(data.frame), _folder("abstraction_json") / "tree.json")
    ibtree.save(
        ibtree.q_tree_search(Problem.from_occupancy(occupancy[:5, :7]), 5.0), SEEDS / "abstraction_json" / "small.json"
    )
    ibtree.save(tree, _folder("abstraction_npz") / "tree.npz")
    from ibtree.export.path_format import path_document

    small = Problem.from_occupancy(occupancy[:6, :5], known=pixels[:6, :5] != 205)
    document = path_document(ibtree.beta_path(small))
    (_folder("path_json") / "path.json").write_text(json.dumps(document))
    bag_seeds(pixels)
    print(f"seeds written under {SEEDS}")


def bag_seeds(pixels: np.ndarray) -> None:
    """A ROS 1 bag and a ROS 2 (mcap) bag of two grids and an update, 12 x 16 cells of the
    crop (ROS values: -1 unknown, 0 free, 100 occupied, rows bottom first)."""
    from ibtree.export.bags import GridBagWriter
    from ibtree.io.bags import GridInfo

    cells = pixels[:12, :16]
    grid = np.where(cells == 205, -1, np.where(cells < 128, 100, 0)).astype(np.int8)[::-1]
    info = GridInfo(0.05, 16, 12, (-1.0, -0.5, 0.0, 0.0, 0.0, 0.0, 1.0), (0, 0))
    folders = {"ros1_bag": _folder("ros1_bag") / "map.bag", "ros2": _folder("ros2_mcap") / "bag"}
    for target in folders.values():
        with GridBagWriter(target) as writer:
            writer.write_grid("/map", 1, (0, 1), "map", info, grid)
            writer.write_update("/map_updates", 2, (0, 2), "map", 3, 2, grid[:4, :5])
            writer.write_grid("/map", 3, (0, 3), "map", info, grid[::-1].copy())
            writer.commit()
    bag = folders["ros2"]
    for name in ("bag.mcap", "metadata.yaml"):
        (bag / name).rename(bag.parent / name)
    bag.rmdir()


def _octomap_seed(target: Path) -> None:
    """Free and occupied voxels in a small box plus a free block that prunes to coarse leaves."""
    import pyoctomap

    rng = np.random.default_rng(3)
    tree = pyoctomap.OcTree(0.1)
    for x in range(12):
        for y in range(10):
            for z in range(3):
                if rng.random() < 0.7:
                    tree.updateNode(
                        np.array([x * 0.1 - 0.55, y * 0.1 - 0.45, z * 0.1 + 0.05]), bool(rng.random() < 0.3)
                    )
    for x in range(16):
        for y in range(16):
            for z in range(4):
                tree.updateNode(np.array([1.65 + x * 0.1, 1.65 + y * 0.1, z * 0.1 + 0.05]), False)
    tree.updateInnerOccupancy()
    tree.toMaxLikelihood()
    assert tree.writeBinary(str(target))


def full_octomap_from_binary(source: Path, target: Path) -> None:
    """The ``.bt`` tree read by pyoctomap and written as an ``.ot`` (OctoMap's own writer), its
    finest leaves' log-odds moved towards 0 by random amounts that keep each leaf occupied or
    free: the same tree, with occupancy probabilities of many values."""
    import pyoctomap

    rng = np.random.default_rng(8)
    tree = pyoctomap.OcTree(0.1)
    assert tree.readBinary(str(source))
    finest = [
        (np.asarray(leaf.getCoordinate(), dtype=np.float64), tree.isNodeOccupied(leaf.current_node))
        for leaf in tree.begin_leafs()
        if leaf.getDepth() == 16
    ]
    for centre, occupied in finest:
        # Occupied leaves hold the clamping maximum (3.5), free ones the minimum (-2.0).
        tree.updateNode(centre, float(-rng.uniform(0, 3.4) if occupied else rng.uniform(0, 1.9)))
    assert tree.write(str(target))


def _geotiff_seed(target: Path, pixels: np.ndarray) -> None:
    import rasterio
    from rasterio.transform import from_origin

    values = (255 - pixels).astype(np.uint8)
    with rasterio.open(
        target,
        "w",
        driver="GTiff",
        height=values.shape[0],
        width=values.shape[1],
        count=1,
        dtype="uint8",
        transform=from_origin(100.0, 200.0, 0.5, 0.5),
        nodata=50,
        tiled=True,
        blockxsize=16,
        blockysize=16,
    ) as dataset:
        dataset.write(values, 1)


def _zarr_seed(target: Path, pixels: np.ndarray) -> None:
    import zarr

    array = zarr.create_array(store=str(target), shape=pixels.shape, chunks=(16, 16), dtype="uint8")
    array[:] = (255 - pixels).astype(np.uint8)


if __name__ == "__main__":
    main()

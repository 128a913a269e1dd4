"""The fuzz targets: one per reader or loader, each a call on a path and the valid seed files.

Seeds live in ``tests/data/fuzz/seeds/<target>/`` (small files derived from ``tests/data`` by
``tests/fuzz/make_seeds.py``: a crop of a ROS map, a corner of an OctoMap rebuilt by
pyoctomap, documents written by ibtree from a small map). Inputs that once found a bug are
kept in ``tests/data/fuzz/corpus/<target>/`` and replayed by ``make test``.

Every call reads with ``max_cells = FUZZ_MAX_CELLS`` (2**22): no input may make a reader
allocate past that budget, and every result is turned into a :class:`~ibtree.Problem` (or
read further) as the command line would.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from pathlib import Path

import ibtree
from ibtree.core.problem import Problem
from ibtree.io import read_map
from ibtree.io.bags import open_grid_bag
from ibtree.io.rasters import open_raster
from ibtree.io.scenarios import read_scenarios
from ibtree.scale.solve import solve_chunked

__all__ = ["FUZZ_MAX_CELLS", "SOLVE_FROM_CELLS", "SEEDS", "CORPUS", "TARGETS", "Target", "prepare"]

#: The cell budget of every fuzzed read.
FUZZ_MAX_CELLS = 2**22
_DATA = Path(__file__).resolve().parents[1] / "data" / "fuzz"
SEEDS = _DATA / "seeds"
CORPUS = _DATA / "corpus"


@dataclasses.dataclass(frozen=True)
class Target:
    """A fuzz target: ``name``, the ``file`` name an input is written to (its extension picks
    the reader), ``call(path)`` and the seed folder; ``companions`` are seed files copied
    beside the input once (a ROS YAML's image, a zarr store's chunks)."""

    name: str
    file: str
    call: object
    companions: tuple[str, ...] = ()

    def seeds(self) -> list[bytes]:
        folder = SEEDS / self.name
        if self.name == "zarr_metadata":
            return [(folder / "store" / "zarr.json").read_bytes()]
        return [p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file() and p.name not in self.companions]

    def corpus(self) -> list[Path]:
        folder = CORPUS / self.name
        return sorted(p for p in folder.iterdir() if p.is_file()) if folder.is_dir() else []


def _map(path) -> None:
    data = read_map(path, max_cells=FUZZ_MAX_CELLS)
    Problem.from_map(data)


def _map_uncertain(path) -> None:
    data = read_map(path, unknown="uncertain", max_cells=FUZZ_MAX_CELLS)
    Problem.from_map(data)


def _octomap(path) -> None:
    for depth in (None, 14):
        Problem.from_map(read_map(path, depth=depth, max_cells=FUZZ_MAX_CELLS))


def _scenarios(path) -> None:
    scenarios = read_scenarios(path)
    scenarios.head(3)


#: Cells past which a raster input is also solved chunk by chunk: a map that claims many cells
#: must still end quickly (its unstored zarr chunks summarised, or refused).
SOLVE_FROM_CELLS = 2**24


def _raster(path) -> None:
    source = open_raster(Path(path).parent if Path(path).name == "zarr.json" else path, max_cells=FUZZ_MAX_CELLS)
    upper = tuple(min(s, 64) for s in source.shape)
    source.read((0,) * len(source.shape), upper)
    if math.prod(source.shape) > SOLVE_FROM_CELLS:
        solve_chunked(source, 10.0, chunk_side=1024)


def _bag(path) -> None:
    # A ROS 1 bag is its file; a ROS 2 bag is the folder of the fuzzed file (mcap or metadata).
    bag = path if str(path).endswith(".bag") else Path(path).parent
    with open_grid_bag(bag) as grids:
        for message in grids:
            message.data.sum()


def _abstraction(path) -> None:
    tree = ibtree.load(path, max_cells=FUZZ_MAX_CELLS)
    ibtree.render_image(tree) if len(tree.shape) == 2 else None


def _beta_path(path) -> None:
    beta_path = ibtree.load_path(path, max_cells=FUZZ_MAX_CELLS)
    beta_path.at(10.0)


TARGETS = {
    target.name: target
    for target in (
        Target("npy", "map.npy", _map),
        Target("npz", "map.npz", _map),
        Target("png", "map.png", _map),
        Target("pgm", "map.pgm", _map),
        Target("bmp_tiff", "map.tif", _map),
        Target("ros_yaml", "map.yaml", _map_uncertain, companions=("map.pgm",)),
        Target("ros_pgm", "map.pgm", lambda path: _map(Path(path).with_name("map.yaml")), companions=("map.yaml",)),
        Target("ros_png", "map.png", lambda path: _map(Path(path).with_name("map.yaml")), companions=("map.yaml",)),
        Target("movingai_map", "map.map", _map),
        Target("movingai_scen", "map.map.scen", _scenarios),
        Target("octomap_bt", "map.bt", _octomap),
        Target("octomap_ot", "map.ot", _octomap),
        Target("geotiff", "map.tif", _raster),
        Target("zarr_metadata", "zarr.json", _raster),
        Target("abstraction_json", "tree.json", _abstraction),
        Target("abstraction_npz", "tree.npz", _abstraction),
        Target("path_json", "path.json", _beta_path),
        Target("ros1_bag", "map.bag", _bag),
        Target("ros2_mcap", "bag/bag.mcap", _bag, companions=("metadata.yaml",)),
    )
}


def prepare(target: Target, folder: Path) -> Path:
    """Copy the target's companion files into ``folder``; the path inputs are written to."""
    source = SEEDS / target.name
    inside = (folder / target.file).parent  # a ROS 2 bag's file sits in the bag's folder
    inside.mkdir(parents=True, exist_ok=True)
    for name in target.companions:
        item = source / name
        if item.is_dir():
            shutil.copytree(item, inside / name, dirs_exist_ok=True)
        else:
            shutil.copy(item, inside / name)
    if target.name == "zarr_metadata":
        shutil.copytree(source / "store", folder / "map.zarr", dirs_exist_ok=True)
        return folder / "map.zarr" / "zarr.json"
    return folder / target.file

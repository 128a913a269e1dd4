"""Helpers shared by several test files: small files, maps and trees made by hand, page
parsers, and the checks that compare a result with a fresh computation."""

from __future__ import annotations

import csv
import html.parser
import math
import struct
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

import ibtree
import ibtree.cli
from decoders import read_pgm_by_hand
from gridpaths import reference_distances
from ibtree import InputError, q_tree_search
from ibtree.core.problem import Problem
from ibtree.io import read_map
from ibtree.io.bags import GridInfo
from ibtree.io.synthetic import synthetic_block
from ibtree.live import LiveAbstraction
from oracle import measures_from_encoder


def write_ros(folder: Path, pixels, *, name="m", image_mode=None, **fields) -> Path:
    """A YAML + PNG map in ``folder``; ``fields`` override the usual map_server keys."""
    image = folder / f"{name}.png"
    Image.fromarray(np.asarray(pixels, dtype=np.uint8), mode=image_mode).save(image) if image_mode else Image.fromarray(
        np.asarray(pixels, dtype=np.uint8)
    ).save(image)
    document = {
        "image": image.name,
        "resolution": 0.5,
        "origin": [1.0, 2.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    document.update(fields)
    document = {k: v for k, v in document.items() if v is not None}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(document))
    return path


# -- ROS: modes, by hand -------------------------------------------------------------------
GREYS = [[0, 50, 100, 205, 254, 255]]


# -- ROS: bad files ------------------------------------------------------------------------
def one_line_error(path, **options) -> str:
    with pytest.raises(InputError) as raised:
        read_map(path, **options)
    message = str(raised.value)
    assert "\n" not in message
    return message


YAML = (
    "image: {image}\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
)


def npy_header(descr: str, shape: tuple) -> bytes:
    text = f"{{'descr': {descr!r}, 'fortran_order': False, 'shape': {shape!r}, }}"
    text += " " * (-(len(text) + 11) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(text)) + text.encode()


def two_by_four_tree():
    """A 2 x 4 map whose left half is free and right half alternates: at beta = inf the
    tree (depth 2, padded to 4 x 4) keeps the left 2 x 2 block whole and splits the right."""
    occupancy = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), float("inf"))
    assert tree.leaves.tolist() == [[1, 0, 0], [2, 0, 2], [2, 0, 3], [2, 1, 2], [2, 1, 3]]
    return tree


def assert_nontrivial_png(path, min_bytes=2000, min_colours=3):
    assert path.stat().st_size >= min_bytes, path
    with Image.open(path) as image:
        assert image.format == "PNG"
        pixels = np.asarray(image.convert("RGB"))
    assert pixels.shape[0] >= 64 and pixels.shape[1] >= 64
    assert np.unique(pixels.reshape(-1, 3), axis=0).shape[0] >= min_colours, path


class PageElements(html.parser.HTMLParser):
    """Start tags, the text of <title> and <h1>, and the CSP meta content of a page."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.tags = []
        self.texts = {}
        self.policy = None
        self._open = None

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        attributes = dict(attrs)
        if tag == "meta" and attributes.get("http-equiv") == "Content-Security-Policy":
            self.policy = attributes.get("content")
        self._open = tag if tag in ("title", "h1") else None

    def handle_data(self, data):
        if self._open:
            self.texts[self._open] = self.texts.get(self._open, "") + data

    def handle_endtag(self, tag):
        self._open = None


def parse_page(page: str) -> PageElements:
    parser = PageElements()
    parser.feed(page)
    return parser


def unknown_by_hand(yaml_path):
    """The unknown pixels of a trinary ROS map, from its PGM's bytes and its YAML thresholds."""
    meta = yaml.safe_load(yaml_path.read_text())
    assert meta.get("mode", "trinary") == "trinary" and meta["negate"] == 0  # all the shared maps
    pixels = read_pgm_by_hand(yaml_path.parent / meta["image"]).astype(np.float64)
    p = (255.0 - pixels) / 255.0
    return ~((p > meta["occupied_thresh"]) | (p < meta["free_thresh"]))


def read_csv(path):
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    return rows[0], [dict(zip(rows[0], row)) for row in rows[1:]]


def movingai_world(path, rows=40, cols=56, seed=0):
    """A MovingAI map of rooms: walls every 14 cells with doors."""
    rng = np.random.default_rng(seed)
    world = np.full((rows, cols), ".")
    world[::13, :] = "@"
    world[:, ::14] = "@"
    world[rng.random((rows, cols)) < 0.03] = "T"
    for r in range(6, rows, 13):
        world[r, ::14] = "."
    for c in range(7, cols, 14):
        world[::13, c] = "."
    path.write_text(f"type octile\nheight {rows}\nwidth {cols}\nmap\n" + "\n".join("".join(r) for r in world) + "\n")
    return path


ROWS = [
    "........",
    "........",
    "..@@@@@.",
    "..@...@.",
    "..@.@.@.",
    "..@...@.",
    "@@@@@@@.",
    "........",
]


FREE = np.array([[ch == "." for ch in row] for row in ROWS])


def write_map(folder, rows=ROWS, name="tiny.map"):
    path = folder / name
    path.write_text(f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n" + "\n".join(rows) + "\n")
    return path


def scenario_file(folder, lines, version="version 1", name="tiny.map.scen"):
    path = folder / name
    path.write_text(version + "\n" + "".join(f"0\tmaps/t/tiny.map\t{line}\n" for line in lines))
    return path


def optimal_line(start, goal, width=8, height=8):
    length = reference_distances(FREE, start)[goal]
    return f"{width}\t{height}\t{start[1]}\t{start[0]}\t{goal[1]}\t{goal[0]}\t{length:g}"


MEASURES = ("I_TY", "I_TX", "I_XY", "H_X", "lagrangian")


def assert_fresh(live: LiveAbstraction):
    """The live tree equals a fresh Q-tree search of ``live.problem``; returns the fresh tree."""
    fresh = q_tree_search(live.problem, live.beta)
    mine = live.abstraction
    assert mine.leaves.shape == fresh.leaves.shape
    assert (mine.leaves == fresh.leaves).all()
    assert (live.leaves == fresh.leaves).all()
    for name in MEASURES:
        want, got = getattr(fresh, name), getattr(mine, name)
        assert got == want or abs(got - want) <= 1e-12 * abs(want), name
    np.testing.assert_allclose(mine.p_t, fresh.p_t, rtol=1e-12, atol=0)
    np.testing.assert_allclose(mine.p_y_given_t, fresh.p_y_given_t, rtol=1e-12, atol=1e-300)
    assert (mine.known == fresh.known).all()
    return fresh


def random_grid(seed: int, largest: int = 24):
    """A random grid (scattered cells or blocks of rooms and walls) and two free cells."""
    rng = np.random.default_rng(seed)
    shape = tuple(int(v) for v in rng.integers(1, largest, size=2))
    density = float(rng.choice([0.0, 0.1, 0.25, 0.4]))
    if rng.random() < 0.5:
        coarse = rng.random((shape[0] // 4 + 1, shape[1] // 4 + 1)) < density
        occupied = np.repeat(np.repeat(coarse, 4, axis=0), 4, axis=1)[: shape[0], : shape[1]]
        occupied |= rng.random(shape) < density / 4
    else:
        occupied = rng.random(shape) < density
    occupied[0, 0] = False
    free_cells = np.argwhere(~occupied)
    start, goal = (tuple(int(v) for v in free_cells[i]) for i in rng.choice(free_cells.shape[0], 2))
    return occupied, start, goal


def tree_for(occupied: np.ndarray, budget: int):
    problem = ibtree.Problem.from_occupancy(occupied.astype(np.float64))
    return ibtree.best_tree(problem, max_leaves=budget).abstraction


def float_problem(values: np.ndarray, kind: str, n: int, prior=None) -> Problem:
    """The same map as float probabilities (the float pass's input)."""
    if kind == "labels":
        return Problem.from_conditional(np.eye(n)[values], prior=prior)
    return Problem.from_occupancy(values.astype(np.float64) / n, prior=prior)


def discrete_problem(values: np.ndarray, kind: str, n: int, prior=None) -> Problem:
    if kind == "labels":
        return Problem.from_labels(values, n, prior=prior)
    if kind == "binary":
        return Problem.from_occupancy(values.astype(bool), prior=prior)
    return Problem.from_occupancy(values, prior=prior, levels=n)


def assert_same_levels(counted, floated) -> None:
    """Same zeros; values within 1e-12 relative, or within 1e-14 of the node's float terms
    (``p(t) log2(L N)`` bounds them: the float pass's own rounding is relative to them)."""
    assert counted.counts is not None and floated.counts is None
    problem = floated.problem
    scale_of_log = math.log2(problem.n_cells * 255.0) + 1.0
    for level in range(floated.depth):
        p_t = floated.mass[level].sum(axis=0)
        for mine, theirs in ((counted.a[level], floated.a[level]), (counted.b[level], floated.b[level])):
            assert mine.shape == theirs.shape
            np.testing.assert_array_equal(mine == 0, theirs == 0)
            allowed = 1e-12 * np.abs(theirs) + 1e-14 * p_t * scale_of_log
            assert np.all(np.abs(mine - theirs) <= allowed), level
        np.testing.assert_allclose(counted.mass[level], floated.mass[level], rtol=1e-13, atol=1e-300)
    assert counted.mutual_information == pytest.approx(floated.mutual_information, rel=1e-12, abs=1e-15)
    assert counted.entropy == pytest.approx(floated.entropy, rel=1e-12)


def encoder_measures(problem, tree) -> tuple[float, float]:
    """``(I(T;Y), I(T;X))`` of a tree from its own encoder (scipy entropies)."""
    joint = np.array(problem.joint)[tuple(slice(0, s) for s in problem.shape)]
    return measures_from_encoder(joint, np.asarray(tree.encoder))


# -- helpers: everything from the raw arrays --------------------------------------------------
def normalised(conditional: np.ndarray) -> np.ndarray:
    conditional = np.asarray(conditional, dtype=np.float64)
    return conditional / conditional.sum(axis=-1, keepdims=True)


def raw_joint(conditional: np.ndarray, prior) -> np.ndarray:
    """p(x, v) = p(v|x) p(x) of the grid, shape (*grid, K), from the input arrays alone."""
    conditional = normalised(conditional)
    grid = conditional.shape[:-1]
    p_x = np.full(grid, 1.0) if prior is None else np.asarray(prior, dtype=np.float64)
    return conditional * (p_x / p_x.sum())[..., None]


def blocky(rng, shape, k, block):
    coarse = rng.dirichlet(np.full(k, 0.4), size=tuple(-(-s // block) for s in shape))
    for axis in range(len(shape)):
        coarse = np.repeat(coarse, block, axis=axis)
    return coarse[tuple(slice(0, s) for s in shape)]


def in_memory(occupancy, prior=None, known=None, algorithm="qtree"):
    weight = prior
    if known is not None:  # unknown cells weigh nothing (the source's "ignore" policy)
        weight = known.astype(float) if prior is None else np.where(known, prior, 0.0)
    problem = ibtree.Problem.from_occupancy(occupancy, prior=weight, known=known)
    return ibtree.beta_path(problem, algorithm=algorithm)


def quantised(shape, seed):
    """A smooth map with repeated values (many exact ties and homogeneous blocks)."""
    values = synthetic_block(shape, (0,) * len(shape), shape, seed=seed) // 32 * 32
    return values / 255.0


def assert_same_solution(chunked, direct, *, rtol=1e-12):
    """Same leaves (same order), measures and leaf masses within ``rtol`` relative."""
    assert chunked.n_leaves == direct.n_leaves
    np.testing.assert_array_equal(chunked.leaves, direct.leaves)
    for name in ("I_TY", "I_TX", "I_XY", "H_X", "lagrangian"):
        expected = getattr(direct, name)
        assert math.isclose(getattr(chunked, name), expected, rel_tol=rtol, abs_tol=1e-300), name
    np.testing.assert_allclose(chunked.p_t, direct.p_t, rtol=rtol, atol=0)
    np.testing.assert_allclose(chunked.p_y_given_t, direct.p_y_given_t, rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(chunked.p_y_given_t_display, direct.p_y_given_t_display, rtol=1e-10, atol=1e-15)


def clear_beta(levels, beta, search):
    """``beta`` if the tree does not change within 1e-9 relative of it (no breakpoint near,
    where rounding could break a tie either way); else the next beta up that is clear."""
    while True:
        trees = [search(levels, beta * factor).leaves for factor in (1 - 1e-9, 1.0, 1 + 1e-9)]
        if all(t.shape == trees[1].shape and (t == trees[1]).all() for t in trees):
            return beta
        beta *= 1.01


#: Breakpoints closer than this (relative) are one band: ties spread by rounding.
BAND = 1e-6


def chunk_probe_betas(table):
    """A beta inside every interval between breakpoints wider than BAND, and beyond the ends."""
    beta = np.asarray(table.beta)
    if not len(beta):
        return np.array([1.0, math.inf])
    positive = beta[beta > 0]
    wide = np.flatnonzero(beta[1:] > beta[:-1] * (1 + BAND))
    middles = np.sqrt(beta[wide] * beta[wide + 1]) if positive.size else np.empty(0)
    low = [positive[0] / 2] if positive.size and beta[0] > 0 else []
    return np.concatenate([low, middles, [beta[-1] * 2, math.inf]])


def sharp_synthetic_map(shape, seed):
    """A smooth synthetic field with sharp features: random occupied cells and a free block, so
    that deep splits pay."""
    rng = np.random.default_rng(seed)
    occupancy = synthetic_block(shape, (0,) * len(shape), shape, seed=seed) / 255.0
    occupancy[rng.random(shape) < 0.05] = 1.0
    occupancy[tuple(slice(0, max(1, s // 3)) for s in shape)] = 0.0
    return occupancy


#: A small OccupancyGrid's info and cells (int8: -1 unknown, 0..100 percent) for bag tests.
BAG_INFO = GridInfo(
    resolution=0.125,  # float32 in the message: exact here
    width=5,
    height=3,
    origin=(1.5, -2.0, 0.0, 0.0, 0.0, 0.0, 1.0),
    map_load_time=(7, 8),
)
BAG_GRID = np.array([[0, 100, -1, 50, 0], [-1, -1, 0, 0, 100], [1, 2, 3, 4, 5]], dtype=np.int8)


def line_list_marker_array(store, ros_version: int, header, ns: str, width: float, points):
    """A ``visualization_msgs/MarkerArray`` of one LINE_LIST marker built field by field with
    rosbags' own message classes from ``store`` (``points``: ``(x, y, z)`` rows; ``header``:
    that store's ``std_msgs/Header``): the reference the outline writer's bytes are held to."""
    types = store.types
    point = types["geometry_msgs/msg/Point"]
    fields = dict(
        header=header,
        ns=ns,
        id=0,
        type=5,
        action=0,
        pose=types["geometry_msgs/msg/Pose"](
            position=point(x=0.0, y=0.0, z=0.0),
            orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        ),
        scale=types["geometry_msgs/msg/Vector3"](x=width, y=0.0, z=0.0),
        color=types["std_msgs/msg/ColorRGBA"](r=0.25, g=0.25, b=0.25, a=1.0),
        lifetime=types["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
        frame_locked=False,
        points=[point(x=float(x), y=float(y), z=float(z)) for x, y, z in points],
        colors=[],
        text="",
        mesh_resource="",
        mesh_use_embedded_materials=False,
    )
    if ros_version == 2:
        fields.update(
            texture_resource="",
            texture=types["sensor_msgs/msg/CompressedImage"](header=header, format="", data=np.zeros(0, np.uint8)),
            uv_coordinates=[],
            mesh_file=types["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
        )
    return types["visualization_msgs/msg/MarkerArray"](markers=[types["visualization_msgs/msg/Marker"](**fields)])

"""Map readers: the real maps of shared/data and tiny files whose meaning is known by hand."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

import ibtree
from datafiles import MOVINGAI_MAPS, REPO_DATA, ROS_MAPS, SHARED_DATA, movingai_map, ros_yaml
from decoders import read_pgm_by_hand
from ibtree.errors import InputError
from ibtree.io import Frame, read_map, read_movingai, read_octomap, read_ros_map

# The permissively licensed maps are in the repository (tests/data); the GPL ones only in the
# shared data folder, and their tests skip (naming that folder) when it is absent.
OCTOMAP = REPO_DATA / "octomap" / "geb079.bt"
COPIED_ROS_MAPS = [stem for stem in ROS_MAPS if stem != "f1tenth_spa"]


def test_repository_data_holds_the_permissive_maps_unchanged():
    # A fresh clone has no ../shared: these files must be in the repository, and (where the
    # shared folder exists) byte-identical to it.
    relatives = [f"ros/{stem}.{ext}" for stem in COPIED_ROS_MAPS for ext in ("yaml", "pgm")]
    relatives.append("octomap/geb079.bt")
    for relative in relatives:
        assert (REPO_DATA / relative).is_file(), relative
        if SHARED_DATA.is_dir():
            assert (REPO_DATA / relative).read_bytes() == (SHARED_DATA / relative).read_bytes(), relative
    assert not (REPO_DATA / "ros" / "f1tenth_spa.pgm").exists()  # GPL-3.0: not copied
    assert not (REPO_DATA / "movingai").exists()  # GPL-2.0: not copied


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


# -- ROS: real maps -------------------------------------------------------------------------
@pytest.mark.parametrize("stem", ROS_MAPS)
def test_every_real_ros_map_matches_its_pgm_decoded_by_hand(stem):
    path = ros_yaml(stem)
    meta = yaml.safe_load(path.read_text())
    pixels = read_pgm_by_hand(path.parent / meta["image"]).astype(np.float64)
    p = (255.0 - pixels) / 255.0
    occupied = p > meta["occupied_thresh"]
    free = p < meta["free_thresh"]
    data = read_map(path)
    assert data.shape == pixels.shape
    known = occupied | free
    np.testing.assert_array_equal(data.occupancy[known], occupied[known].astype(float))
    if known.all():
        assert data.p_x is None
    else:
        np.testing.assert_array_equal(data.p_x, known.astype(float))
    assert data.frame.resolution == meta["resolution"]
    assert data.frame.origin == tuple(float(v) for v in meta["origin"][:2])
    assert data.frame.yaw == meta["origin"][2]
    assert data.frame.image_rows and data.frame.shape == pixels.shape


@pytest.mark.parametrize(
    "name, expected",
    [("turtlebot3_world", (0.5, 5.4, 94.1)), ("nav2_depot", (3.2, 96.8, 0.0)), ("f1tenth_spa", (0.9, 99.0, 0.1))],
)
def test_real_ros_percentages_are_those_of_the_data_readme(name, expected):
    # (occupied, free, unknown) % from shared/data/README.md.
    data = read_map(ros_yaml(name))
    known = np.ones(data.shape) if data.p_x is None else data.p_x
    occupied = ((data.occupancy == 1) & (known > 0)).mean() * 100
    free = ((data.occupancy == 0) & (known > 0)).mean() * 100
    unknown = (known == 0).mean() * 100
    assert np.allclose((occupied, free, unknown), expected, atol=0.051), name


def test_real_turtlebot_corners_in_the_map_frame_by_hand():
    # resolution 0.05, origin (-10, -10), 384 x 384: the map spans [-10, 9.2] on both axes.
    frame = read_map(ros_yaml("turtlebot3_world")).frame
    lower, upper = frame.boxes([[0, 0], [383, 0], [383, 383], [0, 0]], [[1, 1], [384, 1], [384, 384], [384, 384]])
    np.testing.assert_allclose(lower, [[-10.0, 9.15], [-10.0, -10.0], [9.15, -10.0], [-10.0, -10.0]], atol=1e-9)
    np.testing.assert_allclose(upper, [[-9.95, 9.2], [-9.95, -9.95], [9.2, -9.95], [9.2, 9.2]], atol=1e-9)


def test_real_depot_is_not_square_and_keeps_width_along_x():
    # 604 wide, 307 high, resolution 0.05, origin (0, 0): the top-right cell is
    # x in [30.15, 30.2], y in [15.3, 15.35].
    data = read_map(ros_yaml("nav2_depot"))
    assert data.shape == (307, 604)
    lower, upper = data.frame.boxes([[0, 603]], [[1, 604]])
    np.testing.assert_allclose(lower, [[30.15, 15.3]], atol=1e-9)
    np.testing.assert_allclose(upper, [[30.2, 15.35]], atol=1e-9)


def test_real_stata_yaw_is_kept_but_not_applied():
    frame = read_map(ros_yaml("mit_stata_basement")).frame
    assert frame.yaw == 3.14
    assert frame.to_document()["origin"] == [25.9, 48.5, 3.14]
    lower, _upper = frame.boxes([[1299, 0]], [[1300, 1]])  # bottom-left pixel sits at the origin
    np.testing.assert_allclose(lower, [[25.9, 48.5]])


# -- ROS: modes, by hand -------------------------------------------------------------------
GREYS = [[0, 50, 100, 205, 254, 255]]


def test_ros_trinary_thresholds_are_strict_as_in_nav2(tmp_path):
    # p = (255 - v) / 255 = 1, .804, .608, .19608, .0039, 0 against 0.65 / 0.196.
    data = read_ros_map(write_ros(tmp_path, GREYS))
    np.testing.assert_array_equal(data.p_x, [[1, 1, 0, 0, 1, 1]])
    np.testing.assert_array_equal(data.occupancy * data.p_x, [[1, 1, 0, 0, 0, 0]])
    assert data.meta["n_unknown"] == 2


def test_ros_unknown_uncertain_keeps_weight_at_one_half(tmp_path):
    data = read_ros_map(write_ros(tmp_path, GREYS), unknown="uncertain")
    assert data.p_x is None
    np.testing.assert_array_equal(data.occupancy, [[1, 1, 0.5, 0.5, 0, 0]])


def test_ros_negate_swaps_black_and_white(tmp_path):
    # p = v / 255 = 0, .196, .392, .804, .996, 1.
    data = read_ros_map(write_ros(tmp_path, GREYS, negate=1))
    np.testing.assert_array_equal(data.p_x, [[1, 0, 0, 1, 1, 1]])
    np.testing.assert_array_equal(data.occupancy * data.p_x, [[0, 0, 0, 1, 1, 1]])


def test_ros_scale_interpolates_between_the_thresholds(tmp_path):
    data = read_ros_map(write_ros(tmp_path, GREYS, mode="scale"))
    assert data.p_x is None
    p = (255.0 - np.array(GREYS[0])) / 255.0
    expected = [1.0, 1.0, (p[2] - 0.196) / (0.65 - 0.196), (p[3] - 0.196) / (0.65 - 0.196), 0.0, 0.0]
    np.testing.assert_allclose(data.occupancy[0], expected, rtol=1e-12)


def test_ros_scale_makes_transparent_pixels_unknown(tmp_path):
    pixels = np.array([[[0, 255], [0, 0], [255, 255], [128, 254]]], dtype=np.uint8)
    data = read_ros_map(
        write_ros(tmp_path, pixels, image_mode="LA", mode="scale", free_thresh=0.0, occupied_thresh=1.0)
    )
    np.testing.assert_array_equal(data.p_x, [[1, 0, 1, 0]])
    np.testing.assert_allclose(data.occupancy * data.p_x, [[1.0, 0.0, 0.0, 0.0]])


def test_ros_trinary_averages_alpha_in_like_nav2(tmp_path):
    # nav2: shade = (R + G + B + alpha) / 4 in trinary mode, p = 1 - shade.
    # * black, transparent (0, 0): shade 0, p = 1: occupied (either way);
    # * white, opaque (255, 255): shade 1, p = 0: free (either way);
    # * grey 205, transparent: shade 3 * 205 / 255 / 4 = 0.603, p = 0.397: unknown
    #   (ignoring alpha: p = 0.196 > free_thresh 0.196 also unknown);
    # The next two pixels tell averaging alpha in from ignoring it:
    # * white, transparent (255, 0): shade 0.75, p = 0.25: unknown (ignoring alpha: free);
    # * grey 110, transparent: shade 3 * 110 / 255 / 4 = 0.3235, p = 0.676 > 0.65: occupied
    #   (ignoring alpha: p = 0.569, unknown).
    pixels = np.array([[[0, 0], [255, 255], [205, 0], [255, 0], [110, 0]]], dtype=np.uint8)
    data = read_ros_map(write_ros(tmp_path, pixels, image_mode="LA"))
    np.testing.assert_array_equal(data.p_x, [[1, 1, 0, 0, 1]])
    np.testing.assert_array_equal(data.occupancy * data.p_x, [[1, 0, 0, 0, 1]])


def test_ros_raw_reads_percent_and_ignores_negate(tmp_path):
    for negate in (0, 1):
        data = read_ros_map(write_ros(tmp_path, [[0, 50, 100, 101, 255]], mode="raw", negate=negate))
        np.testing.assert_array_equal(data.p_x, [[1, 1, 1, 0, 0]])
        np.testing.assert_allclose(data.occupancy * data.p_x, [[0.0, 0.5, 1.0, 0.0, 0.0]])


def test_ros_rgb_images_use_the_mean_of_the_channels(tmp_path):
    # (255, 0, 0): shade 1/3, p = 2/3 > 0.65: occupied (luminance would say 0.70 -> free... no,
    # 1 - 0.299 = 0.70 too); (0, 255, 255): shade 2/3, p = 1/3: unknown.
    pixels = np.array([[[255, 0, 0], [0, 255, 255], [255, 255, 255]]], dtype=np.uint8)
    data = read_ros_map(write_ros(tmp_path, pixels, image_mode="RGB"))
    np.testing.assert_array_equal(data.p_x, [[1, 0, 1]])
    np.testing.assert_array_equal(data.occupancy * data.p_x, [[1, 0, 0]])


def test_ros_image_path_may_be_absolute(tmp_path):
    path = write_ros(tmp_path, GREYS)
    document = yaml.safe_load(path.read_text())
    document["image"] = str((tmp_path / document["image"]).resolve())
    other = tmp_path / "sub"
    other.mkdir()
    (other / "abs.yaml").write_text(yaml.safe_dump(document))
    assert read_map(other / "abs.yaml").shape == (1, 6)


# -- ROS: bad files ------------------------------------------------------------------------
def one_line_error(path, **options) -> str:
    with pytest.raises(InputError) as raised:
        read_map(path, **options)
    message = str(raised.value)
    assert "\n" not in message
    return message


@pytest.mark.parametrize("key", ["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"])
def test_ros_yaml_missing_a_key_is_named(tmp_path, key):
    assert repr(key) in one_line_error(write_ros(tmp_path, GREYS, **{key: None}))


def test_ros_bad_values_are_refused(tmp_path):
    assert "resolution" in one_line_error(write_ros(tmp_path, GREYS, resolution=-1))
    assert "origin" in one_line_error(write_ros(tmp_path, GREYS, origin=[1, 2]))
    assert "mode" in one_line_error(write_ros(tmp_path, GREYS, mode="fancy"))
    assert "negate" in one_line_error(write_ros(tmp_path, GREYS, negate=2))
    assert "thresh" in one_line_error(write_ros(tmp_path, GREYS, free_thresh=0.9))


def test_ros_image_pointing_nowhere(tmp_path):
    assert "does not exist" in one_line_error(write_ros(tmp_path, GREYS, image="nowhere.pgm"))


def test_ros_malformed_yaml(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("image: m.pgm\nresolution: [0.05\norigin: {\n")
    assert "malformed YAML" in one_line_error(path)
    path.write_text("- just\n- a list\n")
    assert "mapping" in one_line_error(path)


def test_ros_truncated_image(tmp_path):
    source = REPO_DATA / "ros" / "turtlebot3_world.pgm"
    (tmp_path / "t.pgm").write_bytes(source.read_bytes()[:5000])
    path = write_ros(tmp_path, GREYS, image="t.pgm")
    assert "truncated" in one_line_error(path)


def test_ros_every_cell_unknown_is_refused_unless_uncertain(tmp_path):
    path = write_ros(tmp_path, [[205, 205]])
    assert "unknown" in one_line_error(path)
    assert read_map(path, unknown="uncertain").occupancy.tolist() == [[0.5, 0.5]]


def test_unknown_policy_and_depth_are_checked(tmp_path):
    path = write_ros(tmp_path, GREYS)
    assert "unknown" in one_line_error(path, unknown="maybe")
    assert "--depth" in one_line_error(path, depth=3)


# -- MovingAI ------------------------------------------------------------------------------
@pytest.mark.parametrize("stem", MOVINGAI_MAPS)
def test_every_real_movingai_map_counts_its_characters(stem):
    path = movingai_map(stem)
    lines = path.read_text().splitlines()
    height, width = int(lines[1].split()[1]), int(lines[2].split()[1])
    text = "".join(lines[4 : 4 + height])
    data = read_map(path)
    assert data.shape == (height, width)
    assert data.frame is None and data.p_x is None
    assert int(data.occupancy.sum()) == sum(text.count(c) for c in "@OTW")
    # MovingAI (x, y) = (column, row) from the top-left.
    assert data.occupancy[0, 0] == (lines[4][0] in "@OTW")
    assert data.occupancy[height - 1, width - 1] == (lines[3 + height][width - 1] in "@OTW")


def test_movingai_every_terrain_character(tmp_path):
    path = tmp_path / "all.map"
    path.write_text("type octile\nheight 2\nwidth 4\nmap\n.GS@\nOTW.\n")
    np.testing.assert_array_equal(read_movingai(path).occupancy, [[0, 0, 0, 1], [1, 1, 1, 0]])


def test_movingai_crlf_and_trailing_blank_lines(tmp_path):
    path = tmp_path / "crlf.map"
    path.write_bytes(b"type octile\r\nheight 1\r\nwidth 2\r\nmap\r\n.@\r\n\r\n")
    np.testing.assert_array_equal(read_map(path).occupancy, [[0, 1]])


@pytest.mark.parametrize(
    "text, words",
    [
        ("type square\nheight 1\nwidth 2\nmap\n..\n", "octile"),
        ("type octile\nheight x\nwidth 2\nmap\n..\n", "height"),
        ("type octile\nwidth 2\nheight 1\nmap\n..\n", "height"),
        ("type octile\nheight 2\nwidth 3\nmap\n...\n..\n", "row 1 has 2"),
        ("type octile\nheight 3\nwidth 2\nmap\n..\n..\n", "3 but there are 2"),
        ("type octile\nheight 1\nwidth 2\nmap\n.X\n", "'X'"),
        ("", "octile"),
    ],
)
def test_movingai_bad_files(tmp_path, text, words):
    path = tmp_path / "bad.map"
    path.write_text(text)
    assert words in one_line_error(path)


# -- OctoMap -------------------------------------------------------------------------------
def decode_bt_by_hand(path: Path):
    """Decode a .bt following shared/data/README.md; returns (res, leaves) with leaves rows
    (key_x, key_y, key_z, edge_in_keys, occupied), keys from 0 at the tree's minimum corner."""
    data = path.read_bytes()
    end = data.index(b"\ndata\n") + len(b"\ndata\n")
    header = dict(line.split(" ", 1) for line in data[:end].decode().splitlines()[1:-1] if not line.startswith("#"))
    resolution, size = float(header["res"]), int(header["size"])
    body = memoryview(data)[end:]
    leaves, position, count = [], 0, 1
    stack = [(0, 0, 0, 1 << 16)]  # pre-order; children with children are read in index order
    while stack:
        x, y, z, edge = stack.pop()
        bits = body[position] | (body[position + 1] << 8)
        position += 2
        half = edge // 2
        inner = []
        for child in range(8):
            code = (bits >> (2 * child)) & 3
            corner = (x + (child & 1) * half, y + ((child >> 1) & 1) * half, z + ((child >> 2) & 1) * half)
            if code:
                count += 1
            if code == 1 or code == 2:
                leaves.append((*corner, half, code == 2))
            elif code == 3:
                inner.append((*corner, half))
        stack.extend(reversed(inner))
    assert count == size and position == len(body)
    return resolution, np.array(leaves, dtype=np.int64)


@pytest.fixture(scope="module")
def geb079_by_hand():
    resolution, leaves = decode_bt_by_hand(OCTOMAP)
    low = leaves[:, :3].min(axis=0)
    high = (leaves[:, :3] + leaves[:, 3:4]).max(axis=0)
    known = np.zeros(tuple(high - low), dtype=bool)
    occupied = np.zeros_like(known)
    for x, y, z, edge, occ in leaves:
        box = (
            slice(x - low[0], x - low[0] + edge),
            slice(y - low[1], y - low[1] + edge),
            slice(z - low[2], z - low[2] + edge),
        )
        known[box] = True
        occupied[box] = bool(occ)
    return resolution, leaves, low, known, occupied


def test_real_octomap_finest_grid_equals_the_file_decoded_by_hand(geb079_by_hand):
    resolution, leaves, low, known, occupied = geb079_by_hand
    assert (leaves[:, 4] == 1).sum() == 143_729 and (leaves[:, 4] == 0).sum() == 284_415  # README
    data = read_octomap(OCTOMAP)
    assert data.shape == known.shape
    np.testing.assert_array_equal(data.p_x, known.astype(float))
    np.testing.assert_array_equal(data.occupancy[known], occupied[known].astype(float))
    assert data.frame.resolution == resolution and not data.frame.image_rows
    # Keys count from the tree's minimum corner, -2**15 voxels from the origin.
    np.testing.assert_allclose(data.frame.origin, (low - 2**15) * resolution, atol=1e-9)
    np.testing.assert_allclose(data.frame.origin, (-8.0, -7.52, -0.32), atol=1e-9)  # README extent


def test_real_octomap_solves_at_its_finest_resolution(geb079_by_hand):
    # 487 x 187 x 39 voxels padded to 512**3: about 13 s and 3 GB here, the largest solve of
    # the suite. The measures come out as computed from the hand-decoded voxels: occupancy is
    # 0 or 1 on every known voxel, so I(X;Y) = H(Y) = h(occupied / known) and H(X) = log2(known).
    _resolution, _leaves, _low, known, occupied = geb079_by_hand
    tree = ibtree.q_tree_search(ibtree.Problem.from_map(read_octomap(OCTOMAP)), 100.0)
    fraction = occupied[known].mean()
    entropy_y = -(fraction * np.log2(fraction) + (1 - fraction) * np.log2(1 - fraction))
    assert tree.I_XY == pytest.approx(entropy_y, rel=1e-9)
    assert tree.H_X == pytest.approx(np.log2(known.sum()), rel=1e-12)
    assert 1 < tree.n_leaves < known.size and 0 < tree.I_TY <= tree.I_XY + 1e-12
    assert tree.p_t.sum() == pytest.approx(1.0, abs=1e-9)


def test_real_octomap_coarser_depth_aggregates_voxels(geb079_by_hand):
    resolution, _leaves, low, known, occupied = geb079_by_hand
    data = read_octomap(OCTOMAP, depth=15)
    # Cells of 2 x 2 x 2 voxels aligned to even keys: pad the fine grid to even key bounds.
    start = low % 2
    shape = tuple((start + np.array(known.shape) + 1) // 2 * 2)

    def blocks(array):
        padded = np.zeros(shape)
        padded[
            start[0] : start[0] + known.shape[0],
            start[1] : start[1] + known.shape[1],
            start[2] : start[2] + known.shape[2],
        ] = array
        return padded.reshape(shape[0] // 2, 2, shape[1] // 2, 2, shape[2] // 2, 2).sum(axis=(1, 3, 5)) / 8

    known_fraction, occupied_fraction = blocks(known), blocks(occupied)
    assert data.shape == known_fraction.shape
    np.testing.assert_allclose(data.p_x, known_fraction)
    seen = known_fraction > 0
    np.testing.assert_allclose(data.occupancy[seen], occupied_fraction[seen] / known_fraction[seen])
    assert data.frame.resolution == 2 * resolution
    np.testing.assert_allclose(data.frame.origin, ((low - start) - 2**15) * resolution, atol=1e-9)


def test_real_octomap_unknown_uncertain_fills_the_box(geb079_by_hand):
    _resolution, _leaves, _low, known, occupied = geb079_by_hand
    data = read_octomap(OCTOMAP, unknown="uncertain", depth=16)
    assert data.p_x is None
    np.testing.assert_array_equal(data.occupancy, np.where(known, occupied, 0.5))


def test_octomap_depth_is_checked():
    for depth in (0, 17):
        assert "depth" in one_line_error(OCTOMAP, depth=depth)


@pytest.mark.parametrize("cut", ["half", "header", "body_garbage", "empty", "wrong_id", "bad_res"])
def test_corrupt_octomap_is_a_one_line_error(tmp_path, cut, capfd):
    data = OCTOMAP.read_bytes()
    body = data.index(b"\ndata\n") + len(b"\ndata\n")
    content = {
        "half": data[: len(data) // 2],
        "header": data[:60],
        "body_garbage": data[:body] + bytes(range(256)) * 8,
        "empty": b"",
        "wrong_id": data.replace(b"id OcTree", b"id ColorOcTree", 1),
        "bad_res": data.replace(b"res 0.08", b"res zero", 1),
    }[cut]
    path = tmp_path / "corrupt.bt"
    path.write_bytes(content)
    one_line_error(path)
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # the binding's own complaints do not leak


def test_frame_boxes_without_flip_follow_the_array_axes():
    frame = Frame(0.25, (1.0, 2.0, 3.0), shape=(4, 4, 4))
    lower, upper = frame.boxes([[1, 2, 3]], [[2, 4, 4]])
    np.testing.assert_allclose(lower, [[1.25, 2.5, 3.75]])
    np.testing.assert_allclose(upper, [[1.5, 3.0, 4.0]])
    assert frame.to_document() == {"resolution": 0.25, "origin": [1.0, 2.0, 3.0], "axes": ["x", "y", "z"]}

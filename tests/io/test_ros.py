"""ROS map_server / nav2 maps in: every real map against its PGM decoded by hand, modes and
thresholds as in nav2, bad and hostile YAML (``ibtree/io/ros.py``)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from PIL import Image

from datafiles import REPO_DATA, ROS_MAPS, ros_yaml
from decoders import read_pgm_by_hand
from handmade import GREYS, YAML, one_line_error, write_ros
from ibtree import InputError
from ibtree.io import read_map, read_ros_map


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


@pytest.mark.parametrize(
    "yaml_text, words",
    [
        ("image: m.pgm\nresolution: " + "[" * 20000 + "]" * 20000 + "\n", "nested deeper than"),
        (YAML.format(image="/dev/zero"), "not a regular file"),
        (YAML.format(image='"m\\0.pgm"'), "'image' must be a file name"),
        (YAML.format(image="x" * 5000), "cannot be read"),
        (YAML.replace("0.05", "9" * 400).format(image="m.pgm"), "'resolution' must be finite"),
    ],
)
def test_hostile_ros_yaml_fields(tmp_path, yaml_text, words):
    Image.new("L", (4, 4), 255).save(tmp_path / "m.pgm")
    (tmp_path / "m.yaml").write_text(yaml_text)
    with pytest.raises(InputError) as error:
        read_map(tmp_path / "m.yaml")
    assert words in str(error.value) and len(str(error.value)) < 400


def test_a_billion_laughs_yaml_gives_a_short_message(tmp_path):
    lines = ["a: &a [x, x, x, x, x, x, x, x, x]"]
    for level in "bcdefghi":
        lines.append(f"{level}: &{level} [" + ", ".join([f"*{chr(ord(level) - 1)}"] * 9) + "]")
    lines += [
        "image: m.pgm",
        "resolution: 0.05",
        "origin: *i",
        "negate: 0",
        "occupied_thresh: 0.65",
        "free_thresh: 0.196",
    ]
    (tmp_path / "m.yaml").write_text("\n".join(lines) + "\n")
    Image.new("L", (4, 4), 255).save(tmp_path / "m.pgm")
    with pytest.raises(InputError, match="'origin' must be a list") as error:
        read_map(tmp_path / "m.yaml")
    assert len(str(error.value)) < 300

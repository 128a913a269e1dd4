"""Memory follows the file, not its header: the cell budget, header claims against the file's
size, dtypes refused by kind, plain numbers in messages, Pillow's own bomb limit not applied."""

from __future__ import annotations

import io
import struct
import zipfile
import zlib

import numpy as np
import pytest
from PIL import Image

from ibtree import InputError
from ibtree.io import read_map
from ibtree.io.limits import DEFAULT_MAX_CELLS

YAML = (
    "image: {image}\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
)


def _npy_header(descr: str, shape: tuple) -> bytes:
    text = f"{{'descr': {descr!r}, 'fortran_order': False, 'shape': {shape!r}, }}"
    text += " " * (-(len(text) + 11) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(text)) + text.encode()


def _png(width, height, stream, colour=0):
    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(body, zlib.crc32(kind)))

    header = struct.pack(">IIBBBBB", width, height, 8, colour, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", stream) + chunk(b"IEND", b"")


def test_the_default_budget_is_2_to_29_cells_so_a_20000_square_map_fits():
    assert DEFAULT_MAX_CELLS == 2**29 and 20000 * 20000 <= DEFAULT_MAX_CELLS


def _write_formats(folder, pixels):
    """The same small map in every in-memory format; returns their paths."""
    paths = {}
    np.save(folder / "m.npy", 1.0 - pixels / 255.0)
    paths["npy"] = folder / "m.npy"
    np.savez_compressed(folder / "m.npz", p_y_given_x=np.stack([pixels / 255.0, 1.0 - pixels / 255.0], axis=-1))
    paths["npz"] = folder / "m.npz"
    for ext in ("png", "pgm", "bmp", "tif"):
        Image.fromarray(pixels).save(folder / f"m.{ext}")
        paths[ext] = folder / f"m.{ext}"
    (folder / "m.yaml").write_text(YAML.format(image="m.pgm"))
    paths["yaml"] = folder / "m.yaml"
    rows = b"\n".join(bytes(np.where(row < 128, ord("@"), ord(".")).astype(np.uint8)) for row in pixels)
    (folder / "m.map").write_bytes(b"type octile\nheight %d\nwidth %d\nmap\n" % pixels.shape + rows + b"\n")
    paths["map"] = folder / "m.map"
    return paths


@pytest.mark.parametrize("kind", ["npy", "npz", "png", "pgm", "bmp", "tif", "yaml", "map"])
def test_every_reader_takes_the_budget_and_refuses_one_cell_more(tmp_path, kind):
    pixels = (np.arange(6 * 7).reshape(6, 7) * 6).astype(np.uint8)
    path = _write_formats(tmp_path, pixels)[kind]
    assert read_map(path, max_cells=42).shape == (6, 7)
    with pytest.raises(InputError, match=r"6 x 7 .*42 cells.*cell budget of 41"):
        read_map(path, max_cells=41)


@pytest.mark.parametrize("value", [0, -1, 2.5, "10", True])
def test_the_budget_must_be_a_positive_integer(tmp_path, value):
    np.save(tmp_path / "m.npy", np.zeros((2, 2)))
    with pytest.raises(InputError, match="max_cells"):
        read_map(tmp_path / "m.npy", max_cells=value)


@pytest.mark.parametrize(
    "name, content, words",
    [
        ("bomb.npy", _npy_header("<f8", (200000, 200000)) + bytes(64), "200000 x 200000 = 40000000000 cells"),
        ("lie.npy", _npy_header("<f8", (1000, 1000)) + bytes(800), "claims 8000128 bytes"),
        ("bomb.pgm", b"P5\n100000 100000\n255\n", "100000 x 100000"),
        (
            "lie.pgm",
            b"P5\n4000 3000\n255\n" + bytes(1000),
            "claims 12000017 bytes of header and pixel data, the file holds 1017",
        ),
        ("plain.pgm", b"P2\n4000 3000\n255\n" + b"0 " * 100, "pixel text"),
        ("bomb.png", _png(200000, 200000, zlib.compress(bytes(2000))), "200000 x 200000"),
        ("short.png", _png(20000, 20000, zlib.compress(bytes(200000))), "inflates to 200000 of 400020000 bytes"),
        ("filter.png", _png(10, 10, zlib.compress(b"\x07" * 110)), "filter type 7"),
        ("bomb.map", b"type octile\nheight 100000\nwidth 100000\nmap\n", "100000 x 100000"),
    ],
)
def test_header_bombs_are_refused_before_allocating(tmp_path, name, content, words):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(InputError) as error:
        read_map(path)
    assert words in str(error.value) and "\n" not in str(error.value)


def test_an_npz_bomb_is_refused_by_its_header_before_inflating(tmp_path):
    header = _npy_header("|u1", (32768, 32768, 2))
    buffer = io.BytesIO()
    with (
        zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive,
        archive.open("p_y_given_x.npy", "w", force_zip64=True) as member,
    ):
        member.write(header)
        member.write(bytes(1 << 22))  # the rest would be zeros too; the header already claims 2**31
    (tmp_path / "bomb.npz").write_bytes(buffer.getvalue())
    with pytest.raises(InputError, match="cell budget"):
        read_map(tmp_path / "bomb.npz")


def test_a_truncated_compressed_member_is_refused_holding_one_piece(tmp_path):
    conditional = np.full((600, 600, 2), 0.5)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, p_y_given_x=conditional)
    data = bytearray(buffer.getvalue())
    # Flip a byte in the middle of the deflated stream: the checksum (or inflate) fails.
    data[len(data) // 2] ^= 0x55
    (tmp_path / "bad.npz").write_bytes(bytes(data))
    with pytest.raises(InputError, match="p_y_given_x"):
        read_map(tmp_path / "bad.npz")


@pytest.mark.parametrize(
    "array, words",
    [
        (np.zeros((3, 3), dtype=np.complex128), "complex numbers"),
        (np.zeros((3, 3), dtype="M8[s]"), "dates"),
        (np.zeros((3, 3), dtype="m8[s]"), "time spans"),
        (np.array([["0.5"]]), "text"),
        (np.array([[b"0.5"]]), "byte strings"),
        (np.zeros(3, dtype=[("p", "<f8")]), "records"),
    ],
)
def test_arrays_are_refused_by_dtype(tmp_path, array, words):
    np.save(tmp_path / "m.npy", array)
    np.savez(tmp_path / "m.npz", p_y_given_x=array)
    for name in ("m.npy", "m.npz"):
        with pytest.raises(InputError, match=words):
            read_map(tmp_path / name)


def test_object_arrays_are_refused_without_unpickling(tmp_path):
    np.save(tmp_path / "m.npy", np.array([None, 1.0], dtype=object), allow_pickle=True)
    with pytest.raises(InputError, match="Python objects"):
        read_map(tmp_path / "m.npy")


@pytest.mark.parametrize("value, shown", [(-1.0, "-1.0"), (np.nan, "nan"), (7, "7")])
def test_messages_show_plain_numbers(tmp_path, value, shown):
    array = np.array([[0.0, value]], dtype=np.float32 if isinstance(value, float) else np.int16)
    np.save(tmp_path / "m.npy", array)
    with pytest.raises(InputError) as error:
        read_map(tmp_path / "m.npy")
    message = str(error.value)
    assert f"has {shown} at index (0, 1)" in message and "np." not in message


def test_images_past_pillows_own_limit_are_read_within_the_budget(tmp_path, monkeypatch):
    # Pillow refuses images of more than 2 * MAX_IMAGE_PIXELS pixels; the cell budget replaces
    # that limit (lowered here so that a small image is over it).
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 100)
    pixels = np.full((60, 70), 255, dtype=np.uint8)
    for ext in ("png", "pgm", "bmp", "tif"):
        Image.fromarray(pixels).save(tmp_path / f"m.{ext}")
        with pytest.raises(Image.DecompressionBombError):
            Image.open(tmp_path / f"m.{ext}")
        assert read_map(tmp_path / f"m.{ext}").shape == (60, 70)
        (tmp_path / "m.yaml").write_text(YAML.format(image=f"m.{ext}"))
        assert read_map(tmp_path / "m.yaml").shape == (60, 70)


def test_only_map_image_formats_are_opened(tmp_path):
    Image.new("L", (8, 8)).save(tmp_path / "x.gif")
    (tmp_path / "m.png").write_bytes((tmp_path / "x.gif").read_bytes())
    with pytest.raises(InputError, match="PNG, PPM, BMP, TIFF"):
        read_map(tmp_path / "m.png")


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

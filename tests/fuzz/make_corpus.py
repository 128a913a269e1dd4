"""Write the hostile corpus: ``tests/data/fuzz/corpus/<target>/<what it does>.<ext>``.

Each file is a hand-made hostile input of the kind that once ended in a traceback, an
exhausted memory or a hang (header bombs, an npz bomb, complex arrays, deep JSON, leaves off
the grid, ...). ``make test`` replays them all through the fuzz targets. Run from the
repository root after ``make_seeds.py`` (the JSON ones start from the seeded documents):
``python tests/fuzz/make_corpus.py``.
"""

from __future__ import annotations

import copy
import io
import json
import re
import struct
import sys
import zipfile
import zlib
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from targets import CORPUS, SEEDS  # noqa: E402


def _npy_header(descr: str, shape: tuple, fortran: bool = False) -> bytes:
    text = f"{{'descr': {descr!r}, 'fortran_order': {fortran}, 'shape': {shape!r}, }}"
    text += " " * (-(len(text) + 11) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(text)) + text.encode()


def _npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


def _zip(members: dict, method=zipfile.ZIP_DEFLATED) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", method) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return buffer.getvalue()


def _png_chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(body, zlib.crc32(kind)))


def _png(width: int, height: int, stream: bytes, *, colour: int = 0, depth: int = 8) -> bytes:
    header = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", header) + _png_chunk(b"IDAT", stream) + _png_chunk(b"IEND", b"")


def corpus() -> dict[str, dict[str, bytes]]:
    """Every hostile input by target and file name."""
    files: dict[str, dict[str, bytes]] = {}
    conditional = np.full((4, 4, 2), 0.5)
    files["npy"] = {
        "header_bomb_200000_squared.npy": _npy_header("<f8", (200000, 200000)) + bytes(64),
        "claims_more_than_the_file.npy": _npy_header("<f8", (1000, 1000)) + bytes(800),
        "complex.npy": _npy(np.zeros((4, 4), dtype=np.complex128)),
        "datetime.npy": _npy(np.zeros((4, 4), dtype="M8[s]")),
        "timedelta.npy": _npy(np.zeros((4, 4), dtype="m8[s]")),
        "strings.npy": _npy(np.array([["0.5", "1"]])),
        "bytes.npy": _npy(np.array([[b"0.5"]])),
        "object_header.npy": _npy_header("|O", (2,)) + bytes(16),
        "structured.npy": _npy(np.zeros(4, dtype=[("p", "<f8"), ("q", "<f8")])),
        "subarray.npy": _npy_header("('<f8', (2,))", (3,)) + bytes(48),
        "negative_shape.npy": _npy_header("<f8", (-1, 4)) + bytes(64),
        "nested_header.npy": b"\x93NUMPY\x01\x00"
        + struct.pack("<H", 118)
        + b"{'descr': "
        + b"(" * 100
        + b" " * 7
        + b"\n",
        "unterminated_header.npy": b"\x93NUMPY\x01\x00" + struct.pack("<H", 20) + b"{'descr': '''<f8, 'f",
        "minus_one.npy": _npy(np.array([[0.0, -1.0]])),
        "nan.npy": _npy(np.array([[0.0, np.nan]])),
        "four_dimensions.npy": _npy(np.zeros((2, 2, 2, 2))),
        "empty.npy": _npy(np.zeros((0, 3))),
        "scalar.npy": _npy(np.array(0.5)),
        "version_9.npy": b"\x93NUMPY\x09\x00" + bytes(20),
    }
    zeros_header = _npy_header("|u1", (32768, 32768, 2))
    stream = zlib.compressobj(9, zlib.DEFLATED, -15)
    truncated_bomb = stream.compress(zeros_header + bytes(1 << 20)) + stream.flush(zlib.Z_SYNC_FLUSH)
    files["npz"] = {
        # Claims 2**31 bytes of zeros; only the first MiB is in the (deflated) stream.
        "bomb_2_to_31_zeros.npz": _raw_zip_member("p_y_given_x.npy", truncated_bomb, claimed=len(zeros_header) + 2**31),
        "inflates_past_the_fuzz_budget.npz": _zip(
            {"p_y_given_x.npy": _npy(np.zeros((2048, 2048, 2), dtype=np.uint8) + np.array([1, 0], np.uint8))}
        ),
        "complex_member.npz": _zip({"p_y_given_x.npy": _npy(conditional.astype(np.complex128))}),
        "bad_crc.npz": _corrupt_crc(_zip({"p_y_given_x.npy": _npy(conditional)})),
        "lzma_member.npz": _zip({"p_y_given_x.npy": _npy(conditional)}, method=zipfile.ZIP_LZMA),
        "encrypted_flag.npz": _encrypted_flag(_zip({"p_y_given_x.npy": _npy(conditional)}, method=zipfile.ZIP_STORED)),
        "rows_not_summing_to_one.npz": _zip({"p_y_given_x.npy": _npy(conditional * 1.5)}),
        "p_x_wrong_shape.npz": _zip({"p_y_given_x.npy": _npy(conditional), "p_x.npy": _npy(np.ones(3))}),
        "p_x_negative.npz": _zip({"p_y_given_x.npy": _npy(conditional), "p_x.npy": _npy(-np.ones((4, 4)))}),
        "known_not_bool.npz": _zip({"p_y_given_x.npy": _npy(conditional), "known.npy": _npy(np.ones((4, 4)))}),
        "member_longer_than_header.npz": _zip({"p_y_given_x.npy": _npy(conditional) + bytes(100)}),
        "one_class.npz": _zip({"p_y_given_x.npy": _npy(np.ones((4, 4, 1)))}),
        "not_a_zip.npz": b"PK\x03\x04" + bytes(60),
    }
    files["pgm"] = {
        "header_bomb_100000_squared.pgm": b"P5\n100000 100000\n255\n",
        "claims_more_than_the_file.pgm": b"P5\n4000 3000\n255\n" + bytes(1000),
        "plain_claims_more.pgm": b"P2\n4000 3000\n255\n" + b"0 " * 100,
        "sixteen_bit_truncated.pgm": b"P5\n100 100\n65535\n" + bytes(1000),
        "zero_width.pgm": b"P5\n0 10\n255\n",
        "maxval_zero.pgm": b"P5\n4 4\n0\n" + bytes(16),
        "huge_numbers.pgm": b"P5\n" + b"9" * 400 + b" 4\n255\n" + bytes(16),
    }
    files["png"] = {
        "header_bomb_200000_squared.png": _png(200000, 200000, zlib.compress(bytes(2000))),
        "short_stream_20000_squared.png": _png(20000, 20000, zlib.compress(bytes(200000))),
        "bad_filter_byte.png": _png(10, 10, zlib.compress(b"\x07" * 110)),
        "truncated_stream.png": _png(64, 64, zlib.compress(bytes(65 * 64))[:-40]),
        "bad_colour_type.png": _png(10, 10, zlib.compress(bytes(110)), colour=5),
        "interlaced_short.png": _interlaced_short(),
        "idat_before_ihdr.png": b"\x89PNG\r\n\x1a\n"
        + _png_chunk(b"IDAT", zlib.compress(bytes(10)))
        + _png_chunk(b"IEND", b""),
        "huge_text_chunk.png": b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 2**31 - 1) + b"tEXt" + bytes(100),
    }
    files["movingai_map"] = {
        "header_bomb_100000_squared.map": b"type octile\nheight 100000\nwidth 100000\nmap\n",
        "claims_more_rows.map": b"type octile\nheight 5000\nwidth 5000\nmap\n" + b"." * 5000 + b"\n",
        "huge_numbers.map": b"type octile\nheight 99999999999999999999\nwidth 2\nmap\n..\n",
        "many_short_lines.map": b"type octile\nheight 3\nwidth 3\nmap\n" + b"\n" * 100000,
    }
    files["movingai_scen"] = {
        "huge_width.map.scen": b"version 1\n0\tm.map\t" + b"9" * 30 + b"\t4\t0\t0\t1\t1\t1.41421\n",
        "huge_bucket.map.scen": b"version 1\n" + b"9" * 30 + b"\tm.map\t4\t4\t0\t0\t1\t1\t1.41421\n",
        "nan_length.map.scen": b"version 1\n0\tm.map\t4\t4\t0\t0\t1\t1\tnan\n",
        "binary.map.scen": b"version 1\n\xff\xfe\x00",
    }
    files["octomap_bt"] = {
        "chain_of_17_levels.bt": _bt(bytes([0b11, 0]) * 16 + bytes([0b10, 0]), 18),
        "size_claims_a_billion.bt": _bt(bytes([0b10, 0]), 10**9),
        "corners_of_the_whole_key_space.bt": _bt(bytes([0b10, 0b10000000]), 3),
        "childless_inner_node.bt": _bt(bytes([0b11, 0, 0, 0]), 2),
        "trailing_garbage.bt": _bt(bytes([0b10, 0]) + bytes(100), 2),
        "huge_size_number.bt": _bt(bytes([0b10, 0]), 2).replace(b"size 2", b"size " + b"9" * 5000),
        "resolution_nan.bt": _bt(bytes([0b10, 0]), 2).replace(b"res 0.1", b"res nan"),
        "no_data_line.bt": b"# Octomap OcTree binary file\nid OcTree\nsize 2\nres 0.1\n" + b"#" * 5000,
    }
    files["octomap_ot"] = {
        "chain_of_18_levels.ot": _ot(_ot_node(0.0, 1) * 17 + _ot_node(1.0, 0), 18),
        "size_claims_a_billion.ot": _ot(_ot_node(1.0, 0), 10**9),
        "size_negative.ot": _ot(_ot_node(1.0, 0), -1),
        "root_alone_spans_the_key_space.ot": _ot(_ot_node(1.0, 0), 1),
        "corners_of_the_whole_key_space.ot": _ot(_ot_node(0.0, 0b10000001) + _ot_node(2.0, 0) * 2, 3),
        "log_odds_nan.ot": _ot(_ot_node(0.0, 1) + _ot_node(float("nan"), 0), 2),
        "log_odds_infinite.ot": _ot(_ot_node(0.0, 1) + _ot_node(float("inf"), 0), 2),
        "log_odds_huge.ot": _ot(_ot_node(0.0, 3) + _ot_node(3e38, 0) + _ot_node(-3e38, 0), 3),
        "children_announced_not_written.ot": _ot(_ot_node(0.0, 0xFF), 1),
        "trailing_bytes.ot": _ot(_ot_node(0.0, 1) + _ot_node(1.0, 0) + bytes(7), 2),
        "ends_early.ot": _ot(_ot_node(1.0, 0) * 3, 3),
        "colour_octree.ot": _ot(_ot_node(0.0, 1) + _ot_node(1.0, 0) + bytes(3), 2, tree_id="ColorOcTree"),
        "stamped_octree.ot": _ot(_ot_node(0.0, 1) + _ot_node(1.0, 0), 2, tree_id="OcTreeStamped"),
        "binary_header_in_an_ot.ot": _bt(bytes([0b10, 0]), 2),
        "huge_size_number.ot": _ot(_ot_node(1.0, 0), 1).replace(b"size 1", b"size " + b"9" * 5000),
        "resolution_negative.ot": _ot(_ot_node(0.0, 1) + _ot_node(1.0, 0), 2).replace(b"res 0.1", b"res -1"),
    }
    files["npy"].update(
        {
            "void.npy": _npy(np.zeros(4, dtype="V8")),
            "complex_big_endian.npy": _npy(np.zeros((3, 3), dtype=">c16")),
            "float16_above_one.npy": _npy(np.array([[0.5, 1.5]], dtype=np.float16)),
            "int_values_huge.npy": _npy(np.array([[0, 2**62]], dtype=np.int64)),
            "fortran_claims_more.npy": _npy_header("<f8", (3000, 3000), fortran=True) + bytes(800),
        }
    )
    files["pgm"].update(
        {
            "comment_of_a_mebibyte.pgm": b"P5\n#" + b"x" * (1 << 20) + b"\n4 4\n255\n" + bytes(16),
            "maxval_past_16_bits.pgm": b"P5\n4 4\n70000\n" + bytes(32),
            "negative_width.pgm": b"P5\n-4 4\n255\n" + bytes(16),
        }
    )
    files["movingai_map"].update(
        {
            "width_zero.map": b"type octile\nheight 2\nwidth 0\nmap\n\n\n",
            "height_negative.map": b"type octile\nheight -2\nwidth 2\nmap\n..\n..\n",
            "type_hex.map": b"type hex\nheight 2\nwidth 2\nmap\n..\n..\n",
            "not_ascii_cells.map": "type octile\nheight 2\nwidth 2\nmap\n\u00e9.\n..\n".encode(),
        }
    )
    extra_yaml = dict(
        {
            "image_is_a_folder.yaml": _ros_yaml(image="."),
            "thresholds_nan.yaml": _ros_yaml().replace(b"occupied_thresh: 0.65", b"occupied_thresh: .nan"),
            "negate_two.yaml": _ros_yaml().replace(b"negate: 0", b"negate: 2"),
            "mode_unknown.yaml": _ros_yaml() + b"mode: psychedelic\n",
            "resolution_negative.yaml": _ros_yaml(resolution="-0.05"),
            "origin_infinite.yaml": _ros_yaml(origin="[.inf, 0.0, 0.0]"),
            "a_list_not_a_mapping.yaml": b"- image: map.pgm\n- resolution: 0.05\n",
        }
    )
    files["octomap_bt"]["binary_file_with_the_ot_header.bt"] = _ot(_ot_node(0.0, 1) + _ot_node(1.0, 0), 2)
    files["zarr_metadata"] = _zarr_metadata()
    files["geotiff"] = _sparse_geotiffs()
    files["abstraction_npz"] = _abstraction_archives()
    files.update(_documents())
    files["ros_yaml"] = {
        "nested_20000_deep.yaml": b"image: map.pgm\nresolution: " + b"[" * 20000 + b"]" * 20000 + b"\n",
        "billion_laughs.yaml": _billion_laughs(),
        "image_is_dev_zero.yaml": _ros_yaml(image="/dev/zero"),
        "image_with_nul.yaml": _ros_yaml(image='"map\\0.pgm"'),
        "image_name_too_long.yaml": _ros_yaml(image="x" * 5000),
        "resolution_huge_integer.yaml": _ros_yaml(resolution="9" * 400),
        "origin_not_numbers.yaml": _ros_yaml(origin="[a, b, c]"),
        "tab_indented.yaml": b"image: map.pgm\n\tresolution: 0.05\n",
        "not_utf8.yaml": b"image: \xff\xfe.pgm\n",
    }
    files["ros_yaml"].update(extra_yaml)
    return files


def _raw_zip_member(name: str, deflated: bytes, *, claimed: int) -> bytes:
    """A zip with one deflated member whose headers claim ``claimed`` bytes (zip64)."""
    name_bytes = name.encode()
    extra = struct.pack("<HHQQ", 1, 16, claimed, len(deflated))
    local = (
        struct.pack(
            "<4sHHHHHIIIHH", b"PK\x03\x04", 45, 0, 8, 0, 0, 0, 0xFFFFFFFF, 0xFFFFFFFF, len(name_bytes), len(extra)
        )
        + name_bytes
        + extra
    )
    central_extra = struct.pack("<HHQQ", 1, 16, claimed, len(deflated))
    central = (
        struct.pack(
            "<4sHHHHHHIIIHHHHHII",
            b"PK\x01\x02",
            45,
            45,
            0,
            8,
            0,
            0,
            0,
            0xFFFFFFFF,
            0xFFFFFFFF,
            len(name_bytes),
            len(central_extra),
            0,
            0,
            0,
            0,
            0,
        )
        + name_bytes
        + central_extra
    )
    offset = len(local) + len(deflated)
    end = struct.pack("<4sHHHHIIH", b"PK\x05\x06", 0, 0, 1, 1, len(central), offset, 0)
    return local + deflated + central + end


def _corrupt_crc(data: bytes) -> bytes:
    data = bytearray(data)
    at = data.index(b"PK\x01\x02") + 16
    data[at] ^= 0xFF
    at = data.index(b"PK\x03\x04") + 14
    data[at] ^= 0xFF
    return bytes(data)


def _encrypted_flag(data: bytes) -> bytes:
    data = bytearray(data)
    for signature, at in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        position = data.index(signature) + at
        data[position] |= 1
    return bytes(data)


def _interlaced_short() -> bytes:
    header = struct.pack(">IIBBBBB", 64, 64, 8, 0, 0, 0, 1)
    return (
        b"\x89PNG\r\n\x1a\n"
        + _png_chunk(b"IHDR", header)
        + _png_chunk(b"IDAT", zlib.compress(bytes(500)))
        + _png_chunk(b"IEND", b"")
    )


def _bt(records: bytes, size: int) -> bytes:
    return f"# Octomap OcTree binary file\nid OcTree\nsize {size}\nres 0.1\ndata\n".encode() + records


def _ot(nodes: bytes, size: int, *, tree_id: str = "OcTree") -> bytes:
    return f"# Octomap OcTree file\nid {tree_id}\nsize {size}\nres 0.1\ndata\n".encode() + nodes


def _ot_node(logodds: float, children: int) -> bytes:
    return struct.pack("<fB", logodds, children)


def _zarr_metadata() -> dict[str, bytes]:
    """Array metadata (``zarr.json``) replacing the seed store's: claims past what is stored."""
    seed = json.loads((SEEDS / "zarr_metadata" / "store" / "zarr.json").read_bytes())
    no_chunks = {"name": "v2", "configuration": {"separator": "."}}  # the seed's chunk files are not its keys

    def edited(**changes):
        document = copy.deepcopy(seed)
        for key, value in changes.items():
            if key == "chunk_shape":
                document["chunk_grid"]["configuration"]["chunk_shape"] = value
            else:
                document[key] = value
        return json.dumps(document).encode()

    return {
        "claims_10_to_12_cells_no_chunk_stored.json": edited(
            shape=[10**6, 10**6], chunk_shape=[2048, 2048], chunk_key_encoding=no_chunks
        ),
        "claims_10_to_12_cells_in_16_squared_chunks.json": edited(shape=[10**6, 10**6]),
        "claims_2_to_52_cells_in_2_to_24_chunks.json": edited(
            shape=[2**26, 2**26], chunk_shape=[2**14, 2**14], chunk_key_encoding=no_chunks
        ),
        "too_many_chunks_for_the_top.json": edited(
            shape=[2**23, 2**23], chunk_shape=[2**11, 2**11], chunk_key_encoding=no_chunks
        ),
        "three_dimensions_10_to_12_cells.json": edited(
            shape=[10**4, 10**4, 10**4], chunk_shape=[128, 128, 128], chunk_key_encoding=no_chunks
        ),
        "fill_value_nan.json": edited(
            shape=[10**5, 10**5],
            data_type="float64",
            fill_value="NaN",
            chunk_shape=[1024, 1024],
            chunk_key_encoding=no_chunks,
        ),
        "fill_value_above_one.json": edited(
            shape=[10**5, 10**5],
            data_type="float32",
            fill_value=2.5,
            chunk_shape=[1024, 1024],
            chunk_key_encoding=no_chunks,
        ),
        "fill_value_infinite.json": edited(data_type="float64", fill_value="Infinity", chunk_key_encoding=no_chunks),
        "complex_values.json": edited(data_type="complex128", fill_value=[0.0, 0.0]),
        "string_values.json": edited(data_type="string", fill_value="", codecs=[{"name": "vlen-utf8"}]),
        "datetime_values.json": edited(
            data_type={"name": "numpy.datetime64", "configuration": {"unit": "s", "scale_factor": 1}},
            fill_value="NaT",
        ),
        "bool_values.json": edited(data_type="bool", fill_value=False),
        "shape_negative.json": edited(shape=[-24, 32]),
        "shape_four_dimensions.json": edited(shape=[2, 2, 2, 2], chunk_shape=[1, 1, 1, 1]),
        "chunk_shape_zero.json": edited(chunk_shape=[0, 16]),
        "shape_beyond_64_bits.json": edited(shape=[2**70, 2]),
    }


def _abstraction_archives() -> dict[str, bytes]:
    """Hostile ``ibtree.abstraction/1`` archives (``.npz``), from the seeded one."""
    with np.load(SEEDS / "abstraction_npz" / "tree.npz", allow_pickle=False) as archive:
        seed = {name: archive[name] for name in archive.files}
    header = json.loads(str(seed["header"]))

    def edited(**members):
        arrays = {**seed, **members}
        return _zip({f"{name}.npy": _npy(array) for name, array in arrays.items() if array is not None})

    def with_header(**changes):
        return edited(header=np.array(json.dumps({**header, **changes})))

    leaves = seed["leaves"]
    return {
        "leaves_complex.npz": edited(leaves=leaves.astype(np.complex128)),
        "leaves_strings.npz": edited(leaves=leaves.astype(str)),
        "leaves_datetime.npz": edited(leaves=leaves.astype("M8[s]")),
        "leaves_float_fractions.npz": edited(leaves=leaves + 0.5),
        "leaf_off_the_grid.npz": edited(leaves=np.vstack([leaves, [[5, 10**6, 0]]])),
        "p_t_nan.npz": edited(p_t=np.where(np.arange(seed["p_t"].size) == 0, np.nan, seed["p_t"])),
        "known_wrong_shape.npz": edited(known=np.ones((3, 3), dtype=bool)),
        "known_complex.npz": edited(known=seed["known"].astype(np.complex64)),
        "object_member_header.npz": _zip(
            {
                **{f"{n}.npy": _npy(a) for n, a in seed.items() if n != "p_t"},
                "p_t.npy": _npy_header("|O", (38,)) + bytes(304),
            }
        ),
        "header_not_json.npz": edited(header=np.array("{not json")),
        "header_deep.npz": edited(header=np.array("[" * 20000 + "]" * 20000)),
        "header_depth_60.npz": with_header(depth=60),
        "header_shape_huge.npz": with_header(shape=[2**40, 2**40]),
        "header_missing.npz": edited(header=None),
        "leaves_claim_2_to_31_rows.npz": _zip(
            {
                **{f"{n}.npy": _npy(a) for n, a in seed.items() if n != "leaves"},
                "leaves.npy": _npy_header("<i8", (2**31, 3)) + bytes(64),
            }
        ),
    }


def _sparse_geotiffs() -> dict[str, bytes]:
    """GeoTIFFs claiming billions of cells in a few KiB: blocks left out (sparse), read as
    nodata or 0 by GDAL (needs rasterio)."""
    import tempfile

    import rasterio

    found = {}
    with tempfile.TemporaryDirectory() as folder:
        for name, nodata, side in (
            ("sparse_3_6e9_cells_nodata.tif", 7, 60000),
            ("sparse_3_6e9_cells.tif", None, 60000),
        ):
            path = Path(folder) / name
            profile = dict(driver="GTiff", width=side, height=side, count=1, dtype="uint8", tiled=True)
            profile.update(blockxsize=2048, blockysize=2048, sparse_ok=True, nodata=nodata, compress="deflate")
            profile.update(transform=rasterio.Affine(0.05, 0.0, 0.0, 0.0, -0.05, 0.0))
            with rasterio.open(path, "w", **profile) as dataset:
                dataset.write(
                    np.full((2048, 2048), 200, np.uint8), 1, window=rasterio.windows.Window(2048, 0, 2048, 2048)
                )
            found[name] = path.read_bytes()
    return found


def _ros_yaml(*, image="map.pgm", resolution="0.05", origin="[0.0, 0.0, 0.0]") -> bytes:
    return (
        f"image: {image}\nresolution: {resolution}\norigin: {origin}\nnegate: 0\n"
        f"occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    ).encode()


def _billion_laughs() -> bytes:
    lines = ["a: &a [x, x, x, x, x, x, x, x, x]"]
    for level in "bcdefghi":
        previous = chr(ord(level) - 1)
        lines.append(f"{level}: &{level} [" + ", ".join([f"*{previous}"] * 9) + "]")
    lines += [
        "image: map.pgm",
        "resolution: 0.05",
        "origin: *i",
        "negate: 0",
        "occupied_thresh: 0.65",
        "free_thresh: 0.196",
    ]
    return ("\n".join(lines) + "\n").encode()


def _documents() -> dict[str, dict[str, bytes]]:
    """Hostile ``ibtree.abstraction/1`` and ``ibtree.path/1`` documents, from the seeds."""
    tree = json.loads((SEEDS / "abstraction_json" / "tree.json").read_bytes())
    beta_path = json.loads((SEEDS / "path_json" / "path.json").read_bytes())

    def edited(document, change):
        copied = copy.deepcopy(document)
        change(copied)
        return json.dumps(copied).encode()

    deep = b'{"format": "ibtree.abstraction/1", "shape": ' + b"[" * 20000 + b"]" * 20000 + b"}"
    trees = {
        "depth_60.json": edited(tree, lambda d: d.update(depth=60)),
        "leaf_off_the_grid.json": edited(tree, lambda d: d["leaves"].append([d["depth"], 10**6, 0])),
        "leaf_negative_index.json": edited(tree, lambda d: d["leaves"][0].__setitem__(1, -1)),
        "leaf_repeated.json": edited(tree, lambda d: d["leaves"].append(list(d["leaves"][0]))),
        "leaves_not_covering.json": edited(tree, lambda d: d["leaves"].pop()),
        "leaf_overlapping_root.json": edited(tree, lambda d: d["leaves"].append([0] + [0] * len(d["shape"]))),
        "nested_20000_deep.json": deep,
        "shape_huge.json": edited(tree, lambda d: d.update(shape=[2**40, 2**40])),
        "shape_fractional.json": edited(tree, lambda d: d.update(shape=[s + 0.5 for s in d["shape"]])),
        "p_t_short.json": edited(tree, lambda d: d["p_t"].pop()),
        "p_t_negative.json": edited(tree, lambda d: d["p_t"].__setitem__(0, -1.0)),
        "p_y_given_t_ragged.json": edited(tree, lambda d: d["p_y_given_t"].__setitem__(0, [0.5])),
        "known_runs_overflow.json": edited(
            tree,
            lambda d: d.update(
                known={"encoding": "runs", "order": "C", "first": True, "runs": [2**62, 2**62, 2**63 - 1]}
            ),
        ),
        "known_runs_negative.json": edited(
            tree,
            lambda d: d.update(
                known={"encoding": "runs", "order": "C", "first": True, "runs": [-5, 5 + 2 * int(np.prod(d["shape"]))]}
            ),
        ),
        "metrics_strings.json": edited(tree, lambda d: d["metrics"].update(I_TX="many")),
        "beta_negative.json": edited(tree, lambda d: d.update(beta=-3)),
        "algorithm_object.json": edited(tree, lambda d: d.update(algorithm={"a": [1] * 1000})),
        "frame_resolution_zero.json": edited(
            tree, lambda d: d.update(frame={"resolution": 0, "origin": [0, 0, 0], "axes": ["-y", "x"]})
        ),
        "frame_garbage.json": edited(
            tree, lambda d: d.update(frame={"resolution": 1e400, "origin": "here", "axes": 5})
        ),
        "integer_beyond_64_bits.json": re.sub(rb'"depth": \d+', b'"depth": 1' + b"0" * 30, json.dumps(tree).encode()),
        "not_utf8.json": b'{"format": "\xff\xfe"}',
        "depth_negative.json": edited(tree, lambda d: d.update(depth=-1)),
        "leaves_empty.json": edited(tree, lambda d: d.update(leaves=[], p_t=[], p_y_given_t=[])),
        "p_y_given_t_nan.json": re.sub(
            rb'"p_y_given_t": \[\[[^\]]*\]', b'"p_y_given_t": [[NaN, NaN]', edited(tree, lambda d: None)
        ),
        "shape_zero.json": edited(tree, lambda d: d.update(shape=[0, 0])),
        "shape_four_dimensions.json": edited(tree, lambda d: d.update(shape=[2, 2, 2, 2])),
        "beta_a_string.json": edited(tree, lambda d: d.update(beta="infinity")),
        "known_runs_short.json": edited(
            tree, lambda d: d.update(known={"encoding": "runs", "order": "C", "first": True, "runs": [3]})
        ),
        "known_unknown_encoding.json": edited(tree, lambda d: d.update(known={"encoding": "bitmap", "bits": "AAAA"})),
        "format_other.json": edited(tree, lambda d: d.update(format="ibtree.abstraction/2")),
        "top_level_a_list.json": b"[1, 2, 3]",
    }
    paths = {
        "depth_60.json": edited(beta_path, lambda d: d.update(depth=60)),
        "node_negative_index.json": edited(beta_path, lambda d: d["nodes"][0].__setitem__(1, -1)),
        "node_level_too_deep.json": edited(beta_path, lambda d: d["nodes"][0].__setitem__(0, 99)),
        "conditional_short.json": edited(beta_path, lambda d: d["problem"]["conditional"].pop()),
        "conditional_out_of_range.json": edited(beta_path, lambda d: d["problem"]["conditional"].__setitem__(0, 7.0)),
        "n_classes_huge.json": edited(beta_path, lambda d: d["problem"].update(n_classes=2**40)),
        "shape_huge.json": edited(beta_path, lambda d: d.update(shape=[2**31, 2**31])),
        "breakpoints_ragged.json": edited(beta_path, lambda d: d["breakpoints"].append([1.0])),
        "nested_20000_deep.json": deep.replace(b"abstraction", b"path"),
        "breakpoints_nan.json": edited(beta_path, lambda d: d.update(breakpoints=[[float("nan"), 2, 0.5, 0.1]])),
        "node_critical_value_nan.json": edited(beta_path, lambda d: d["nodes"][0].__setitem__(3, float("nan"))),
        "depth_negative.json": edited(beta_path, lambda d: d.update(depth=-3)),
        "problem_missing.json": edited(beta_path, lambda d: d.pop("problem")),
        "algorithm_unknown.json": edited(beta_path, lambda d: d.update(algorithm="bogosort")),
    }
    return {"abstraction_json": trees, "path_json": paths}


def main() -> None:
    for target, files in corpus().items():
        folder = CORPUS / target
        folder.mkdir(parents=True, exist_ok=True)
        for name, data in files.items():
            (folder / name).write_bytes(data)
    print(f"wrote {sum(len(f) for f in corpus().values())} hostile inputs under {CORPUS}")


if __name__ == "__main__":
    main()

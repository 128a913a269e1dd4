"""``ibtree synth``: a smooth random occupancy map written as a zarr store, chunk
by chunk, to try the out-of-core solve on."""

from __future__ import annotations

import time

import click

from ..errors import InputError


def parse_shape(text: str) -> tuple[int, ...]:
    """Parse ``--shape``: 1 to 3 comma-separated sides >= 1.

    >>> parse_shape("32768,32768")
    (32768, 32768)
    """
    try:
        shape = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise InputError(f"--shape: expected 1 to 3 comma-separated integers, e.g. 4096,4096, got {text!r}") from None
    if not 1 <= len(shape) <= 3 or min(shape) < 1:
        raise InputError(f"--shape: expected 1 to 3 comma-separated integers >= 1, got {text!r}")
    return shape


@click.command("synth")
@click.option("--shape", "shape_text", metavar="S0,S1[,S2]", required=True, help="Map shape, 1 to 3 sides.")
@click.option("--out", "out_path", metavar="OUT.zarr", required=True, help="New zarr store to write.")
@click.option("--seed", type=int, default=0, show_default=True, help="Random seed (same seed, same map).")
def synth(shape_text, out_path, seed) -> None:
    """Write a smooth random occupancy map as a zarr store, chunk by chunk (bounded memory).

    The map (uint8 'occupancy', p = v / 255) is coarse Gaussian noise every 64 cells,
    interpolated and passed through a sigmoid; it is the same for the same shape and seed.
    """
    from ..io.synthetic import write_synthetic_zarr

    shape = parse_shape(shape_text)
    start = time.perf_counter()
    write_synthetic_zarr(out_path, shape, seed=seed)
    click.echo(
        f"wrote {out_path}: {'x'.join(map(str, shape))} cells, seed {seed}, in {time.perf_counter() - start:.1f} s"
    )

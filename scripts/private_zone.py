"""Keep occupancy and terrain, hide where people are: several variables on a real map.

The shared MovingAI map ``16room_000`` (512 x 512: rooms of 15 x 15 cells behind walls on
every 16th row and column, one room of trees) gives two relevant variables, ``traversable``
(K = 2) and ``terrain`` (K = 5: ground, swamp, water, trees, out of bounds), weights 1 and
0.5. The private variable ``people`` is 1 on the free cells of 64 rooms drawn at random
(seed 0) and 0 elsewhere. For private weights ``v`` of 0 (measured, not hidden), 1 and 2 the
script computes the exact beta-path and reports, at the smallest beta whose tree keeps 95 %
of ``I(X; traversable)`` (or at beta = inf when no beta does), what each variable keeps:
``I(T;V) / I(X;V)``, the leak of ``people`` included. It writes the renderings of each
variable at that beta and the information plane of each variable to ``OUT`` (default
``docs/variables``), and prints a Markdown table.

Usage: ``python scripts/private_zone.py [MAP] [--out DIR]`` (MAP default
``../shared/data/movingai/16room_000.map``).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import ibtree
from ibtree.io import movingai_variables, read_map

ROOM = 16
WEIGHTS = (0.0, 1.0, 2.0)


def people_zone(shape, free: np.ndarray, rooms: int = 64, seed: int = 0) -> np.ndarray:
    """``p(people | x)`` of shape (*shape, 2): 1 on the free cells of ``rooms`` random rooms."""
    grid = (shape[0] // ROOM, shape[1] // ROOM)
    chosen = np.zeros(grid, dtype=bool)
    chosen.reshape(-1)[np.random.default_rng(seed).choice(chosen.size, rooms, replace=False)] = True
    zone = np.kron(chosen, np.ones((ROOM, ROOM), dtype=bool))[: shape[0], : shape[1]] & free
    return np.stack([~zone, zone], axis=-1).astype(np.float64)


def at_95_percent(path, name: str, total: float) -> float:
    """The smallest beta above a breakpoint whose tree keeps 95 % of ``I(X; name)``, or inf."""
    plane = path.information_plane()[name]
    reached = np.flatnonzero(plane >= 0.95 * total)
    return math.inf if not reached.size else float(path.breakpoints.beta[reached[0]]) * (1 + 1e-9)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("map", nargs="?", default="../shared/data/movingai/16room_000.map")
    parser.add_argument("--out", default="docs/variables")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    data = read_map(args.map)
    variables = movingai_variables(data)
    free = variables["traversable"][..., 1] > 0
    people = people_zone(free.shape, free)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, len(WEIGHTS), figsize=(4.2 * len(WEIGHTS), 3.6), sharey=True)
    rows = []
    for v, axis in zip(WEIGHTS, axes):
        problem = ibtree.Problem.from_variables(
            relevant={"traversable": variables["traversable"], "terrain": variables["terrain"]},
            private={"people": people}, weights={"terrain": 0.5, "people": v})
        path = ibtree.beta_path(problem)
        totals = dict(zip(problem.variables.names, path.levels.information_by_variable))
        beta = at_95_percent(path, "traversable", totals["traversable"])
        tree = path.at(beta)
        kept = {name: tree.information[name] / totals[name] for name in totals}
        rows.append((v, beta, tree.n_leaves, tree.I_TX, kept, tree.information["people"]))
        for name in totals:
            image = ibtree.render_image(tree.for_variable(name), scale=2)
            from PIL import Image

            Image.fromarray(image).save(out / f"16room_v{v:g}_{name}.png", optimize=True)
        plane = path.information_plane()
        x = np.concatenate([[0.0], path.breakpoints.I_TX])
        for name, values in plane.items():
            y = np.concatenate([[0.0], values]) / totals[name]
            axis.step(x, y, where="post", label=name)
        axis.axvline(tree.I_TX, color="grey", linestyle=":", linewidth=1)
        axis.set_title(f"private weight v = {v:g}")
        axis.set_xlabel("I(T;X) (bits)")
    axes[0].set_ylabel("I(T;V) / I(X;V)")
    axes[-1].legend(loc="lower right")
    figure.tight_layout()
    figure.savefig(out / "16room_information_plane.png", dpi=110)

    print(f"map {args.map}: I(X;V) in bits: " + ", ".join(f"{n} {t:.4f}" for n, t in totals.items()))
    print()
    print("| private weight v | beta | leaves | I(T;X) bits | traversable kept | terrain kept | people leaked "
          "| I(T;people) bits |")
    print("|---|---|---|---|---|---|---|---|")
    for v, beta, leaves, i_tx, kept, leak in rows:
        print(f"| {v:g} | {beta:.6g} | {leaves} | {i_tx:.3f} | {kept['traversable']:.1%} | "
              f"{kept['terrain']:.1%} | {kept['people']:.1%} | {leak:.4f} |")


if __name__ == "__main__":
    main()

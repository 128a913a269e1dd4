"""
Planning on a MovingAI map
==========================

The paper builds abstractions so that an agent with little computation can plan on them.
:func:`ibtree.plan` searches the leaf graph of an abstraction, then refines the path on the
full-resolution grid inside the corridor of the leaves it crossed.

The MovingAI benchmark maps are GPL-licensed and not in the repository, so this example writes
a map in the same octile format (``type octile``, ``.`` free, ``@`` occupied): rooms joined by
doors, read back with :func:`ibtree.io.read_map` as any ``.map`` file would be.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import ibtree
from ibtree.io import read_map

rng = np.random.default_rng(3)
rows, columns, side = 128, 160, 32
blocked = np.zeros((rows, columns), dtype=bool)
blocked[[0, -1], :] = blocked[:, [0, -1]] = True
blocked[side:rows:side, :] = True  # walls between 4 x 5 rooms of 32 x 32 cells
blocked[:, side:columns:side] = True
for top in range(0, rows, side):  # a door in every wall segment, at a random place along it
    for left in range(0, columns, side):
        if top > 0:
            door = left + rng.integers(4, side - 8)
            blocked[top, door:door + 4] = False
        if left > 0:
            door = top + rng.integers(4, side - 8)
            blocked[door:door + 4, left] = False
        for _ in range(2):  # boxes inside the room, clear of its walls and doors
            r, c = top + rng.integers(6, side - 10), left + rng.integers(6, side - 10)
            blocked[r:r + rng.integers(2, 5), c:c + rng.integers(2, 5)] = True

text = [f"type octile\nheight {rows}\nwidth {columns}\nmap"]
text += ["".join("@" if b else "." for b in row) for row in blocked]
folder = tempfile.TemporaryDirectory()
map_path = Path(folder.name) / "rooms.map"
map_path.write_text("\n".join(text) + "\n")

data = read_map(map_path)
traversable = ibtree.traversable_cells(data)
start, goal = (3, 3), (rows - 4, columns - 4)
assert traversable[start] and traversable[goal]

# %%
# The exact best tree within 400 leaves, and the plan on it; at beta = inf the planner's result
# is a shortest path on the grid, which gives the optimal length to compare with.

levels = ibtree.compute_levels(ibtree.Problem.from_map(data))
small = ibtree.best_tree(levels, max_leaves=400).abstraction
full = ibtree.q_tree_search(levels, float("inf"))
graph = ibtree.GridGraph(traversable)
result = ibtree.Planner(small, graph).plan(start, goal)
optimal = ibtree.Planner(full, graph).plan(start, goal, exact=True)
print(f"{small.n_leaves} leaves: path of {result.length:.2f} cells, optimal {optimal.length:.2f} "
      f"(ratio {result.length / optimal.length:.4f}); the abstract path crossed {len(result.abstract_leaves)} leaves")

figure, axes = plt.subplots(figsize=(7.5, 6), layout="constrained")
axes.imshow(ibtree.render_image(small, scale=1, borders=False), alpha=0.9,
            extent=(-0.5, columns - 0.5, rows - 0.5, -0.5))
cells = np.asarray(result.cells)
axes.plot(cells[:, 1], cells[:, 0], color="tab:blue", linewidth=2, label="refined path")
lower, upper = small.leaf_boxes()
centres = (lower + upper - 1) / 2.0  # the centre of each leaf's box, in cell coordinates
abstract = centres[np.asarray(result.abstract_leaves)]
axes.plot(abstract[:, 1], abstract[:, 0], color="tab:orange", linewidth=1.5, label="abstract path (leaf centres)")
axes.plot(*start[::-1], "o", color="green", label="start")
axes.plot(*goal[::-1], "o", color="magenta", label="goal")
axes.set_title(f"Planning on the best tree within 400 leaves ({small.n_leaves} leaves)")
axes.legend(loc="lower left", fontsize=8)
folder.cleanup()
plt.show()

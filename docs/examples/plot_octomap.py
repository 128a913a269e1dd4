"""
An OctoMap: a 3-D voxel map as an octree abstraction
====================================================

OctoMap's ``.bt`` files hold a 3-D occupancy octree. :func:`ibtree.io.read_map` densifies it
over its bounding box at its finest resolution (cells without any known voxel are unknown),
and Q-tree search chooses the octree abstraction that keeps the occupancy information the
budget allows. The file is the ``geb079`` scan from the OctoMap project's data sets
(BSD-3-Clause), shipped in ``tests/data/octomap``; reading it needs the ``octomap`` extra
(pyoctomap).

The picture shows horizontal slices: the map's own cells, then abstractions, whose 3-D leaves
cut each slice into squares of their size.
"""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import ibtree
from ibtree.io import read_map

try:
    repository = Path(__file__).resolve().parents[2]
except NameError:  # the docs build runs the example in docs/examples, without __file__
    repository = Path.cwd().resolve().parents[1]
path = repository / "tests" / "data" / "octomap" / "geb079.bt"
data = read_map(path)
print(f"{path.name}: {data.shape} cells, {np.count_nonzero(data.known)} known "
      f"({np.count_nonzero(data.known) / data.known.size:.1%}), resolution {data.frame.resolution} m")

problem = ibtree.Problem.from_map(data)
levels = ibtree.compute_levels(problem)  # the one pass over the 3.5 M cells
print(f"I(X;Y) = {levels.mutual_information:.4f} bits")

# %%
# Three horizontal slices (the last axis is height): the map at full resolution (unknown cells
# blue-grey), and the best trees within 20,000 and 2,000 leaves (:func:`ibtree.best_tree`; on
# this binary map the beta-path jumps from the root alone past 20,000 leaves, so leaf
# budgets need the exact budget search). Each slice is drawn with x to the right.

trees = {
    "full resolution": ibtree.q_tree_search(levels, float("inf")),
    "best within 20,000 leaves": ibtree.best_tree(levels, max_leaves=20_000).abstraction,
    "best within 2,000 leaves": ibtree.best_tree(levels, max_leaves=2_000).abstraction,
}
heights = [data.shape[2] // 4, data.shape[2] // 2, 3 * data.shape[2] // 4]
figure, axes = plt.subplots(3, 3, figsize=(13, 6.5), layout="constrained")
for row, (name, tree) in enumerate(trees.items()):
    share = tree.I_TY / levels.mutual_information
    for column, z in enumerate(heights):
        image = ibtree.render_image(tree, slice_index=z, borders=row > 0)
        axes[row, column].imshow(image.transpose(1, 0, 2), origin="lower", interpolation="nearest")
        title = f"height {z}"
        if column == 0:
            title = f"{name}: {tree.n_leaves} leaves, {share:.2f} of I(X;Y); {title}"
        axes[row, column].set_title(title, fontsize=9, loc="left")
        axes[row, column].set_axis_off()
plt.show()

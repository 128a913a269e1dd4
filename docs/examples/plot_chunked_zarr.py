"""
A chunked zarr map: solving a map chunk by chunk
================================================

A map too large for memory is stored as a zarr array and solved chunk by chunk
(:func:`ibtree.solve_chunked`): each chunk is one node's subtree, solved on its own and reduced
to what its ancestors need, and the nodes above the chunks are solved from those summaries.
The result equals the in-memory solve. This example writes a smooth random 1024 x 1024 map
(the same generator as ``ibtree synth``), solves it in 256 x 256 chunks, and checks it against
the in-memory Q-tree search. It needs the ``outofcore`` extra (zarr, dask).
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import zarr

import ibtree
from ibtree.io.rasters import open_raster
from ibtree.io.synthetic import write_synthetic_zarr

folder = tempfile.TemporaryDirectory()
store = Path(folder.name) / "smooth.zarr"
write_synthetic_zarr(store, (1024, 1024), seed=7, chunk=256)
source = open_raster(store)
print(f"{store.name}: shape {source.shape}")

beta = 100
chunked = ibtree.solve_chunked(source, beta, chunk_side=256)
occupancy = np.asarray(zarr.open_group(store, mode="r")["occupancy"][:])
if occupancy.dtype == np.uint8:
    occupancy = occupancy / 255.0  # uint8 means p(y=1|x) = v / 255
direct = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), beta)
same = chunked.leaves.shape == direct.leaves.shape and bool((chunked.leaves == direct.leaves).all())
print(f"chunked: {chunked.n_leaves} leaves, I(T;Y) = {chunked.I_TY:.6f} bits; in memory: {direct.n_leaves} leaves, "
      f"I(T;Y) = {direct.I_TY:.6f} bits; same leaves: {same}")
assert same and abs(chunked.I_TY - direct.I_TY) <= 1e-12 * max(1.0, abs(direct.I_TY))

# %%
# The map, the abstraction (the in-memory tree, whose leaves are the chunked solve's) with the
# chunks' borders in blue, and the leaves per level:
# a leaf at level k covers 2^(depth - k) cells a side.

figure, axes = plt.subplots(1, 3, figsize=(13, 4.4), layout="constrained",
                            gridspec_kw={"width_ratios": [1, 1, 0.8]})
axes[0].imshow(occupancy, cmap="Reds", vmin=0, vmax=1)
axes[0].set_title("p(occupied | x), 1024 x 1024")
axes[1].imshow(ibtree.render_image(direct, borders=True))
for edge in range(256, 1024, 256):  # the chunks: each one node's subtree, solved on its own
    axes[1].axhline(edge - 0.5, color="tab:blue", linewidth=1)
    axes[1].axvline(edge - 0.5, color="tab:blue", linewidth=1)
axes[1].set_title(f"beta = {beta}: {chunked.n_leaves} leaves (chunks of 256 x 256)")
for ax in axes[:2]:
    ax.set_axis_off()
counts = np.bincount(chunked.leaves[:, 0], minlength=11)
axes[2].bar(np.arange(counts.size), counts, color="tab:red")
axes[2].set_yscale("log")
axes[2].set_xlabel("level (0 = root, 10 = cells)")
axes[2].set_ylabel("leaves")
axes[2].set_title("Leaves per level")
folder.cleanup()
plt.show()

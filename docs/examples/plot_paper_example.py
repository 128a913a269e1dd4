"""
The paper's numerical example: leaves, relevant information, renderings
=======================================================================

Section 5 of the paper runs Greedy and Q-tree search on a 128 x 128 occupancy grid under a
uniform prior, for betas from 1 to 1e5: the number of leaves grows with beta (the paper's
cardinality figure), ``I(T;Y) / I(X;Y)`` approaches 1 (the relevant-information figure), and
the trees at beta = 50, 100, 400 and 15000 refine the informative regions first (the
renderings). ``ibtree demo`` writes the same figures into a report; here they are drawn from
the library's own calls.

The map is the one ``ibtree demo`` uses (:func:`ibtree.default_map`): the AWS RoboMaker Small
House, cut into 3 x 3 blocks.
"""

import matplotlib.pyplot as plt
import numpy as np

import ibtree

occupancy = ibtree.default_map()
problem = ibtree.Problem.from_occupancy(occupancy)
levels = ibtree.compute_levels(problem)  # the one pass over the cells, shared by every beta
betas = ibtree.log_beta_grid(1, 1e5, 61, include=(50, 100, 400, 15000))
sweep = ibtree.sweep_betas(levels, betas)
print(f"{sweep.n_cells} cells, I(X;Y) = {sweep.I_XY:.4f} bits, H(X) = {sweep.H_X:.4f} bits")

# %%
# Leaves and relevant information against beta
# ---------------------------------------------
# The sampled betas as markers, and under them the exact step curves of every critical beta
# from :func:`ibtree.beta_path` (one pass per algorithm).

paths = {name: ibtree.beta_path(levels, algorithm=name) for name in ("greedy", "qtree")}
styles = {"greedy": dict(color="tab:orange", label="Greedy"), "qtree": dict(color="tab:blue", label="Q-tree search")}

figure, (left, right) = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
for name, path in paths.items():
    curve = sweep.curves[name]
    steps = path.breakpoints
    # The tree is the root alone below the first breakpoint, and constant between breakpoints.
    x = np.concatenate([[betas[0]], steps.beta[steps.beta >= betas[0]], [betas[-1]]]) / 100
    keep = steps.beta >= betas[0]
    below = np.searchsorted(steps.beta, betas[0], side="left")
    first_leaves = 1 if below == 0 else steps.n_leaves[below - 1]
    first_ity = 0.0 if below == 0 else steps.I_TY[below - 1]
    leaves = np.concatenate([[first_leaves], steps.n_leaves[keep], [steps.n_leaves[keep][-1]]])
    ity = np.concatenate([[first_ity], steps.I_TY[keep], [steps.I_TY[keep][-1]]])
    left.step(x, leaves / sweep.n_cells, where="post", linewidth=1, **styles[name])
    right.step(x, ity / sweep.I_XY, where="post", linewidth=1, color=styles[name]["color"])
    finite = np.isfinite(sweep.betas)
    left.plot(sweep.betas[finite] / 100, curve.n_leaves[finite] / sweep.n_cells, "o", markersize=3,
              color=styles[name]["color"])
    right.plot(sweep.betas[finite] / 100, curve.I_TY[finite] / sweep.I_XY, "o", markersize=3,
               color=styles[name]["color"])
for axes, label in ((left, r"$|\Omega_T| / |\Omega_X|$"), (right, r"$I(T;Y) / I(X;Y)$")):
    axes.set_xscale("log")
    axes.set_xlabel(r"$\beta / 100$")
    axes.set_ylabel(label)
    axes.grid(True, alpha=0.3)
left.legend()
left.set_title("Leaves against beta")
right.set_title("Relevant information against beta")

# %%
# The trees at the paper's betas
# ------------------------------
# Leaves are filled white (free) to red (occupied) with their ``p(occupied | t)``, borders
# dark grey (:func:`ibtree.render_image`).

figure, axes = plt.subplots(1, 4, figsize=(12, 3.4), layout="constrained")
for ax, beta in zip(axes, (50, 100, 400, 15000)):
    tree = ibtree.q_tree_search(levels, beta)
    ax.imshow(ibtree.render_image(tree, scale=4))
    ax.set_title(f"beta = {beta}: {tree.n_leaves} leaves")
    ax.set_axis_off()
plt.show()

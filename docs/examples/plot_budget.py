"""
A budget: the best tree within K leaves
=======================================

An agent with memory for at most K leaves needs the best tree with at most K leaves. The
beta-path jumps: on this map its first breakpoint goes from the root alone to over a thousand
leaves, so every smaller budget gets the root (0 bits). :func:`ibtree.best_tree` searches all
pruned trees (an exact dynamic program) and keeps most of the relevant information with far
fewer leaves.
"""

import matplotlib.pyplot as plt
import numpy as np

import ibtree
from ibtree.core.budget import leaf_budget_curve

occupancy = ibtree.default_map()
levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(occupancy))
I_XY = levels.mutual_information

K_max = 4000
best = leaf_budget_curve(levels, K_max)  # best I(T;Y) for every K = 1 .. K_max, one pass
steps = ibtree.beta_path(levels).breakpoints
budgets = np.arange(1, K_max + 1)
# The beta-path's answer to a budget: the tree of the largest beta within K leaves.
index = np.searchsorted(steps.n_leaves, budgets, side="right")
along_path = np.where(index > 0, steps.I_TY[np.maximum(index - 1, 0)], 0.0)

figure, axes = plt.subplots(figsize=(6.4, 4.2), layout="constrained")
axes.step(budgets, best / I_XY, where="post", color="tab:green", label="best tree within K leaves (exact)")
axes.step(budgets, along_path / I_XY, where="post", color="tab:blue", label="beta-path: largest beta within K")
axes.set_xscale("log")
axes.set_xlabel("leaf budget K")
axes.set_ylabel(r"$I(T;Y) / I(X;Y)$")
axes.grid(True, alpha=0.3)
axes.legend(loc="upper left")
axes.set_title("Relevant information within a leaf budget")
for K in (10, 100, 1000):
    print(f"K = {K:5d}: best tree keeps {best[K - 1] / I_XY:.2f} of I(X;Y), the beta-path {along_path[K - 1] / I_XY:.2f}")

# %%
# The best trees with at most 100 and 1000 leaves, and a bit budget: the tree within 2 bits of
# I(T;X), with its certified upper bound (the beta-path's concave hull at 2 bits).

within_bits = ibtree.best_tree(levels, max_bits=2.0)
print(f"max_bits=2: I(T;X) = {within_bits.abstraction.I_TX:.3f} bits, I(T;Y) = {within_bits.abstraction.I_TY:.4f}, "
      f"upper bound {within_bits.upper_bound:.4f}, gap {within_bits.gap:.2e} bits")

figure, panels = plt.subplots(1, 3, figsize=(12, 4), layout="constrained")
trees = [ibtree.best_tree(levels, max_leaves=K).abstraction for K in (100, 1000)] + [within_bits.abstraction]
titles = ["at most 100 leaves", "at most 1000 leaves", "at most 2 bits of I(T;X)"]
for ax, tree, title in zip(panels, trees, titles):
    ax.imshow(ibtree.render_image(tree, scale=3))
    ax.set_title(f"{title}: {tree.n_leaves} leaves,\nI(T;Y)/I(X;Y) = {tree.I_TY / I_XY:.2f}")
    ax.set_axis_off()
plt.show()

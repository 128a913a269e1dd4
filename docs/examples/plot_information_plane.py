"""
The information plane: uniform and Gaussian priors
==================================================

The information plane plots ``I(T;Y) / I(X;Y)`` (relevant information kept) against
``I(T;X) / H(X)`` (the cost of the abstraction), both in bits. Q-tree search is globally
optimal, so no tree lies above its curve; Greedy stops early and lies below it. The exact
curves come from the beta-path's breakpoints: every tree of the family, nothing sampled; the
markers are the trees at 61 betas from 1 to 1e5, as the paper samples them.

The second panel uses the paper's region-specific prior, a Gaussian p(x) around (row 80,
column 63), truncated to zero beyond 3 standard deviations: the abstraction spends its bits
where the agent is.
"""

import matplotlib.pyplot as plt
import numpy as np

import ibtree

occupancy = ibtree.default_map()
priors = {
    "uniform p(x)": None,
    "Gaussian p(x), truncated at 3 sd": ibtree.gaussian_prior(occupancy.shape, [80, 63], 10 * np.eye(2), truncate=3),
}
colours = {"qtree": "tab:blue", "greedy": "tab:orange"}
names = {"qtree": "Q-tree search", "greedy": "Greedy"}

figure, panels = plt.subplots(1, 3, figsize=(13, 4), layout="constrained",
                              gridspec_kw={"width_ratios": [1, 1, 0.9]})
for axes, (title, prior) in zip(panels, priors.items()):
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(occupancy, prior=prior))
    for name in ("qtree", "greedy"):
        steps = ibtree.beta_path(levels, algorithm=name).breakpoints
        # The root (0 bits) first, then the tree above every breakpoint.
        x = np.concatenate([[0.0], steps.I_TX]) / levels.entropy
        y = np.concatenate([[0.0], steps.I_TY]) / levels.mutual_information
        axes.plot(x, y, color=colours[name], label=f"{names[name]} ({len(steps)} breakpoints)")
    sweep = ibtree.sweep_betas(levels, ibtree.log_beta_grid(1, 1e5, 61))  # the paper's sampled betas
    for name in ("qtree", "greedy"):
        curve = sweep.curves[name]
        axes.plot(curve.I_TX / levels.entropy, curve.I_TY / levels.mutual_information, "o",
                  markersize=3, color=colours[name])
    axes.set_xlabel(r"$I(T;X) / H(X)$")
    axes.set_ylabel(r"$I(T;Y) / I(X;Y)$")
    axes.set_title(title)
    axes.grid(True, alpha=0.3)
    axes.legend(loc="lower right", fontsize=8)

# %%
# The tree at beta = 55 under the truncated Gaussian prior (one of the paper's renderings):
# cells far from the mean carry no weight and stay in large leaves.
tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior=priors["Gaussian p(x), truncated at 3 sd"]), 55)
panels[2].imshow(ibtree.render_image(tree, scale=3))
panels[2].plot([63 * 3 + 1], [80 * 3 + 1], "+", color="cyan", markersize=12, markeredgewidth=2)
panels[2].set_title(f"Gaussian prior, beta = 55: {tree.n_leaves} leaves")
panels[2].set_axis_off()
plt.show()

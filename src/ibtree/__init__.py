"""ibtree: information-theoretic multi-resolution abstractions of grid maps.

Implements "Q-Search Trees: An Information-Theoretic Approach Towards Hierarchical
Abstractions for Agents with Computational Limitations" (Larsson, Maity, Tsiotras): a pruned
quadtree (octree) of a grid is chosen to maximise ``I(T;Y) - I(T;X) / beta``. All measures
are in bits.

>>> import ibtree
>>> problem = ibtree.Problem.from_occupancy([[0.0, 0.0], [0.0, 1.0]])
>>> ibtree.q_tree_search(problem, float("inf")).n_leaves
4
"""

from .lazy import lazy_exports

#: Where each public name lives; imported on first use (:mod:`ibtree.lazy`), so that
#: ``import ibtree`` stays light and a program loads only the modules it uses.
_EXPORTS = {
    ".core.abstraction": ("Abstraction",),
    ".core.budget": ("BudgetResult", "best_tree"),
    ".core.levels": ("Levels", "compute_levels"),
    ".core.path": ("BetaPath", "beta_path"),
    ".core.problem": ("Problem", "gaussian_prior", "uniform_prior"),
    ".core.search": ("greedy_search", "q_tree_search"),
    ".errors": ("InputError",),
    ".export.abstraction_format": ("load", "save"),
    ".export.image": ("render_image",),
    ".export.path_format": ("load_path",),
    ".io.frame": ("Frame",),
    ".io.scenarios": ("ScenarioSet", "read_scenarios"),
    ".live.abstraction": ("LiveAbstraction",),
    ".planning.engine": ("Planner",),
    ".planning.grid": ("GridGraph", "traversable_cells"),
    ".planning.planner": ("PlanResult", "plan"),
    ".report.demo": ("default_map",),
    ".report.sweep": ("Sweep", "log_beta_grid", "sweep_betas", "write_sweep_csv"),
    ".scale.solve": ("ChunkedSolution", "solve_chunked"),
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__version__ = "0.1.0"

__all__ = [
    "Abstraction",
    "BetaPath",
    "BudgetResult",
    "ChunkedSolution",
    "Frame",
    "GridGraph",
    "InputError",
    "Levels",
    "LiveAbstraction",
    "PlanResult",
    "Planner",
    "Problem",
    "ScenarioSet",
    "Sweep",
    "beta_path",
    "best_tree",
    "compute_levels",
    "default_map",
    "gaussian_prior",
    "greedy_search",
    "load",
    "load_path",
    "log_beta_grid",
    "plan",
    "q_tree_search",
    "read_scenarios",
    "render_image",
    "save",
    "solve_chunked",
    "sweep_betas",
    "traversable_cells",
    "uniform_prior",
    "write_sweep_csv",
]

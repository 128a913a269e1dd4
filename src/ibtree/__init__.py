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

from .abstraction import Abstraction
from .errors import InputError
from .levels import Levels, compute_levels
from .path import BetaPath, beta_path
from .problem import Problem, gaussian_prior, uniform_prior
from .search import greedy_search, q_tree_search
from .sweep import Sweep, default_map, log_beta_grid, sweep_betas, write_sweep_csv

__version__ = "0.1.0"

__all__ = [
    "Abstraction",
    "BetaPath",
    "InputError",
    "Levels",
    "Problem",
    "Sweep",
    "beta_path",
    "compute_levels",
    "default_map",
    "gaussian_prior",
    "greedy_search",
    "log_beta_grid",
    "q_tree_search",
    "sweep_betas",
    "uniform_prior",
    "write_sweep_csv",
]

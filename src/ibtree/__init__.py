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
from .problem import Problem, gaussian_prior, uniform_prior
from .search import greedy_search, q_tree_search

__version__ = "0.1.0"

__all__ = [
    "Abstraction",
    "InputError",
    "Levels",
    "Problem",
    "compute_levels",
    "gaussian_prior",
    "greedy_search",
    "q_tree_search",
    "uniform_prior",
]

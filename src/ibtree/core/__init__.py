"""The paper's method: the problem, the one pass over the cells, the searches, the beta-path,
the hard budgets and the result.

Data flows down this list: :mod:`~ibtree.core.problem` (validated p(y|x), p(x), known mask)
-> :mod:`~ibtree.core.kernels` (loop kernels, compiled through :mod:`~ibtree.core.jit`) ->
:mod:`~ibtree.core.levels` (a(t), b(t) of every node) -> :mod:`~ibtree.core.search` (Q-tree
search, Greedy), :mod:`~ibtree.core.path` (every node's critical beta) and
:mod:`~ibtree.core.budget` (the best tree within K leaves or R bits) ->
:mod:`~ibtree.core.abstraction` (the tree and its measures). No I/O, no rendering.
"""

from ..lazy import lazy_exports

# No names of its own: its submodules stay reachable as attributes (ibtree.core.NAME) unimported.
__getattr__, __dir__ = lazy_exports(__name__, {})

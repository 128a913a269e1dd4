"""Several variables in one objective: relevant ones to keep, private ones to hide.

For relevant variables ``Y_1 .. Y_m`` with weights ``w_i > 0`` and private variables
``Z_1 .. Z_n`` with weights ``v_j >= 0``, each given as ``p(v | x)`` on the same grid and
with the same prior ``p(x)``, the objective of a pruned tree ``T`` is

    L(T; beta) = sum_i w_i I(T;Y_i) - sum_j v_j I(T;Z_j) - I(T;X) / beta      (bits)

(the generalisation of the G-tree follow-up of the paper: Larsson, Maity, Tsiotras,
Entropy 24(6):809, 2022). With one relevant variable of weight 1 it is the paper's
``L_Y(T; beta) = I(T;Y) - I(T;X) / beta`` (eq. tree_IB_Lagrangian).

Derivation from the paper's decomposition
-----------------------------------------
Write ``V`` for any one of the variables and ``s_V`` for its signed weight (``+w_i`` for a
relevant variable, ``-v_j`` for a private one). The encoder of ``T`` is hard and every
variable is a function of the cell only through ``p(v | x)``, so ``T - X - V`` is a Markov
chain for each ``V``, and the paper's node decomposition (eq. delta_L_agglomerative_IB,
eq. lagrangianNodeDeltaL) applies to each variable on its own: expanding node ``t`` into
its children ``C(t)`` changes

    I(T;V) by  a_V(t) = p(t) JS_Pi(p(v | c), c in C(t))  >= 0,
    I(T;X) by  b(t)   = p(t) H(Pi),   Pi = (p(c) / p(t))_c  >= 0,

and ``b(t)`` does not depend on ``V`` (it is a function of the prior alone). Both are sums
of ``phi(u) = u log u`` terms of the node masses (:mod:`ibtree.core.levels`), and the root has
``I(Root;V) = I(Root;X) = 0``, so for every pruned tree ``T``

    I(T;V) = sum_{t interior} a_V(t),          I(T;X) = sum_{t interior} b(t).

``L`` is a linear combination of these sums with fixed coefficients, hence itself a sum
over the interior nodes:

    L(T; beta) = sum_{t interior} dL(t; beta),
    dL(t; beta) = A(t) - b(t) / beta,   A(t) = sum_V s_V a_V(t)
                = sum_i w_i a_{Y_i}(t) - sum_j v_j a_{Z_j}(t).

``A(t)``, the *combined gain*, may be negative (a split that reveals more of ``Z`` than it
gains of the ``Y``); ``b(t) >= 0`` always. Every algorithm of ibtree reads only ``(A, b)``
per node, so :mod:`ibtree.core.levels` stores ``A`` where it stores ``a`` for one variable, and
each ``a_V`` beside it for the measures.

Consequences, with proofs
-------------------------
**Q-tree search stays optimal.** The paper's proof of Theorem Qsearch3 (through Lemmas
qtree2 and Qsearch2) uses only that ``L`` is the sum of a node function ``dL`` over the
interior nodes (eq. lagrangianNodeDeltaL) and the recursion ``Q(t) = max(dL(t) + sum_c Q(c),
0)``; it never uses the sign of ``dL``. The recursion is the dynamic program of the
maximum of a sum of node values over rooted subtrees: the best subtree rooted at ``t`` either
stops at ``t`` (value 0) or expands it (``dL(t)`` plus the best of each child, independently).
So Q-tree search returns the minimal optimum for any real ``A``.

**Greedy is a subtree of Q-tree search.** Greedy expands ``t`` iff its parent is expanded
and ``dL(t) > 0``. Then ``Q(t) >= dL(t) + sum_c Q(c) >= dL(t) > 0`` because ``Q >= 0``; by
induction from the root every Greedy node is a Q-tree node (Theorem
Q_search_and_greedy_soln, same argument). With private terms ``dL`` is smaller, so Greedy
may stop earlier than for the relevant variables alone.

**Theorem (nestedness).** If ``b(t) >= 0`` for every node, then for ``0 < beta_1 < beta_2``
the Q-tree ``T*(beta_1)`` is a subtree of ``T*(beta_2)``, whatever the signs of ``A``.

*Proof.* With ``gamma = 1 / beta``, ``dL(t) = A(t) - gamma b(t)`` is non-increasing in
``gamma``. By induction from the cells (``Q = 0``) upwards, ``Q(t; gamma) = max(dL(t; gamma)
+ sum_c Q(c; gamma), 0)`` is a maximum of non-increasing functions plus non-increasing
functions, hence non-increasing in ``gamma``: ``Q(t; 1/beta_1) <= Q(t; 1/beta_2)``. A node is
interior iff ``Q > 0`` on the whole path from the root to it; ``Q(u; 1/beta_1) > 0``
implies ``Q(u; 1/beta_2) > 0`` for each node ``u`` of the path, so every interior node of
``T*(beta_1)`` is interior in ``T*(beta_2)``. The same argument with ``dL`` in place of
``Q`` proves it for Greedy. (Without ``b >= 0`` it fails: a node with ``b < 0`` would close
as beta grows.) ∎

So every node has a critical ``beta*(t)`` (interior iff ``beta > beta*(t)``), and the
beta-path and the budgets carry over.

**The critical values by group merging** (:mod:`ibtree.core.path`). On ``gamma > 0``,
``Q(t; gamma) = max(f_t(gamma), 0)`` with ``f_t(gamma) = A(t) - gamma b(t) + sum_g (A_g -
gamma B_g)^+``, the sum over the groups ``g`` already formed below ``t`` (each a connected
set of nodes with summed ``A_g``, ``B_g >= 0``, critical ``gamma_g = A_g / B_g``; ``+inf``
for ``B_g = 0 < A_g``). ``f_t`` is non-increasing, so ``t`` opens exactly on ``gamma <
gamma*(t)``, the zero of ``f_t``. On the piece that contains it, ``f_t = (A(t) + sum_{g in
S} A_g) - gamma (b(t) + sum_{g in S} B_g)`` with ``S = {g : gamma_g > gamma*(t)}``, so
``gamma*(t)`` is the ratio of the merged group. The algorithm absorbs the groups in
decreasing ``gamma_g`` while ``gamma_g`` exceeds the current ratio ``r``. The mediant of two
fractions with positive denominators lies between them *whatever the signs of the
numerators*, so after absorbing ``g`` the new ratio lies in ``(r, gamma_g)``: the ratio
increases and stays below the last absorbed ``gamma_g``; the loop stops at the first group
with ``gamma_g <= r``, so it has absorbed exactly ``S`` and ``r = gamma*(t)``. (Groups of zero
cost: ``B = 0 < A`` has ratio ``+inf`` and is absorbed by any finite ratio; ``A <= 0 = B``
has ``f = A <= 0``.) A group whose ratio is ``<= 0`` (``A <= 0``) never opens for a
``gamma > 0``: the code keys groups by ``beta = 1 / gamma`` and gives such a group ``beta* =
inf``; it absorbs every group of finite key below it (correct: ``gamma_g > 0 >= r``) and is
never absorbed itself (its contribution ``(A_g - gamma B_g)^+`` is 0 on ``gamma > 0``, so no
ancestor's zero depends on it). Only groups with ``A > 0`` reach a finite breakpoint, so the
breakpoint sums of every ``a_V`` and of ``A`` are non-decreasing in beta.

**Budgets.** ``best_tree(max_leaves=K)`` maximises ``sum_{t interior} A(t) = sum_i w_i
I(T;Y_i) - sum_j v_j I(T;Z_j)`` over trees with at most ``K`` leaves. The tree knapsack
``f_t[1] = 0``, ``f_t[j] = A(t) + (max-plus convolution of the children)[j]`` is exact for
node values of any sign; a subtree where no node has ``A > 0`` is never worth expanding
(expanding it adds ``<= 0`` and leaves), so it stays one leaf; the linear-time merge is taken
only where both sequences are checked to be concave.

Representation
--------------
A several-variable :class:`~ibtree.core.problem.Problem` holds every variable's ``p(v|x)`` as
given (``variable_inputs``, ``(*grid, K)``, copied once: :func:`validated_variables`) and each
variable as a one-variable problem over the same prior and known mask
(``variable_problems``; a K = 2 variable keeps ``p(v=1|x)`` alone, as ``from_occupancy``
does), whose forms are computed from the inputs on first read (:func:`renormalised`). Small
maps take one numpy level pass per variable; large ones (:func:`use_kernels`) one compiled
pass over the inputs for every variable at once
(:func:`~ibtree.core.variable_levels.fused_variable_levels`), and their checks are compiled
too. Its ``conditional`` stacks the variables' class rows (``sum_V K_V`` of them), built only
on first read; a :class:`Variable` says which rows are its own (``start:stop``), its role and
its weight. This module knows nothing of problems or levels (they import it).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from numbers import Real

import numpy as np

from ..errors import InputError
from .kernels import KERNELS as LEVEL_KERNELS
from .variable_kernels import KERNELS

__all__ = [
    "Variable",
    "VariableSet",
    "ROLES",
    "SINGLE_NAME",
    "ROW_SUM_ATOL",
    "variable_set",
    "validated_variables",
    "stacked_conditional",
    "renormalised",
    "Renormalised",
    "use_kernels",
    "KERNELS_FROM",
    "KERNELS_LOAD_NUMBA_FROM",
]

#: The two roles a variable can have in the objective.
ROLES = ("relevant", "private")
#: Name of the only variable of a one-variable problem (``tree.information`` key).
SINGLE_NAME = "Y"
#: Rows of every ``p(v|x)`` must sum to 1 within this absolute tolerance (as for one variable).
ROW_SUM_ATOL = 1e-6
#: Largest number of grid dimensions (an octree).
_MAX_DIMENSIONS = 3


@dataclass(frozen=True)
class Variable:
    """One variable of a several-variable problem.

    Attributes
    ----------
    name : str
        Its name (unique within the problem).
    role : {"relevant", "private"}
        Relevant: its information counts with weight ``+weight``; private: ``-weight``.
    weight : float
        ``w > 0`` (relevant) or ``v >= 0`` (private).
    start, stop : int
        Its rows ``start:stop`` among the problem's stacked class rows (``K = stop - start``).
    """

    name: str
    role: str
    weight: float
    start: int
    stop: int

    @property
    def n_classes(self) -> int:
        """Number ``K`` of outcomes of the variable."""
        return self.stop - self.start

    @property
    def signed_weight(self) -> float:
        """``+w`` for a relevant variable, ``-v`` for a private one (its coefficient in L)."""
        return self.weight if self.role == "relevant" else -self.weight

    @property
    def columns(self) -> slice:
        """The slice of its rows among the stacked class rows."""
        return slice(self.start, self.stop)


@dataclass(frozen=True)
class VariableSet(Sequence):
    """The variables of a problem, relevant ones first, in the order given.

    Examples
    --------
    >>> spec = variable_set({"occupancy": 2, "terrain": 3}, {"people": 2},
    ...                     {"terrain": 0.5, "people": 2.0})
    >>> [(v.name, v.role, v.weight, v.start, v.stop) for v in spec]
    [('occupancy', 'relevant', 1.0, 0, 2), ('terrain', 'relevant', 0.5, 2, 5), ('people', 'private', 2.0, 5, 7)]
    >>> spec.combine([np.array([1.0]), np.array([2.0]), np.array([0.25])]).tolist()
    [1.5]
    """

    variables: tuple[Variable, ...]

    def __len__(self) -> int:
        return len(self.variables)

    def __getitem__(self, index):
        return self.variables[index]

    def __iter__(self) -> Iterator[Variable]:
        return iter(self.variables)

    @property
    def names(self) -> tuple[str, ...]:
        """The names, in order."""
        return tuple(v.name for v in self.variables)

    @property
    def n_columns(self) -> int:
        """Total number of class rows, ``sum_V K_V``."""
        return self.variables[-1].stop

    def by_name(self, name: str) -> Variable:
        """The variable called ``name`` (:class:`InputError` if there is none)."""
        for variable in self.variables:
            if variable.name == name:
                return variable
        raise InputError(f"variable: no variable named {name!r} (have {', '.join(self.names)})")

    def combine(self, gains: Sequence[np.ndarray]) -> np.ndarray:
        """The combined gain ``A = sum_V s_V a_V`` of per-variable gains (new array).

        ``gains[i]`` belongs to variable ``i``; all have one shape. For one relevant variable
        of weight 1 the result is a bit-for-bit copy of ``gains[0]``.
        """
        combined = np.multiply(gains[0], self.variables[0].signed_weight)
        for variable, gain in zip(self.variables[1:], gains[1:]):
            combined += variable.signed_weight * gain
        return combined

    def weighted(self, values: Sequence[float]) -> float:
        """``sum_V s_V values[V]``: the weighted information of per-variable bits."""
        total = 0.0
        for variable, value in zip(self.variables, values):
            total += variable.signed_weight * float(value)
        return total

    def index(self, name: str) -> int:
        """Position of the variable called ``name`` (:class:`InputError` if there is none)."""
        return self.variables.index(self.by_name(name))

    def describe(self) -> list[dict]:
        """The variables as JSON-ready dicts (name, role, weight, columns)."""
        return [
            {"name": v.name, "role": v.role, "weight": v.weight, "columns": [v.start, v.stop]} for v in self.variables
        ]


def _check_weight(name: str, role: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise InputError(f"weight of {name!r}: expected a number, got {value!r}")
    weight = float(value)
    if math.isnan(weight) or math.isinf(weight):
        raise InputError(f"weight of {name!r}: expected a finite number, got {weight!r}")
    if role == "relevant" and weight <= 0:
        raise InputError(f"weight of relevant {name!r}: expected a number > 0, got {weight!r}")
    if weight < 0:
        raise InputError(f"weight of private {name!r}: expected a number >= 0, got {weight!r}")
    return weight


def _check_name(name) -> str:
    if not isinstance(name, str) or not name or not name.isidentifier():
        raise InputError(f"variable name: expected a non-empty identifier (letters, digits, _), got {name!r}")
    return name


def variable_set(
    relevant: Mapping[str, int], private: Mapping[str, int] | None = None, weights: Mapping[str, float] | None = None
) -> VariableSet:
    """Validate names and weights and lay the variables' class rows out one after another.

    Parameters
    ----------
    relevant : mapping of str to int
        Name -> number of classes ``K >= 2`` of every relevant variable (at least one).
    private : mapping of str to int, optional
        The same for the private variables.
    weights : mapping of str to float, optional
        Weight per name; 1.0 for a name not given. Relevant weights ``> 0``, private
        ``>= 0``, finite.

    Returns
    -------
    VariableSet

    Raises
    ------
    InputError
        No relevant variable, a name used twice (also across the two roles) or not an
        identifier, a weight for a name that is not a variable, a NaN, infinite, negative
        (or, for a relevant variable, zero) weight.

    Examples
    --------
    >>> variable_set({}, {"people": 2})
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: relevant: need at least one relevant variable
    """
    private = {} if private is None else private
    weights = {} if weights is None else weights
    if not relevant:
        raise InputError("relevant: need at least one relevant variable")
    seen: set[str] = set()
    for name in list(relevant) + list(private):
        _check_name(name)
        if name in seen:
            raise InputError(f"variable {name!r}: the name is given twice")
        seen.add(name)
    for name in weights:
        if name not in seen:
            raise InputError(f"weights: {name!r} is not a variable (have {', '.join(sorted(seen))})")
    variables = []
    start = 0
    for role, group in (("relevant", relevant), ("private", private)):
        for name, n_classes in group.items():
            weight = _check_weight(name, role, weights.get(name, 1.0))
            variables.append(Variable(name, role, weight, start, start + int(n_classes)))
            start += int(n_classes)
    return VariableSet(tuple(variables))


def _probabilities(values, label: str, check_values: bool = True) -> np.ndarray:
    """``values`` as a float64 array of shape ``(*grid, K)`` of distributions, or the one-line
    :class:`InputError` naming ``label`` and the first bad entry (the values in [0, 1] are
    checked only with ``check_values``: the kernel checks them with the row sums)."""
    array = np.asarray(values)
    if (
        array.dtype == object
        or not (np.issubdtype(array.dtype, np.number) or array.dtype == bool)
        or np.issubdtype(array.dtype, np.complexfloating)
    ):
        raise InputError(f"{label}: expected a real numeric array, got dtype {array.dtype}")
    array = np.asarray(array, dtype=np.float64)
    if not 2 <= array.ndim <= _MAX_DIMENSIONS + 1 or min(array.shape) == 0:
        raise InputError(
            f"{label}: expected shape (*grid, K) with 1 to 3 non-empty grid dimensions, got shape {array.shape}"
        )
    if array.shape[-1] < 2:
        raise InputError(f"{label}: need K >= 2 outcomes on the last axis, got K = {array.shape[-1]}")
    if check_values and not (array.min() >= 0 and array.max() <= 1):  # NaN fails both
        bad = tuple(int(i) for i in np.argwhere(~((array >= 0) & (array <= 1)))[0])
        value = float(array[bad])
        what = "NaN" if math.isnan(value) else f"probability {value!r} outside [0, 1]"
        raise InputError(f"{label}: {what} at index {bad}")
    return array


#: From this many cells the checks and the level pass of several variables run as compiled
#: kernels once Numba is loaded (as the one-variable fused pass: ``ibtree.core.levels``).
KERNELS_FROM = 1 << 18
#: From this many cells they do even if that means loading Numba (about a second per process).
KERNELS_LOAD_NUMBA_FROM = 1 << 24


def use_kernels(n_cells: int) -> bool:
    """Whether a map of ``n_cells`` cells takes the compiled checks and level pass: from
    :data:`KERNELS_FROM` cells once Numba is loaded, from :data:`KERNELS_LOAD_NUMBA_FROM`
    cells when it is installed."""
    if n_cells >= KERNELS_FROM and (KERNELS.is_compiled or LEVEL_KERNELS.is_compiled):
        return True
    return n_cells >= KERNELS_LOAD_NUMBA_FROM and KERNELS.compiled().with_numba


def _row_sums(array: np.ndarray) -> np.ndarray:
    """Each cell's sum of ``array`` (``(*grid, K)``), added class by class in order (a
    reduction along a short last axis is several times slower): the sums the kernels'
    ``joint_rows`` make."""
    sums = array[..., 0] + array[..., 1]
    for y in range(2, array.shape[-1]):
        sums += array[..., y]
    return sums


def _check_sums(variable: Variable, array: np.ndarray) -> None:
    """Check the row sums of ``array`` (``(*grid, K)``) with numpy."""
    sums = _row_sums(array)
    # Two reductions, no temporary of the grid's size (fresh memory is slow to touch).
    if not (sums.min() >= 1.0 - ROW_SUM_ATOL and sums.max() <= 1.0 + ROW_SUM_ATOL):
        bad = tuple(int(i) for i in np.argwhere(np.abs(sums - 1.0) > ROW_SUM_ATOL)[0])
        raise InputError(f"p({variable.name}|x): the distribution at cell {bad} sums to {sums[bad]:.9g}, not 1")


def renormalised(array: np.ndarray) -> np.ndarray:
    """``p(v|x)`` of a validated input ``(*grid, K)``, each row divided by its sum, in the
    form one-variable problems hold it: ``p(v=1|x)`` of shape ``grid`` for K = 2 (as
    :meth:`ibtree.Problem.from_occupancy`), else class-major ``(K, *grid)``; read-only. The
    same divisions as the compiled pass makes where it reads the input.

    >>> renormalised(np.array([[0.5, 0.5], [0.25, 0.5]])).tolist()
    [0.5, 0.6666666666666666]
    """
    sums = _row_sums(array)
    if array.shape[-1] == 2:
        form = np.divide(array[..., 1], sums)
    else:
        form = np.empty(array.shape[-1:] + array.shape[:-1])
        for y in range(array.shape[-1]):
            np.divide(array[..., y], sums, out=form[y])
    form.flags.writeable = False
    return form


class Renormalised:
    """The :class:`~ibtree.core.deferred.Deferred` computation of a variable's form from its
    input (:func:`renormalised`, built on first read: the compiled pass reads the input)."""

    def __init__(self, array: np.ndarray):
        self.array = array

    def __call__(self, _problem) -> np.ndarray:
        return renormalised(self.array)


def _check_compiled(variable: Variable, array: np.ndarray) -> None:
    """The range and row-sum checks of :func:`_probabilities` and :func:`_check_sums` in one
    parallel pass of :func:`~ibtree.core.variable_kernels.check_rows` that writes nothing; on
    a bad row, the numpy checks give the message (the same one)."""
    compiled = KERNELS.compiled()
    rows = array.reshape(-1, variable.n_classes)
    chunks = 4 * _threads()
    if compiled.check_rows_parallel(rows, ROW_SUM_ATOL, chunks) < rows.shape[0]:
        label = f"p({variable.name}|x)"
        _probabilities(array, label)
        _check_sums(variable, array)
        raise AssertionError(f"{label}: the kernel found a bad row the numpy checks did not")  # pragma: no cover


def _threads() -> int:
    import numba

    return numba.get_num_threads()


def validated_variables(relevant: Mapping, private: Mapping | None = None, weights: Mapping | None = None):
    """Check every variable's ``p(v|x)``, names and weights.

    Parameters
    ----------
    relevant, private : mapping of str to array_like of shape (*grid, K)
        As :meth:`ibtree.Problem.from_variables` takes them.
    weights : mapping of str to float, optional

    Returns
    -------
    spec : VariableSet
    grid : tuple of int
        The grid shape all variables share.
    arrays : tuple of ndarray of float64, shape (*grid, K), read-only
        Per variable, in the order of ``spec``: its ``p(v|x)`` as given. A C-contiguous
        float64 array the caller made read-only (a memory map opened read-only, a reader's
        block) is kept as a view; any other is copied once, as
        :meth:`ibtree.Problem.from_occupancy` copies, since the caller may change their array
        while the problem is in use. Pass read-only arrays to skip the copy on large maps.
        Rows are renormalised where they are read (:func:`renormalised`).
        Large maps are checked by a compiled parallel pass (:func:`use_kernels`), which
        finds the same errors.

    Raises
    ------
    InputError
        Arrays of different grids, not numeric, outside [0, 1] or NaN, with K < 2, or rows
        not summing to 1 within :data:`ROW_SUM_ATOL`; and what :func:`variable_set` refuses.
    """
    relevant, private = dict(relevant), dict(private or {})
    arrays, grid, first = {}, None, None
    shapes = {}
    for name, values in list(relevant.items()) + list(private.items()):
        array = _probabilities(values, f"p({name}|x)", check_values=False)
        if grid is None:
            grid, first = array.shape[:-1], name
        elif array.shape[:-1] != grid:
            raise InputError(f"p({name}|x): grid {array.shape[:-1]} differs from the grid {grid} of {first!r}")
        # The caller's own writable array (or a strided one) is copied: a problem must not
        # change when they change theirs. A conversion made above is ours already.
        theirs = isinstance(values, np.ndarray) and np.may_share_memory(array, values)
        if (theirs and array.flags.writeable) or not array.flags.c_contiguous:
            array = np.array(array, dtype=np.float64, order="C")
        arrays[name], shapes[name] = array, array.shape[-1]
    spec = variable_set({n: shapes[n] for n in relevant}, {n: shapes[n] for n in private}, weights)
    compiled = use_kernels(int(np.prod(grid)))
    out = []
    for variable in spec:
        array = arrays[variable.name].view()
        array.flags.writeable = False
        if compiled:
            _check_compiled(variable, array)
        else:
            _probabilities(array, f"p({variable.name}|x)")
            _check_sums(variable, array)
        out.append(array)
    return spec, tuple(int(s) for s in grid), tuple(out)


def stacked_conditional(problem) -> np.ndarray:
    """``p(v|x)`` of every variable of a several-variable problem, class rows stacked in the
    order of ``problem.variables``: shape ``(sum_V K_V, *grid)``, read-only (built on first
    read of ``problem.conditional``; the level pass never reads it)."""
    stacked = np.concatenate([np.asarray(part.conditional) for part in problem.variable_problems])
    stacked.flags.writeable = False
    return stacked

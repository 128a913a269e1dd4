"""What several commands share on the way in: the parsers of option values (numbers, betas,
budgets, priors, fractions), the reader options ``--unknown`` / ``--depth`` and the help texts
of options that recur, and reading a MAP into its Problem.

Every parser raises :class:`~ibtree.errors.InputError` with the one-line message the command
line prints.
"""

from __future__ import annotations

import math
from pathlib import Path

import click
import numpy as np

from ..core.problem import Problem, gaussian_prior
from ..core.search import validate_beta
from ..errors import InputError
from ..io.arrays import read_array
from ..io.mapdata import UNKNOWN_POLICIES, MapData
from ..io.read import read_map

#: Spellings of infinity that float() accepts; any other text that gives inf overflowed.
_INFINITY_WORDS = ("inf", "infinity")


def parse_number(text: str, option: str, expected: str) -> float:
    """``float(text)``, refusing a finite number too large for float64 (``1e400``).

    Python's ``float("1e400")`` is ``inf``: a user who typed a (very large) finite number
    would silently get the tree of ``beta = inf``. Only ``inf`` / ``infinity`` give inf.

    >>> parse_number("1e308", "--beta", "a number"), parse_number("+Infinity", "--beta", "a number")
    (1e+308, inf)
    >>> parse_number("1e400", "--beta", "a number")
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: --beta: 1e400 is too large for a float64 (at most 1.8e308); write 'inf' for no limit
    """
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise InputError(f"{option}: expected {expected}, got {text!r}") from None
    if math.isinf(value) and text.strip().lower().lstrip("+-") not in _INFINITY_WORDS:
        raise InputError(
            f"{option}: {text.strip()} is too large for a float64 (at most 1.8e308); write 'inf' for no limit"
        )
    return value


def parse_beta(text: str) -> float:
    """Parse ``--beta``: a number > 0 or ``inf``.

    >>> parse_beta("100"), parse_beta("inf")
    (100.0, inf)
    """
    value = parse_number(text, "--beta", "a number > 0 or 'inf'")
    if math.isnan(value) or value <= 0:
        raise InputError(f"--beta: expected a number > 0 or 'inf', got {text!r}")
    return validate_beta(value)


def parse_positive_integer(text: str, option: str, expected: str = "an integer >= 1") -> int:
    """Parse an integer >= 1, or raise :class:`InputError` naming ``option`` and ``expected``.

    >>> parse_positive_integer("3", "--scale")
    3
    """
    try:
        value = int(text)
    except ValueError:
        raise InputError(f"{option}: expected {expected}, got {text!r}") from None
    if value < 1:
        raise InputError(f"{option}: expected {expected}, got {text!r}")
    return value


def parse_max_leaves(text: str, option: str = "--max-leaves") -> int:
    """Parse ``--max-leaves``: an integer >= 1.

    >>> parse_max_leaves("40")
    40
    """
    return parse_positive_integer(text, option)


def parse_max_bits(text: str, option: str = "--max-bits") -> float:
    """Parse ``--max-bits``: a number of bits >= 0 (``inf`` allowed).

    >>> parse_max_bits("2.5")
    2.5
    """
    value = parse_number(text, option, "a number of bits >= 0")
    if math.isnan(value) or value < 0:
        raise InputError(f"{option}: expected a number of bits >= 0, got {text!r}")
    return value


#: The options of ``solve`` that pick its tree, with their parsers' names.
SOLVE_TARGETS = ("beta", "max_leaves", "max_bits", "beta_for_leaves", "beta_for_bits")


def parse_solve_target(
    beta_text, max_leaves_text, max_bits_text, beta_for_leaves_text=None, beta_for_bits_text=None
) -> tuple[str, float]:
    """Exactly one of ``--beta``, ``--max-leaves``, ``--max-bits``, ``--beta-for-leaves``,
    ``--beta-for-bits``: ``(option, value)``.

    >>> parse_solve_target(None, "8", None)
    ('max_leaves', 8)
    >>> parse_solve_target(None, None, None, None, "2.5")
    ('beta_for_bits', 2.5)
    """
    texts = (beta_text, max_leaves_text, max_bits_text, beta_for_leaves_text, beta_for_bits_text)
    given = [(name, text) for name, text in zip(SOLVE_TARGETS, texts) if text is not None]
    if len(given) != 1:
        raise InputError(
            "solve: give exactly one of --beta, --max-leaves, --max-bits, --beta-for-leaves, --beta-for-bits"
        )
    name, text = given[0]
    option = "--" + name.replace("_", "-")
    if name == "beta":
        return name, parse_beta(text)
    parse = parse_max_leaves if name in ("max_leaves", "beta_for_leaves") else parse_max_bits
    return name, parse(text, option)


def parse_gaussian(text: str, ndim: int) -> tuple[list[float], float, float | None]:
    """``(mean, variance, truncate)`` of ``--prior gaussian:M0,M1[,M2]:VAR[:SIGMAS]`` for a map
    of ``ndim`` dimensions (``truncate`` None without ``:SIGMAS``), each checked.

    >>> parse_gaussian("gaussian:80,63:10:3", 2)
    ([80.0, 63.0], 10.0, 3.0)
    """
    parts = text.split(":")
    if len(parts) not in (3, 4):
        raise InputError(f"--prior: expected gaussian:M0,M1[,M2]:VAR[:SIGMAS], got {text!r}")
    try:
        mean = [parse_number(v, "--prior", "numbers") for v in parts[1].split(",")]
        variance = parse_number(parts[2], "--prior", "numbers")
        truncate = parse_number(parts[3], "--prior", "numbers") if len(parts) == 4 else None
    except InputError as error:
        if "too large" in str(error):
            raise
        raise InputError(f"--prior: numbers expected in {text!r}") from None
    if len(mean) != ndim:
        raise InputError(f"--prior: the mean has {len(mean)} coordinates but the map has {ndim} dimensions")
    if not (math.isfinite(variance) and variance > 0):
        raise InputError(f"--prior: the variance must be a finite number > 0, got {parts[2]!r}")
    if truncate is not None and not (math.isfinite(truncate) and truncate > 0):
        raise InputError(
            f"--prior: the truncation must be a finite number > 0 of standard deviations, got {parts[3]!r}"
        )
    return mean, variance, truncate


def parse_prior(text: str | None, shape: tuple[int, ...]) -> np.ndarray | None:
    """Parse ``--prior``: ``uniform``, ``gaussian:M0,M1[,M2]:VAR[:SIGMAS]`` or a ``.npy`` file.

    Gaussian coordinates are cell indices in array axis order (row, column[, slice]); VAR is
    the variance in cells squared (covariance ``VAR * I``). With ``:SIGMAS`` the prior is
    truncated: zero beyond SIGMAS standard deviations (``gaussian:80,63:10:3``).

    >>> parse_prior("uniform", (4, 4)) is None
    True

    With variance 1/2 the centre weighs ``1 / (1 + 4/e + 4/e**2)``:

    >>> round(float(parse_prior("gaussian:1,1:0.5", (3, 3))[1, 1]), 4)
    0.3319

    Truncated at 1.5 standard deviations (1.06 cells): the centre and its four neighbours.

    >>> int((parse_prior("gaussian:1,1:0.5:1.5", (3, 3)) > 0).sum())
    5
    """
    if text is None or text == "uniform":
        return None
    if text.startswith("gaussian:"):
        mean, variance, truncate = parse_gaussian(text, len(shape))
        try:
            return gaussian_prior(shape, mean, variance, truncate=truncate)
        except InputError as error:
            raise InputError(f"--prior {text}: {error}") from None
    path = Path(text)
    if path.suffix.lower() != ".npy":
        raise InputError(
            f"--prior: expected 'uniform', 'gaussian:M0,M1[,M2]:VAR[:SIGMAS]' or a .npy file, got {text!r}"
        )
    try:
        prior = read_array(path, max_cells=max_cells_option())
    except InputError as error:
        raise InputError(f"--prior: {error}") from None
    if prior.shape != tuple(shape):
        raise InputError(f"--prior: {path}: shape {prior.shape} does not match the map's {tuple(shape)}")
    return prior


def load_problem(map_path: str, prior_text: str | None, *, unknown: str = "ignore", depth: int | None = None):
    """Read a map and build its Problem; returns ``(map_data, problem)``.

    ``unknown`` and ``depth`` are the reader options of :func:`map_read_options`; the cell
    budget is the command's ``--max-cells`` (:func:`max_cells_option`).
    """
    data: MapData = read_map(map_path, unknown=unknown, depth=depth, max_cells=max_cells_option())
    return data, build_problem(data, prior_text)


MAX_CELLS_HELP = (
    "Cell budget: refuse a map that would inflate to more cells (K-class .npz: cells x (K - 1)) "
    "before allocating it  [default: 2**29]."
)
_MAX_CELLS_KEY = "ibtree.max_cells"


def _store_max_cells(ctx, _param, value):
    if value is not None:
        ctx.meta[_MAX_CELLS_KEY] = parse_positive_integer(value, "--max-cells")
    return value


def max_cells_option() -> int | None:
    """The ``--max-cells`` of the running command (None: the readers' default budget)."""
    ctx = click.get_current_context(silent=True)
    return None if ctx is None else ctx.meta.get(_MAX_CELLS_KEY)


def build_problem(data: MapData, prior_text: str | None):
    """The Problem of a map read already, with the ``--prior`` option applied."""
    prior = parse_prior(prior_text, data.shape)
    return Problem.from_map(data, prior)


UNKNOWN_HELP = "Unknown cells (ROS, OctoMap): 'ignore' gives them p(x) = 0, 'uncertain' p(y=1|x) = 0.5."
DEPTH_HELP = "OctoMap only: tree depth to densify at (16 = finest; cells 2**(16-D) * resolution)."


def map_read_options(command):
    """Add the reader options ``--unknown``, ``--depth`` and ``--max-cells`` to a command that
    reads a MAP.

    The command receives ``unknown`` (str) and ``depth`` (int or None); pass both to
    :func:`load_problem`. ``--max-cells`` reaches the readers through the click context
    (:func:`max_cells_option`), so the commands' signatures do not change.
    """
    command = click.option(
        "--max-cells", metavar="N", default=None, expose_value=False, callback=_store_max_cells, help=MAX_CELLS_HELP
    )(command)
    command = click.option("--depth", "depth", type=int, metavar="D", default=None, help=DEPTH_HELP)(command)
    command = click.option(
        "--unknown",
        "unknown",
        type=click.Choice(UNKNOWN_POLICIES),
        default="ignore",
        show_default=True,
        help=UNKNOWN_HELP,
    )(command)
    return command


PRIOR_HELP = (
    "uniform (default), gaussian:M0,M1[,M2]:VAR in cell coordinates (add :SIGMAS to make it "
    "zero beyond SIGMAS standard deviations), or PRIOR.npy"
)


def parse_beta_list(text: str, option: str) -> tuple[float, ...]:
    """Parse a comma-separated list of betas (``inf`` allowed), e.g. ``--render 50,100``.

    >>> parse_beta_list("50,100,inf", "--render")
    (50.0, 100.0, inf)
    """
    values = []
    for item in text.split(","):
        try:
            values.append(parse_beta(item.strip()))
        except InputError as error:
            if "too large" in str(error):
                raise InputError(f"{option}: {str(error).removeprefix('--beta: ')}") from None
            raise InputError(f"{option}: expected comma-separated betas > 0, got {text!r}") from None
    return tuple(dict.fromkeys(values))


def parse_fraction(text: str, option: str) -> float:
    """Parse a number in [0, 1] (``--threshold``).

    >>> parse_fraction("0.25", "--threshold")
    0.25
    """
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{option}: expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise InputError(f"{option}: expected a number in [0, 1], got {text!r}")
    return value


def parse_risk_weight(text: str) -> float:
    """Parse ``--risk-weight``: a finite number >= 0.

    >>> parse_risk_weight("2")
    2.0
    """
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"--risk-weight: expected a finite number >= 0, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise InputError(f"--risk-weight: expected a finite number >= 0, got {text!r}")
    return value


THRESHOLD_HELP = "Leaves with p(occupied | t) <= this are traversable in the leaf graph."
RISK_HELP = "Leaf-graph edge cost: distance * (1 + W * mean p(occupied | t) of the two leaves)."

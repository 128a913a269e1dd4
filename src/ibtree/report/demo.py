"""The paper's numerical example (section 5) as ``ibtree demo`` runs it: its three priors, the
texts of its report and its viewer pages.

The paper's example (section 5): a 128 x 128 occupancy grid (:func:`default_map`), uniform
p(x) with renderings at beta = 50, 100, 400, 15000, and a Gaussian p(x) with mean [80, 63] and
covariance 10 I (cell coordinates, array axis order: row 80, column 63) with renderings at
beta = 25, 55, 200, 15000 (:data:`PAPER_BETAS`, :data:`PAPER_GAUSSIAN_MEAN`,
:data:`PAPER_GAUSSIAN_COV`, the betas :func:`paper_beta_grid`). Besides those numbers, this
module holds :func:`demo_specs` (one :func:`~ibtree.report.runs.report_run` per prior:
uniform, the exact Gaussian, and the Gaussian truncated at :data:`DEMO_TRUNCATION` standard
deviations), the prose of the
report (:data:`DEMO_TITLE`, :func:`demo_intro`, :func:`exact_gaussian_note`,
:func:`truncated_gaussian_note`), the map picture (:func:`demo_map_image`) and the viewer
pages (:func:`demo_viewers`). Coordinates are cell indices in array axis order, (row,
column), row 0 at the top; measures are in bits.
"""

from __future__ import annotations

import base64
import html
import io
import math
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ..core.abstraction import Abstraction
from ..core.problem import Problem, gaussian_prior
from ..export.image import render_image
from ..io.bags import GridInfo
from ..live import LiveGrid, explore
from .pictures import map_image
from .sweep import log_beta_grid
from .viewer import viewer_html

__all__ = [
    "EXPLORATION_BETA",
    "EXPLORATION_FRAMES",
    "EXPLORATION_MESSAGES",
    "ExplorationFrame",
    "exploration_frames",
    "exploration_page",
    "DEMO_TITLE",
    "DEMO_TRUNCATION",
    "PAPER_BETAS",
    "PAPER_GAUSSIAN_COV",
    "PAPER_GAUSSIAN_MEAN",
    "default_map",
    "paper_beta_grid",
    "demo_intro",
    "demo_map_image",
    "demo_specs",
    "demo_viewers",
    "exact_gaussian_note",
    "truncated_gaussian_note",
]

#: The betas of the paper's renderings (Figures abs_vis_beta_*), per prior.
PAPER_BETAS: dict[str, tuple[float, ...]] = {
    "uniform": (50.0, 100.0, 400.0, 15000.0),
    "gaussian": (25.0, 55.0, 200.0, 15000.0),
}


#: The paper's region-specific prior: mean (row, column) in cell coordinates, covariance.
PAPER_GAUSSIAN_MEAN = (80.0, 63.0)


PAPER_GAUSSIAN_COV = 10.0


#: The demo's truncated Gaussian prior is zero beyond this many standard deviations.
DEMO_TRUNCATION = 3.0

#: The exploration strip: messages of the simulated robot on the demo map (a whole grid
#: first, then updates), frames shown, and the beta of their abstractions.
EXPLORATION_MESSAGES = 40
EXPLORATION_FRAMES = 5
EXPLORATION_BETA = 100.0


def default_map() -> np.ndarray:
    """The 128 x 128 occupancy grid of ``ibtree demo``: p(y = 1 | x) per cell.

    Built from the AWS RoboMaker Small House ROS map (MIT-0) by 3 x 3 block averaging of its
    known pixels; blocks with no known pixel are 0.5. Row 0 is the top of the map image. See
    ``ibtree/report/data/README.md`` and ``scripts/make_default_map.py``.

    Returns
    -------
    occupancy : ndarray of float64, shape (128, 128)
        A new array each call.

    Examples
    --------
    >>> occupancy = default_map()
    >>> occupancy.shape, float(occupancy.min()), float(occupancy.max())
    ((128, 128), 0.0, 1.0)
    """
    with resources.files("ibtree.report").joinpath("data", "default_map.npy").open("rb") as handle:
        return np.load(handle, allow_pickle=False).astype(np.float64)


def paper_beta_grid() -> np.ndarray:
    """The betas of ``ibtree demo``: 61 log-spaced from 1 to 1e5, every beta of
    :data:`PAPER_BETAS` and ``inf``.

    >>> betas = paper_beta_grid()
    >>> betas.size, float(betas[0]), float(betas[-1])
    (68, 1.0, inf)
    """
    extra = [*PAPER_BETAS["uniform"], *PAPER_BETAS["gaussian"], math.inf]
    return log_beta_grid(1.0, 1e5, 61, include=extra)


#: Title of the demo's report page.
DEMO_TITLE = "ibtree demo: the numerical example of Q-Search Trees"


def demo_intro(n_betas: int) -> str:
    """The introduction of the demo's report: where the map comes from, what was run.

    Parameters
    ----------
    n_betas : int
        Number of betas swept per prior (``paper_beta_grid().size``).

    Examples
    --------
    >>> intro = demo_intro(68)
    >>> intro.startswith("Section 5 of Larsson, Maity and Tsiotras"), "at 68 betas" in intro
    (True, True)
    """
    return (
        "Section 5 of Larsson, Maity and Tsiotras, 'Q-Search Trees', reproduced on the 128 x 128 "
        "occupancy grid shipped with ibtree (the AWS RoboMaker Small House map, 3 x 3 block "
        "averages of its known pixels, unknown blocks p = 0.5; see ibtree/report/data/README.md). "
        f"Greedy and Q-tree search are run at {n_betas} betas for each prior. Coordinates are "
        "cell indices in array axis order: (row, column), row 0 at the top."
    )


def exact_gaussian_note(prior: np.ndarray) -> str:
    """The note under the exact Gaussian prior's section: why splits appear far from the mean.

    Parameters
    ----------
    prior : ndarray
        The exact Gaussian p(x) of the demo; its smallest share of the peak,
        ``prior.min() / prior.max()``, is quoted.

    Examples
    --------
    >>> "1e-40 at the farthest corner" in exact_gaussian_note(np.array([1e-40, 1.0]))
    True
    """
    return (
        "This is the exact Gaussian, computed in log space: p(x) is positive at every cell (about "
        f"1e-35 of its peak forty cells from the mean, {prior.min() / prior.max():.0e} at the farthest "
        "corner). The sign of dL(t) = "
        "p(t) [JS - H(Pi) / beta] does not depend on the scale of p(t), only on how t's mass is shared "
        "among its children and on what they hold. So where p(x) is tiny but not zero splits can still "
        "pay for themselves: they appear in the renderings far from the mean while carrying a "
        "negligible share of I(T;Y). Almost all of the relevant information is resolved near the mean. "
        "The truncated prior below is the one that looks like the paper's figures."
    )


def truncated_gaussian_note(prior: np.ndarray, truncated: np.ndarray) -> str:
    """The note under the truncated Gaussian prior's section: where the tree refines, and how
    the two priors differ.

    Parameters
    ----------
    prior, truncated : ndarray, same shape
        The exact Gaussian p(x) and the same Gaussian set to zero beyond
        :data:`DEMO_TRUNCATION` standard deviations; the exact prior's mass
        on the cells where ``truncated`` is zero, ``prior[truncated == 0].sum()``, is quoted.

    Examples
    --------
    >>> note = truncated_gaussian_note(np.array([0.25, 0.75]), np.array([0.0, 1.0]))
    >>> note.startswith("Here p(x) = 0 exactly beyond 3 standard deviations")
    True
    >>> "which hold 25.0% of the exact prior's mass" in note
    True
    """
    mean_text = ",".join(f"{v:g}" for v in PAPER_GAUSSIAN_MEAN)
    return (
        f"Here p(x) = 0 exactly beyond {DEMO_TRUNCATION:g} standard deviations of the mean "
        f"(gaussian:{mean_text}:{PAPER_GAUSSIAN_COV:g}:"
        f"{DEMO_TRUNCATION:g} on the command line). A node without mass has a(t) = b(t) = 0, so it is "
        "never split: the tree refines only where p(x) > 0 and stays coarse everywhere else, which is "
        "the paper's look ('the algorithm refines only regions for which p(x) > 0'). The two priors "
        f"differ only in the cells beyond the cut-off, which hold {prior[truncated == 0].sum():.1%} of "
        "the exact prior's mass, each below exp(-4.5) = 1.1% of its peak; compare the leaf counts in the "
        "two tables: the exact prior's trees keep growing with beta through splits far from the mean, "
        "the truncated prior's stop once the disc around the mean is resolved. Cells outside the "
        "cut-off are still known (the map observed them): they are drawn with their leaf's mean "
        "occupancy, not as unknown."
    )


def demo_specs(occupancy: np.ndarray) -> list[dict]:
    """The demo's three runs on an occupancy grid, as keyword arguments of
    :func:`~ibtree.report.figures.report_run` (all but ``betas``).

    Parameters
    ----------
    occupancy : ndarray of float, shape (rows, columns)
        p(y = 1 | x) per cell (the demo passes :func:`~ibtree.report.sweep.default_map`). Some
        cell must lie within :data:`DEMO_TRUNCATION` standard deviations of
        the mean (row 80, column 63), or :class:`~ibtree.errors.InputError` is raised.

    Returns
    -------
    list of dict
        In this order: ``uniform`` (uniform p(x)), ``gaussian`` (the paper's Gaussian,
        exact) and ``gaussian_truncated`` (zero beyond :data:`DEMO_TRUNCATION`
        standard deviations), each with ``problem``, ``label``, ``slug``, ``title`` and
        ``render_betas`` (:data:`PAPER_BETAS`), and for the Gaussians
        ``prior``, ``prior_mean`` and ``note``.

    Examples
    --------
    >>> from ibtree.report.demo import default_map
    >>> specs = demo_specs(default_map())
    >>> [spec["slug"] for spec in specs], specs[0]["render_betas"]
    (['uniform', 'gaussian', 'gaussian_truncated'], (50.0, 100.0, 400.0, 15000.0))
    """
    prior = gaussian_prior(occupancy.shape, PAPER_GAUSSIAN_MEAN, PAPER_GAUSSIAN_COV)
    truncated = gaussian_prior(occupancy.shape, PAPER_GAUSSIAN_MEAN, PAPER_GAUSSIAN_COV, truncate=DEMO_TRUNCATION)
    mean_text = ", ".join(f"{v:g}" for v in PAPER_GAUSSIAN_MEAN)
    radius = DEMO_TRUNCATION * math.sqrt(PAPER_GAUSSIAN_COV)
    return [
        dict(
            problem=Problem.from_occupancy(occupancy),
            label="uniform",
            slug="uniform",
            title="Region-agnostic abstraction: uniform p(x)",
            render_betas=PAPER_BETAS["uniform"],
        ),
        dict(
            problem=Problem.from_occupancy(occupancy, prior=prior),
            label="gaussian",
            slug="gaussian",
            title=f"Region-specific abstraction: Gaussian p(x), mean [{mean_text}], covariance "
            f"{PAPER_GAUSSIAN_COV:g} I",
            render_betas=PAPER_BETAS["gaussian"],
            prior=prior,
            prior_mean=PAPER_GAUSSIAN_MEAN,
            note=exact_gaussian_note(prior),
        ),
        dict(
            problem=Problem.from_occupancy(occupancy, prior=truncated),
            label="gaussian_truncated",
            slug="gaussian_truncated",
            title=f"Region-specific abstraction: the same Gaussian, zero beyond {DEMO_TRUNCATION:g} standard "
            f"deviations ({radius:.1f} cells)",
            render_betas=PAPER_BETAS["gaussian"],
            prior=truncated,
            prior_mean=PAPER_GAUSSIAN_MEAN,
            note=truncated_gaussian_note(prior, truncated),
        ),
    ]


def demo_map_image(occupancy: np.ndarray) -> np.ndarray:
    """The demo's map picture: :func:`~ibtree.report.figures.map_image` of ``occupancy`` (every cell
    known), white free to red occupied.

    Parameters
    ----------
    occupancy : ndarray of float, shape (rows, columns)
        p(y = 1 | x) per cell.

    Returns
    -------
    rgb : ndarray of uint8, shape (rows, columns, 3)

    Examples
    --------
    >>> demo_map_image(np.array([[0.0, 1.0]])).tolist()
    [[[255, 255, 255], [200, 0, 0]]]
    """
    return map_image(np.stack([1.0 - occupancy, occupancy], axis=-1))


def demo_viewers(specs: list[dict]) -> list[tuple[str, str, str]]:
    """The viewer page of each demo run, both algorithms, and the exploration strip
    (:func:`exploration_page` of :func:`exploration_frames` of the uniform run's map):
    ``(file name, caption, HTML)``.

    Parameters
    ----------
    specs : list of dict
        :func:`demo_specs`.

    Returns
    -------
    list of (str, str, str)
        ``("viewer_<slug>.html", title, page)`` per spec, the page of
        :func:`~ibtree.report.viewer.viewer_html` titled ``"ibtree demo: <title>"``; then
        ``("exploration.html", caption, page)``.
    """
    pages = []
    for spec in specs:
        problem = spec["problem"]
        # The shipped grid has no unknown cells (its unknown blocks hold p = 0.5), and a cell
        # the Gaussian prior weighs nearly nothing is still known.
        page = viewer_html(
            problem,
            known=problem.known,
            title=f"ibtree demo: {spec['title']}",
            source=f"demo map, p(x) {spec['label']}",
        )
        pages.append((f"viewer_{spec['slug']}.html", spec["title"], page))
    world = specs[0]["problem"].occupancy
    pages.append(
        (
            "exploration.html",
            "An exploration of the demo map, frame by frame",
            exploration_page(exploration_frames(world)),
        )
    )
    return pages


# -- the exploration strip -------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ExplorationFrame:
    """One frame of the exploration strip.

    Attributes
    ----------
    message : int
        Index of the exploration's message after which the frame is taken.
    cells : ndarray of int8, shape (rows, columns)
        The robot's grid then, ROS order (row 0 the bottom row): -1 unknown, else percent.
    values : ndarray of int8, same shape
        The live abstraction's grid, as ``ibtree stream`` writes it (ROS order).
    tree : Abstraction
        The live abstraction itself.
    """

    message: int
    cells: np.ndarray
    values: np.ndarray
    tree: Abstraction


def exploration_frames(
    world: np.ndarray,
    *,
    messages: int = EXPLORATION_MESSAGES,
    frames: int = EXPLORATION_FRAMES,
    beta: float = EXPLORATION_BETA,
    seed: int = 0,
) -> list[ExplorationFrame]:
    """A simulated exploration of ``world`` (:func:`~ibtree.live.explore`, as ``ibtree synth
    --explore`` runs it) abstracted message by message by a :class:`~ibtree.live.LiveGrid`
    (as ``ibtree stream`` does), with ``frames`` snapshots evenly spaced over the messages
    (the first and the last included).

    Parameters
    ----------
    world : ndarray of float, shape (rows, columns)
        ``p(y=1|x)``, array order.
    messages, frames : int
    beta : float
    seed : int

    Returns
    -------
    list of ExplorationFrame

    Examples
    --------
    >>> world = np.zeros((16, 16)); world[:, 8] = 1.0
    >>> strip = exploration_frames(world, messages=4, frames=2, beta=10)
    >>> [frame.message for frame in strip], strip[0].values.shape
    ([0, 3], (16, 16))
    """
    rows, cols = np.shape(world)
    info = GridInfo(resolution=1.0, width=cols, height=rows, origin=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    wanted = set(np.rint(np.linspace(0, messages - 1, frames)).astype(int).tolist())
    live = LiveGrid(beta)
    cells = None
    out = []
    for index, message in enumerate(explore(world, messages=messages, full_every=messages, seed=seed)):
        if message.kind == "grid":
            cells = message.data.copy()
            live.grid(info, message.data)
        else:
            height, width = message.data.shape
            cells[message.y : message.y + height, message.x : message.x + width] = message.data
            live.update(message.x, message.y, message.data)
        if index in wanted:
            out.append(ExplorationFrame(index, cells.copy(), live.values.copy(), live.live.abstraction))
    return out


def _png_data_uri(rgb: np.ndarray) -> str:
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(rgb).save(buffer, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


#: The strip page's policy: no script, nothing from the network; its images are inline.
_STRIP_POLICY = "default-src 'none'; style-src 'unsafe-inline'; img-src data:"


def exploration_page(frames: list[ExplorationFrame], *, beta: float = EXPLORATION_BETA) -> str:
    """The exploration strip as a self-contained HTML page: each frame's abstraction drawn
    (:func:`~ibtree.export.image.render_image`, leaf borders; unknown cells blue-grey),
    captioned with its message, leaves and known cells.

    >>> world = np.zeros((16, 16)); world[:, 8] = 1.0
    >>> page = exploration_page(exploration_frames(world, messages=4, frames=2, beta=10), beta=10)
    >>> page.count("<img ")
    2
    """
    figures = []
    for frame in frames:
        tree = frame.tree
        known = float((frame.cells >= 0).mean())
        caption = f"message {frame.message + 1}: {tree.n_leaves} leaves, {100 * known:.0f}% of the cells known"
        figures.append(
            f'<figure><img src="{_png_data_uri(render_image(tree, scale=2))}" alt="{html.escape(caption)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>"
        )
    title = f"An exploration of the demo map, abstracted as it is mapped (beta {beta:g})"
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f'<meta http-equiv="Content-Security-Policy" content="{_STRIP_POLICY}">'
        f"<title>{html.escape(title)}</title><style>"
        "body{font-family:sans-serif;margin:0.5em}div{display:flex;flex-wrap:wrap;gap:0.5em}"
        "figure{margin:0}figcaption{font-size:0.8em;max-width:256px}</style></head><body>"
        f"<p>{html.escape(title)}: a simulated robot with a range sensor (ibtree synth --explore) "
        "drives through the map; after each message the live abstraction (ibtree stream) is "
        "updated, and equals a fresh Q-tree search of the map known so far.</p>"
        f"<div>{''.join(figures)}</div></body></html>\n"
    )

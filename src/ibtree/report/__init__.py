"""What people look at: beta sweeps, figures, the HTML report, the interactive viewer, the
planning benchmark's report and the paper's demo. Templates and scripts are package data
(``report/data``)."""

from ..lazy import lazy_exports

# No names of its own: its submodules stay reachable as attributes (ibtree.report.NAME) unimported.
__getattr__, __dir__ = lazy_exports(__name__, {})

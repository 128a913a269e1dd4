"""The public API: every name in __all__ resolves, and import stays light."""

import subprocess
import sys

import ibtree


def test_every_name_in_all_resolves():
    for name in ibtree.__all__:
        assert getattr(ibtree, name) is not None, name
    assert len(set(ibtree.__all__)) == len(ibtree.__all__)


def test_import_does_not_load_matplotlib():
    code = "import sys, ibtree; print('matplotlib' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"

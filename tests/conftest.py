import sys
from pathlib import Path

from hypothesis import HealthCheck, settings

# Make the helper modules (oracle, strategies) importable from the tests.
sys.path.insert(0, str(Path(__file__).resolve().parent))

# Deterministic, bounded property runs: CI must be reproducible and quick.
settings.register_profile(
    "ibtree", max_examples=150, deadline=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("ibtree")

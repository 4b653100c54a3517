import sys
from pathlib import Path

# Test helpers (independent_search.py) live next to the tests.
sys.path.insert(0, str(Path(__file__).parent))

import os

# The suite runs on two pytest-xdist workers (pyproject addopts): one torch / OpenMP thread each, so
# that the two never spin against each other on a 2-core machine (subprocesses inherit the setting).
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"

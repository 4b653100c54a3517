import sys
from pathlib import Path

# Test helpers (independent_search.py) live next to the tests.
sys.path.insert(0, str(Path(__file__).parent))

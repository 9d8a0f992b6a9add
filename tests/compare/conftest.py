"""tests/ on sys.path, so the naive twins in tests/reference import as ``reference.*`` when
only this folder is collected."""
import sys
from pathlib import Path

_TESTS = str(Path(__file__).resolve().parent.parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)

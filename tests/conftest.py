"""Test-suite set-up: put this folder on sys.path, so the helpers in ``tests/reference/``
import as ``from reference.naive import ...`` from test files in any sub-folder.

Test folders have no ``__init__.py`` (pytest's rootdir-relative "prepend" import mode puts each
test file's folder on sys.path), so every test file needs a basename unique in the whole tree.
"""
from __future__ import annotations

import sys
from pathlib import Path

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)

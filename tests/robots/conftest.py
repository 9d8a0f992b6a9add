import pytest

pytest.importorskip("pinocchio")

"""Every public module, function, class and method of pidac has a docstring (like python-control's
``docstrings_test.py``): a new undocumented public name fails here, by name."""
from __future__ import annotations

import enum
import types

import public_api


def test_every_public_name_is_documented():
    missing = public_api.undocumented()
    assert not missing, "undocumented public names:\n  " + "\n  ".join(missing)


def test_the_check_catches_an_undocumented_name(monkeypatch):
    # the check itself can fail: a module with an undocumented function, method and enum
    mod = types.ModuleType("pidac._fake_public")
    mod.__doc__ = "A module."

    def f():
        pass

    class K:
        """A class."""

        def m(self):
            pass

    f.__module__ = K.__module__ = mod.__name__
    mod.f, mod.K, mod.E = f, K, enum.IntEnum("E", ["A"])
    mod.E.__module__ = mod.__name__
    mod.__all__ = ["f", "K", "E"]
    monkeypatch.setattr(public_api, "public_modules", lambda: [mod.__name__])
    monkeypatch.setattr(public_api.importlib, "import_module", lambda name: mod)
    assert public_api.undocumented() == ["pidac._fake_public.f", "pidac._fake_public.K.m",
                                         "pidac._fake_public.E"]


def test_public_modules_cover_the_packages():
    mods = public_api.public_modules()
    for m in ("pidac", "pidac.blocks.esds", "pidac.control.controller", "pidac.sim.scenario",
              "pidac.paper.html", "pidac.rt.driver", "pidac.sweep.spec", "pidac.analysis.tuner"):
        assert m in mods
    assert not any(part.startswith("_") for m in mods for part in m.split("."))

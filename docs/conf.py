"""Sphinx configuration of the pidac documentation: MyST pages, the API from the docstrings,
an executed examples gallery. Built offline (no intersphinx), with warnings as errors:

    .venv/bin/sphinx-build -W --keep-going -b html docs docs/_build/html
"""
from __future__ import annotations

import io
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MPLBACKEND", "Agg")

import pidac  # noqa: E402

project = "pidac"
author = "the pidac authors"
copyright = "pidac authors, MIT licence"
release = version = pidac.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "auto_examples/*.ipynb", "auto_examples/*.py", "auto_examples/*.zip",
                    "auto_examples/*.md5", "auto_examples/*.codeobj.json"]
templates_path = ["_templates"]
html_theme = "alabaster"
html_theme_options = {"description": "PID-DAC with ESDS and online identification", "fixed_sidebar": True}
html_static_path: list[str] = []

myst_heading_anchors = 3

autosummary_generate = True
autosummary_ignore_module_all = True  # submodules are listed whatever __all__ says
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_format = "fully-qualified"
# a short type name in a signature (``run: Run``) that two modules define is linked to one of
# them with a warning; the docstrings say which
suppress_warnings = ["ref.python"]
autodoc_inherit_docstrings = False
# pydantic models: their generated members are documented by pydantic, not here
autodoc_pydantic_skip = {"model_config", "model_fields", "model_computed_fields"}

sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "show_memory": False,
    "image_scrapers": ("matplotlib",),
}

# Docstrings are written as plain text with aligned equations (``ẋ1 = x2  (Eq. 2)``) more
# often than as reStructuredText. One that does not parse cleanly as reST is shown verbatim
# (a literal block keeps the equations' alignment) instead of being rendered with errors.
_ROLE = re.compile(r":(?:[a-z]+:)?[a-z]+:`~?([^`]+)`")
PLAIN: list[str] = []


def _parses_cleanly(text: str) -> bool:
    from docutils import nodes
    from docutils.core import publish_doctree
    stream = io.StringIO()
    tree = publish_doctree(_ROLE.sub(r"``\1``", text), settings_overrides={
        "report_level": 2, "halt_level": 5, "warning_stream": stream, "file_insertion_enabled": False})
    return not stream.getvalue() and not any(tree.findall(nodes.problematic))


def _process_docstring(app, what, name, obj, options, lines):
    if what == "module":
        _CURRENT["module"] = name
    if not lines or _parses_cleanly("\n".join(lines)):
        return
    PLAIN.append(name)
    body = ["    " + line if line.strip() else "" for line in lines]
    lines[:] = ["::", "", *body, ""]


_CURRENT = {"module": ""}


def _skip_member(app, what, name, obj, skip, options):
    if what == "class" and (name in autodoc_pydantic_skip or name.startswith("model_")):
        return True
    if what == "module":
        # a name a package re-exports is documented once, where it is defined
        home = getattr(getattr(obj, "py_func", obj), "__module__", None)
        if home and home.startswith("pidac") and home != _CURRENT["module"]:
            return True
    return None


def _report_plain(app, exc):
    if exc is None:
        from sphinx.util import logging
        logging.getLogger(__name__).info(f"pidac: {len(PLAIN)} docstrings shown verbatim (not reST)")


def setup(app):
    app.connect("autodoc-process-docstring", _process_docstring)
    app.connect("autodoc-skip-member", _skip_member)
    app.connect("build-finished", _report_plain)

"""Sphinx configuration of the shapesort docs site.

Build it with warnings as errors, as tests/test_docs.py does::

    sphinx-build -W --keep-going -b html docs docs/_build/html
"""

from __future__ import annotations

import sys
from pathlib import Path

import shapesort

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))  # the site's own hooks, docs/_ext/shapesort_docs.py

project = "shapesort"
author = "The shapesort authors"
copyright = "2026, The shapesort authors (MIT licence)"
release = version = shapesort.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",  # agent.py and the replay buffers write Google-style "Args:" sections
    "sphinx.ext.viewcode",
    "shapesort_docs",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
# Only the pages are sources: data/ holds benchmark outputs that results.md links to, _scripts/
# generates pages and GIFs, _ext/ holds the hooks, _static/ what the pages show.
exclude_patterns = ["_build", "data", "_scripts", "_ext", "_static", "**/__pycache__", ".DS_Store"]

# ---- MyST
# results.md and the other pages link to sections by their GitHub-style anchors
# (results.md#the-difficulty-ladder), the ids MyST gives headings down to this depth.
myst_heading_anchors = 3

# ---- autodoc
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
# ShapeSortEnv would inherit Gymnasium's docstrings of step, reset and render, whose sections make
# docutils warn; the class docstring is the env's contract, so the methods show their signatures.
autodoc_inherit_docstrings = False
autodoc_default_options = {"show-inheritance": True}
napoleon_google_docstring = True
napoleon_numpy_docstring = False

# results.md links its raw outputs as the folder data/: the site serves it with a listing.
linked_folders = ["data"]

# ---- HTML
html_theme = "furo"
html_title = f"shapesort {release}"
html_static_path = ["_static"]
html_css_files = ["shapesort.css"]
html_theme_options = {"sidebar_hide_name": False, "navigation_with_keys": True}

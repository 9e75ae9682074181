"""Sphinx configuration: ``python -m sphinx -W -b html docs docs/_build/html``."""

import os
import sys

sys.path.insert(0, os.path.abspath(".."))

import chainode  # noqa: E402

project = "chainode"
author = "the chainode developers"
release = chainode.__version__
version = release

extensions = [
    "myst_parser",            # the pages are Markdown (they read on GitHub too)
    "numpydoc",               # the API reference from the numpydoc docstrings
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3
exclude_patterns = ["_build"]
# the study reports are written for reading on their own: their headings may
# skip a level, and they cross-link files that are not part of the site
suppress_warnings = ["myst.header", "myst.xref_missing"]

numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks = set()
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": False}

html_theme = "pydata_sphinx_theme"
html_title = f"chainode {release}"
html_theme_options = {"navigation_depth": 2, "show_toc_level": 2}

"""Sphinx configuration of the sb3_bonn documentation (``make docs``), laid out as SB3's."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent))  # cli_page, the parser of the command-line page

import sb3_bonn  # noqa: E402  (after the path, so that a source checkout documents itself)

project = "sb3_bonn"
author = "sb3_bonn contributors"
copyright = "2026, sb3_bonn contributors"
release = version = sb3_bonn.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "sphinxarg.ext",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"show-inheritance": True}
# The constructors' keywords are documented on the class (SB3's way: ``:param`` in the class docstring).
autoclass_content = "class"
myst_heading_anchors = 3
# Flags keep their two hyphens: "--seed", not an en dash.
smartquotes = False
# The command-line page's literal blocks are help text, not Python.
highlight_language = "none"

html_theme = "sphinx_rtd_theme"
html_title = f"sb3_bonn {release}"
html_static_path = ["_static"]
html_css_files = ["custom.css"]

"""Sphinx configuration of the gfimu docs (built by ../scripts/docs.sh)."""

import sys
from pathlib import Path

import gfimu

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

project = "gfimu"
author = "gfimu developers"
copyright = "the gfimu developers; MIT or Apache-2.0"
version = release = gfimu.__version__

extensions = ["sphinx.ext.autodoc", "numpydoc", "runcode"]
exclude_patterns = ["_build"]
root_doc = "index"

# The API: members in source order, the signatures as written, NumPy-style sections.
autodoc_member_order = "bysource"
autodoc_typehints = "none"
autodoc_default_options = {"members": True, "show-inheritance": False}
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
numpydoc_class_members_toctree = False

html_theme = "alabaster"
html_theme_options = {"description": "Gyro-free and gyro-reduced IMUs", "page_width": "1100px"}
html_static_path: list[str] = []
html_show_sourcelink = False

"""Sphinx configuration of the sb3_sc docs site (``make docs``: warnings are errors)."""

from pathlib import Path

project = "sb3_sc"
author = "sb3_sc developers"
release = (Path(__file__).resolve().parents[1] / "sb3_sc" / "version.txt").read_text().strip()
extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.viewcode"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build"]
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": True}
myst_heading_anchors = 3
myst_all_links_external = True  # links into results/ and the code point at the repository, not at pages
html_theme = "alabaster"
html_title = f"sb3_sc {release}"
nitpicky = False

"""Sphinx configuration of the bayesmap documentation (``sphinx-build -W docs docs/_build``)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import bayesmap

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MPLBACKEND", "Agg")
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):  # small matrices: one thread
    os.environ.setdefault(_var, "1")

project = "bayesmap"
author = "bayesmap developers"
copyright = "2026, bayesmap developers"
release = bayesmap.__version__
version = release

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx_gallery.gen_gallery",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "tutorials_src", "tutorials/*.ipynb", "**.codeobj.json",
                    "**.md5", "tutorials/*.py"]
myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3
suppress_warnings = ["myst.header"]  # pages carved from the README start some lists at H3

autosummary_generate = True
autosummary_ignore_module_all = False  # a module's page lists its __all__
autodoc_default_options = {"members": False}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

sphinx_gallery_conf = {
    "examples_dirs": ["tutorials_src"],
    "gallery_dirs": ["tutorials"],
    "filename_pattern": r"/tutorial_",
    "ignore_pattern": r"__init__\.py",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
}

html_theme = "pydata_sphinx_theme"
html_title = f"bayesmap {release}"
html_static_path: list[str] = []
html_theme_options = {
    "show_toc_level": 2,
    "navigation_with_keys": False,
    "secondary_sidebar_items": ["page-toc"],
}
html_sidebars = {"index": [], "getting_started": []}


# ------------------------------------------------------------------------------ the API page
def _api_page() -> str:
    """The API reference: every name of ``bayesmap.__all__``, by what it is, each with its own
    page generated from its docstring (autosummary)."""
    import inspect

    groups: dict[str, list[str]] = {"Classes": [], "Functions": [], "Modules": []}
    for name in sorted(bayesmap.__all__, key=str.lower):
        obj = getattr(bayesmap, name)
        if inspect.ismodule(obj):
            groups["Modules"].append(name)
        elif inspect.isclass(obj):
            groups["Classes"].append(name)
        elif callable(obj):
            groups["Functions"].append(name)
    lines = ["# API reference", "",
             "Every public name of `bayesmap` (`import bayesmap as bm`), generated from its",
             "docstring. Parameters are documented with their units; the conventions they",
             "follow are in {doc}`guide/forward_model`.", ""]
    for title, names in groups.items():
        lines += [f"## {title}", "", "```{eval-rst}", ".. currentmodule:: bayesmap", "",
                  ".. autosummary::", "   :toctree: generated", "   :nosignatures:", ""]
        lines += [f"   {n}" for n in names] + ["```", ""]
    lines += ["The constants `bm.PARAMETERS` (the default model's parameters, in order) and",
              "`bm.__version__` complete the public names.", ""]
    return "\n".join(lines)


_api = Path(__file__).with_name("api.md")
if not _api.exists() or _api.read_text() != _api_page():
    _api.write_text(_api_page())

# numpydoc's validation, every check that the public API passes today (a regression is a
# warning, and -W fails the build); the ones left out are the gaps listed in
# docs/development.md ("Docstrings"): see there before adding to this set.
numpydoc_validation_checks = {"all", "SA01", "EX01", "PR01", "RT01", "ES01", "SS06", "PR04",
                              "PR08", "PR07", "GL02", "RT03", "SS02", "SS05", "PR03", "RT04"}
# a class's docstring documents its constructor
numpydoc_validation_exclude = {r"\.__init__$"}

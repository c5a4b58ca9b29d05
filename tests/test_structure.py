"""The package's shape: no import cycle (lazy imports included), small modules, a learnable API."""

from __future__ import annotations

import ast
from pathlib import Path

import bayesmap as bm

PKG = Path(bm.__file__).parent
MODULES = {p.stem: p for p in PKG.glob("*.py")}


def _imports(path: Path) -> set[str]:
    """bayesmap modules imported anywhere in a file, function bodies included."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "bayesmap":
            parts = node.module.split(".")
            if len(parts) > 1:
                out.add(parts[1])
            else:  # from bayesmap import x: a module, or a name of the package itself
                out.update(a.name if a.name in MODULES else "__init__" for a in node.names)
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "bayesmap":
                    out.add(parts[1] if len(parts) > 1 else "__init__")
    return out - {path.stem}


def test_no_import_cycle_even_through_lazy_imports() -> None:
    graph = {name: _imports(path) for name, path in MODULES.items()}
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for dep in sorted(graph.get(node, ())):
            assert state.get(dep) != 1, "import cycle: " + " -> ".join([*trail, node, dep])
            if dep not in state:
                visit(dep, [*trail, node])
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [])
    # the intended direction: the run file's owner sits below summaries, plots, report and cli
    for low, high in [("results", "summaries"), ("summaries", "plots"), ("plots", "report"), ("report", "cli"),
                      ("linear", "results"), ("results", "sampling"), ("parameters", "linear")]:
        assert low in graph[high] and high not in graph[low], (low, high)


def test_modules_stay_small() -> None:
    sizes = {name: len(path.read_text(encoding="utf-8").splitlines()) for name, path in MODULES.items()}
    assert max(sizes.values()) <= 500, sizes


def test_public_api_has_the_contract_and_the_readers_but_not_the_internals() -> None:
    contract = ["n_coeffs", "expand", "evaluate", "wigner_d", "design_matrix", "spot", "AstrometricData",
                "PhotometricData", "prior_variance", "SurfaceModel", "sample", "Uniform", "LogUniform", "Normal"]
    user = ["read_astrometry", "read_photometry", "write_astrometry", "write_photometry", "observe", "summary",
            "map_posterior", "corner_plot", "write_report", "render_report", "load", "save", "darkest_point"]
    for name in contract + user:
        assert name in bm.__all__ and hasattr(bm, name), name
    for internal in ("sinusoids", "complex_sensitivity", "complex_sinusoids", "projected_design", "factorized",
                     "sensitivity"):
        assert internal not in bm.__all__ and not hasattr(bm, internal), internal
        assert callable(getattr(bm.forward, internal))
    assert sorted(bm.__all__) == sorted(set(bm.__all__))

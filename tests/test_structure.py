"""The package's shape: stages that import one way, no import cycle (lazy imports included), a
learnable API."""

from __future__ import annotations

import ast
from pathlib import Path

import bayesmap as bm

PKG = Path(bm.__file__).parent
# the stages in the order data travels; a module may import its own stage and the ones before it
STAGES = ("util", "sphere", "forward", "data", "model", "sim", "inference", "output", "campaign",
          "cli")
MODULES = {".".join(p.relative_to(PKG).with_suffix("").parts): p for p in PKG.rglob("*.py")}


def _imports(name: str, path: Path) -> set[str]:
    """bayesmap modules imported anywhere in a file, function bodies included (dotted, without
    'bayesmap.')."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if (isinstance(node, ast.ImportFrom) and node.module
                and node.module.split(".")[0] == "bayesmap"):
            base = node.module.split(".", 1)[1] if "." in node.module else ""
            for a in node.names:  # from bayesmap.x import y: the module x.y, or a name of x
                full = f"{base}.{a.name}" if base else a.name
                out.add(full if full in MODULES else (base or "__init__"))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "bayesmap":
                    out.add(a.name.split(".", 1)[1] if "." in a.name else "__init__")
    return {m if m in MODULES else f"{m}.__init__" for m in out} - {name}


def test_every_module_sits_in_a_stage() -> None:
    loose = [n for n in MODULES
             if n.split(".")[0] not in STAGES and n not in ("__init__", "__main__", "_version")]
    assert not loose, loose


def test_stages_import_one_way() -> None:
    rank = {s: i for i, s in enumerate(STAGES)}
    wrong = []
    for name, path in MODULES.items():
        own = name.split(".")[0]
        if own not in rank:
            continue
        for dep in _imports(name, path):
            st = dep.split(".")[0]
            if st in rank and rank[st] > rank[own]:
                wrong.append(f"{name} -> {dep}")
    assert not wrong, wrong


def test_no_import_cycle_even_through_lazy_imports() -> None:
    graph = {name: _imports(name, path) for name, path in MODULES.items()}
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
    # the intended direction inside the stages: the run file's owner below summaries, plots, report
    # and cli
    for low, high in [("inference.results", "output.summaries"),
                      ("output.summaries", "output.plots"),
                      ("output.plots", "output.report"), ("output.report", "cli.commands"),
                      ("model.surface", "inference.results"),
                      ("inference.results", "inference.sampling"),
                      ("model.parameters", "model.surface")]:
        assert low in graph[high] and high not in graph[low], (low, high)


def test_public_api_has_the_contract_and_the_readers_but_not_the_internals() -> None:
    contract = ["n_coeffs", "expand", "evaluate", "wigner_d", "design_matrix", "spot",
                "AstrometricData", "PhotometricData", "prior_variance", "SurfaceModel", "sample",
                "Uniform", "LogUniform", "Normal"]
    user = ["read_astrometry", "read_photometry", "write_astrometry", "write_photometry", "observe",
            "summary", "map_posterior", "corner_plot", "write_report", "render_report", "load",
            "save", "darkest_point"]
    for name in contract + user:
        assert name in bm.__all__ and hasattr(bm, name), name
    for internal in ("sinusoids", "complex_sensitivity", "complex_sinusoids", "projected_design",
                     "factorized", "sensitivity"):
        assert internal not in bm.__all__ and not hasattr(bm, internal), internal
        assert callable(getattr(bm.forward, internal))
    assert sorted(bm.__all__) == sorted(set(bm.__all__))

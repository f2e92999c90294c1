"""The harness's import structure (docs/architecture.md, "The Python package"): one direction
of imports through declared layers, no cycles, intra-package imports at module top.

The graph is read from the source with `ast` (every `from . import x` / `from .x import y`,
at any depth, so an import hidden in a function counts), not by importing the package.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "harness" / "ctfsil"

# bottom to top: a module may import modules of its own or a lower layer only
LAYERS: list[tuple[str, set[str]]] = [
    ("base", {"paths", "progress", "scenario", "lcmtypes", "codes"}),
    ("reference model", {"model", "control", "sdc_oracle", "closedloop", "sensors",
                         "navfilter"}),
    ("run machinery", {"netns", "netns_supervisor", "udplogger", "logio", "sil", "batch",
                       "flooder"}),
    ("analysis", {"design", "claims", "runstats", "transient", "diagnostics", "figures", "report",
                  "robust_condition", "navstats", "navfigures"}),
    ("pipelines", {"pipeline", "campaign_spec", "campaign_task", "campaign_remote",
                   "campaign_results", "campaign_summary", "campaign", "study", "pil", "flood",
                   "replay", "mcap_export", "spy"}),
    ("command line", {"sil_cli", "__main__"}),
]
# no intra-package import inside a function, except these (module -> reason)
INNER_ALLOWED: dict[str, str] = {}


def graph(pkg: Path) -> dict[str, dict[str, bool]]:
    """module -> {imported module: imported at module top}."""
    mods = {p.stem for p in pkg.glob("*.py")}
    g: dict[str, dict[str, bool]] = {}
    for p in sorted(pkg.glob("*.py")):
        tree = ast.parse(p.read_text(encoding="utf-8"))
        top_nodes = {id(n) for n in tree.body}
        deps: dict[str, bool] = {}
        for n in ast.walk(tree):
            if isinstance(n, ast.ImportFrom) and n.level == 1:
                names = [n.module] if n.module else [a.name for a in n.names]
                for m in (x.split(".")[0] for x in names):
                    if m in mods and m != p.stem:
                        deps[m] = deps.get(m, False) or id(n) in top_nodes
        g[p.stem] = deps
    return g


def cycles(g: dict[str, dict[str, bool]]) -> list[list[str]]:
    """Every elementary cycle found by depth-first search (one per back edge)."""
    out: list[list[str]] = []
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(g.get(m, {})):
            if state.get(d) == 1:
                out.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(g):
        if m not in state:
            visit(m)
    return out


def test_cycle_finder_on_known_graphs() -> None:
    assert cycles({"a": {"b": True}, "b": {"c": False}, "c": {"a": True}}) == [["a", "b", "c", "a"]]
    assert cycles({"a": {"b": True}, "b": {}, "c": {"a": True}}) == []


def test_no_import_cycle() -> None:
    cyc = cycles(graph(PKG))
    assert not cyc, "import cycles in ctfsil: " + "; ".join(" -> ".join(c) for c in cyc)


def test_every_module_has_a_layer() -> None:
    placed = set().union(*(m for _n, m in LAYERS))
    mods = {p.stem for p in PKG.glob("*.py")} - {"__init__"}
    assert mods <= placed, f"modules without a layer in {__file__}: {sorted(mods - placed)}"
    assert not placed - mods, f"layers name missing modules: {sorted(placed - mods)}"


@pytest.mark.parametrize("layer", range(len(LAYERS)), ids=[n for n, _m in LAYERS])
def test_imports_go_down_only(layer: int) -> None:
    rank = {m: i for i, (_n, ms) in enumerate(LAYERS) for m in ms}
    g = graph(PKG)
    bad = [f"{m} ({LAYERS[rank[m]][0]}) imports {d} ({LAYERS[rank[d]][0]})"
           for m in sorted(LAYERS[layer][1]) for d in g.get(m, {}) if rank.get(d, -1) > layer]
    assert not bad, "upward imports: " + "; ".join(bad)


def test_imports_at_module_top() -> None:
    g = graph(PKG)
    inner = [f"{m} imports {d} inside a function" for m, deps in sorted(g.items())
             for d, top in sorted(deps.items()) if not top and m not in INNER_ALLOWED]
    assert not inner, "; ".join(inner)


NOQA = re.compile(r"#\s*noqa\b(.*)$")


def test_every_noqa_names_its_codes_and_reason() -> None:
    """A "noqa" suppression names its codes and a reason (CODE[,CODE] - reason) everywhere
    the Python is linted (make lint runs ruff on harness, tests/py, bench and tests/mutate):
    a bare or unexplained suppression fails."""
    assert NOQA.search("x = 1  # noqa: E731 - a formula").group(1) == ": E731 - a formula"
    root = PKG.parents[1]
    bad = []
    for folder in ("harness", "tests/py", "bench", "tests/mutate"):
        for f in sorted((root / folder).rglob("*.py")):
            for n, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
                m = NOQA.search(line)
                if m and not re.match(r":\s*[A-Z]+\d+(,\s*[A-Z]+\d+)*\s+-\s+\S", m.group(1)):
                    bad.append(f"{f.relative_to(root)}:{n}: {line.strip()}")
    assert not bad, "noqa without codes and a reason:\n" + "\n".join(bad)

"""The layering is checked, not hoped for: import-linter's contracts (``.importlinter``)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_are_kept():
    exe = Path(sys.executable).with_name("lint-imports")
    res = subprocess.run([str(exe), "--no-cache"], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-2000:]
    assert "0 broken" in res.stdout


def test_the_contract_catches_an_upward_import(tmp_path):
    """A contract that cannot fail is no check: an engine module importing the
    experiments layer must break it (on a copy of the sources, found first on the path)."""
    import os
    import shutil

    src = tmp_path / "src"
    shutil.copytree(ROOT / "src" / "plugdem", src / "plugdem",
                    ignore=shutil.ignore_patterns("__pycache__", "data"))
    (src / "plugdem" / "engine" / "_layer_probe.py").write_text(
        "import plugdem.experiments.base  # noqa: F401\n")
    shutil.copy(ROOT / ".importlinter", tmp_path / ".importlinter")
    exe = Path(sys.executable).with_name("lint-imports")
    env = dict(os.environ, PYTHONPATH=str(src))
    res = subprocess.run([str(exe), "--no-cache"], cwd=tmp_path, capture_output=True,
                         text=True, env=env)
    assert res.returncode != 0
    assert "plugdem.engine._layer_probe -> plugdem.experiments.base" in res.stdout


# ---- import cycles ----------------------------------------------------------------------
# None is allowed. (The last, engine.simulation <-> io.checkpoint, went when the
# checkpoint became file I/O of Simulation.state() / from_state(): only Simulation's
# save/load import it, and it imports nothing of plugdem.)


def import_cycles(graph) -> list[list[str]]:
    """The strongly connected components of more than one module of a grimp graph
    (Tarjan), each sorted: every module of one reaches every other through imports."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.find_modules_directly_imported_by(v)):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for m in sorted(graph.modules):
        if m not in index:
            visit(m)
    return found


def _edges(graph, cycle: list[str]) -> list[str]:
    """The imports inside one cycle, with the line that makes each (for the message)."""
    out = []
    for a in cycle:
        for b in sorted(graph.find_modules_directly_imported_by(a) & set(cycle)):
            d = graph.get_import_details(importer=a, imported=b)
            where = f" (line {d[0]['line_number']}: {d[0]['line_contents']})" if d else ""
            out.append(f"{a} -> {b}{where}")
    return out


def test_no_import_cycles_between_plugdem_modules():
    """No two modules of plugdem import each other, directly or round a longer loop,
    imports inside functions included (grimp reports them). Imports under
    ``if TYPE_CHECKING:`` are left out: they never run, they only name types for
    annotations (a stage type's module names the plan's CalibrationBlock that way)."""
    import grimp

    graph = grimp.build_graph("plugdem", exclude_type_checking_imports=True, cache_dir=None)
    bad = import_cycles(graph)
    assert not bad, "import cycles:\n" + "\n\n".join("\n".join(_edges(graph, c)) for c in bad)


def test_the_cycle_check_finds_a_cycle():
    """The check can fail: a three-module loop and a pair are found, a chain is not."""
    import grimp

    graph = grimp.ImportGraph()
    for a, b in [("p.a", "p.b"), ("p.b", "p.c"), ("p.c", "p.a"), ("p.d", "p.e"),
                 ("p.e", "p.d"), ("p.f", "p.a")]:
        graph.add_import(importer=a, imported=b)
    assert sorted(import_cycles(graph)) == [["p.a", "p.b", "p.c"], ["p.d", "p.e"]]


def test_every_stage_type_has_a_report_section():
    """The calibration's stage registry and the report's sections are keyed by the same
    names; each stage type's schema carries its own ``type`` tag."""
    from plugdem.calibration.stages import STAGE_TYPES
    from plugdem.report.sections import SECTIONS

    assert list(STAGE_TYPES) == ["screening", "ascent", "secant", "rsm", "optimise", "verify",
                                 "joint", "check", "bayes"]
    assert set(SECTIONS) == set(STAGE_TYPES)
    for name, entry in STAGE_TYPES.items():
        assert entry.schema.model_fields["type"].annotation.__args__ == (name,)

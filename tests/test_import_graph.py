"""The package's imports run one way (tools/import_graph.py, which prints the graph): no cycle, no
import up or across the layers of its rank table, no private name imported across subpackages,
and no import inside a function without its reason."""

import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _checker():
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import import_graph as ig
    finally:
        sys.path.pop(0)
    return ig


def test_the_package_passes_the_checker():
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "import_graph.py"), "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "0 cycles, 0 layer violations, 0 private imports" in r.stdout
    assert "0 without a reason" in r.stdout


def test_every_package_has_a_rank():
    ig = _checker()
    layers = {ig.layer(ig.module_name(p)) for p in (ROOT / "jaxtiming").rglob("*.py")}
    assert layers <= set(ig.RANKS), layers - set(ig.RANKS)


def test_the_checker_finds_a_cycle_a_private_import_and_an_upward_import(tmp_path, monkeypatch):
    """The checker itself fails on a planted cycle, a planted private import, a planted upward
    import (io importing fit), a sideways one (simulate importing release) and an import inside
    a function without a reason."""
    ig = _checker()
    pkg = tmp_path / "jaxtiming"
    for sub in ("a", "io", "fit", "simulate", "release"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "a" / "x.py").write_text("from jaxtiming.b import y\n")
    (pkg / "b.py").write_text("def f():\n    from jaxtiming.a.x import _hidden  # lazy: planted\n")
    (pkg / "y.py").write_text("")
    (pkg / "io" / "par.py").write_text("from jaxtiming.fit.wls import wls_fit\n")
    (pkg / "fit" / "wls.py").write_text("def wls_fit():\n    import numpy\n")
    (pkg / "simulate" / "fake.py").write_text("from jaxtiming.release import load_array\n")
    monkeypatch.setattr(ig, "ROOT", tmp_path)
    modules = {ig.module_name(p): p for p in sorted(pkg.rglob("*.py"))}
    edges, private = ig.collect(modules)
    assert ig.find_cycles(edges) == [["jaxtiming.a.x", "jaxtiming.b"]]
    assert len(private) == 1 and "_hidden" in private[0]
    up = ig.upward(edges)
    assert any("jaxtiming.io.par -> jaxtiming.fit.wls: upward" in u for u in up), up
    assert any("jaxtiming.simulate.fake -> jaxtiming.release: sideways" in u for u in up), up
    assert any("layer jaxtiming.a, jaxtiming.b has no rank" in u for u in up), up
    internal, external, unjustified = ig.lazy_imports(modules)
    assert (internal, external) == (1, 1)
    assert len(unjustified) == 1 and "import numpy" in unjustified[0]

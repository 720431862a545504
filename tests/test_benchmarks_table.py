"""benchmarks/README.md's table is the one generated from benchmarks/results/*.json."""

import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_benchmark_table_is_generated_from_the_results():
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "make_table.py"), "--check"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr

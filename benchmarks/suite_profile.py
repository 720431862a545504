"""Where the test suite's time goes: wall and XLA compile time of every test.

A pytest plugin and its report.  Run the suite with the plugin (on a cold XLA cache, as CI does):

    rm -rf .pytest_cache/xla
    PYTHONPATH=benchmarks JAXTIMING_SUITE_PROFILE=/tmp/profile python -m pytest -n 2 -p suite_profile

Each pytest process (every xdist worker) writes ``$JAXTIMING_SUITE_PROFILE/<worker>.json``: per
test id, its wall time (setup + call + teardown) and the durations JAX reports through
``jax.monitoring`` while it runs — ``/jax/core/compile/backend_compile_duration`` (XLA),
``jaxpr_trace_duration`` and ``jaxpr_to_mlir_module_duration`` (tracing and lowering) and the
persistent cache's time saved.  Compiles in processes that a test starts (a sweep's worker pool,
a CLI subprocess) are not seen.  Then

    python benchmarks/suite_profile.py /tmp/profile [--top 40]

prints the totals, the test files and the tests by wall time with their compile share, and writes
``/tmp/profile/summary.json``.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import pathlib
import time

import pytest

COMPILE = "/jax/core/compile/backend_compile_duration"
TRACE = "/jax/core/compile/jaxpr_trace_duration"
LOWER = "/jax/core/compile/jaxpr_to_mlir_module_duration"

_current = ["<collection>"]
_times: dict = collections.defaultdict(collections.Counter)


def _listener(event, duration, **_):
    _times[_current[0]][event] += duration


def pytest_configure(config):
    import jax.monitoring

    if not os.environ.get("JAXTIMING_SUITE_PROFILE"):
        raise pytest.UsageError("suite_profile: set JAXTIMING_SUITE_PROFILE to the directory for the profile")
    jax.monitoring.register_event_duration_secs_listener(_listener)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    _current[0] = item.nodeid
    t0 = time.perf_counter()
    yield
    _times[item.nodeid]["wall"] += time.perf_counter() - t0
    _current[0] = "<between tests>"


def pytest_sessionfinish(session):
    out = pathlib.Path(os.environ["JAXTIMING_SUITE_PROFILE"])
    out.mkdir(parents=True, exist_ok=True)
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    (out / f"{worker}.json").write_text(json.dumps({k: dict(v) for k, v in _times.items()}))


def report(directory, top):
    tests = {}
    for f in sorted(pathlib.Path(directory).glob("*.json")):
        if f.name != "summary.json":
            tests.update({k: collections.Counter(v) for k, v in json.loads(f.read_text()).items()})
    runs = {k: v for k, v in tests.items() if "wall" in v}
    total = collections.Counter()
    for v in tests.values():
        total.update(v)
    files = collections.defaultdict(collections.Counter)
    for k, v in runs.items():
        files[k.split("::")[0]].update(v)
    print(f"{len(runs)} tests: {total['wall']:.0f} s of test time, {total[COMPILE]:.0f} s of it XLA compile, "
          f"{total[TRACE] + total[LOWER]:.0f} s tracing and lowering "
          f"(outside tests: {sum(v[COMPILE] for k, v in tests.items() if 'wall' not in v):.0f} s compile)")
    for title, rows in (("test files", files), ("tests", runs)):
        print(f"\n{'wall [s]':>9} {'compile [s]':>11}  {title} (top {top} by wall)")
        for k, v in sorted(rows.items(), key=lambda kv: -kv[1]["wall"])[:top]:
            print(f"{v['wall']:>9.1f} {v[COMPILE]:>11.1f}  {k}")
    summary = {"tests": len(runs), "test_time_s": total["wall"], "compile_s": total[COMPILE],
               "trace_and_lower_s": total[TRACE] + total[LOWER],
               "files": {k: {"wall_s": v["wall"], "compile_s": v[COMPILE]} for k, v in files.items()},
               "slowest": {k: {"wall_s": v["wall"], "compile_s": v[COMPILE]}
                           for k, v in sorted(runs.items(), key=lambda kv: -kv[1]["wall"])[:top]}}
    path = pathlib.Path(directory) / "summary.json"
    path.write_text(json.dumps(summary, indent=1) + "\n")
    print(f"\nwrote {path}")


def main():
    ap = argparse.ArgumentParser(description="report of a suite run with the suite_profile plugin")
    ap.add_argument("directory")
    ap.add_argument("--top", type=int, default=40)
    a = ap.parse_args()
    report(a.directory, a.top)


if __name__ == "__main__":
    main()

"""``jaxtiming paper``: reproduce Ellis, McLaughlin & Verbiest (2012) — its tables, figures and
claims, with a summary — on the built-in pulsars or on real data (``--data``)."""

from __future__ import annotations

import os

import jaxtiming.paper as paper  # run_paper is resolved at call time: the package loads its report stack lazily
from jaxtiming.cli.common import add_clock, count, seed
from jaxtiming.paper.config import JUMP_STRUCTURES

__all__ = ["add_parser", "run", "QUICK_XLA_FLAG"]

#: XLA flag of ``paper --quick``, a compile-bound run (~170 small programs, each run a few times):
#: LLVM at -O0 shortens its cold run (``benchmarks/bench_paper.py`` measures by how much); results
#: agree with -O2 to rounding (``tests/test_paper.py``).
QUICK_XLA_FLAG = "--xla_backend_optimization_level=0"


def add_parser(sub):
    p = sub.add_parser("paper", help="reproduce Ellis, McLaughlin & Verbiest (2012): tables, figures, claims, summary")
    p.add_argument("-o", "--output", default="paper", help="report directory (default ./paper)")
    p.add_argument("--quick", action="store_true", help="a reduced grid (for tests; numbers indicative only)")
    p.add_argument("--data", help="run on the real par/tim files under DIR (the shared-data layout) "
                                  "instead of the built-in pulsars")
    p.add_argument("--switch-data", help="real data (same layout) for the 'sampling' switch of a built-in run "
                                         "(default $JAXTIMING_DATA; none: that switch is not tried)")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--workers", type=count, help="processes for the large sweeps (default: the CPU cores)")
    p.add_argument("--common-random", action="store_true",
                   help="the same random numbers at every amplitude of a sweep: each sweep's sources are "
                        "accumulated once, not once per amplitude (default: independent, as the paper)")
    p.add_argument("--jumps", default="infer", choices=("infer", *JUMP_STRUCTURES),
                   help="JUMP structure of the fit (the paper's is unpublished; default: inferred from "
                        "its tables' binary and DM rows)")
    add_clock(p)
    p.set_defaults(func=run)
    return p


def process_environment(a) -> dict:
    """Environment variables of ``paper --quick``: :data:`QUICK_XLA_FLAG` (XLA reads ``XLA_FLAGS``
    when its backend starts, so it takes effect in a fresh process — the command line's — and in
    the pulsar parts it spawns)."""
    old = os.environ.get("XLA_FLAGS", "")
    if not a.quick or "xla_backend_optimization_level" in old:
        return {}
    return {"XLA_FLAGS": f"{old} {QUICK_XLA_FLAG}".strip()}


def run(a):
    switch = a.switch_data or os.environ.get("JAXTIMING_DATA") or None
    paper.run_paper(a.output, quick=a.quick, data=a.data, clock_dir=a.clock_dir,
                    switch_data=switch if not a.data else None, seed=a.seed, workers=a.workers, jumps=a.jumps,
                    common_random=a.common_random,
                    log=lambda m: print(m, flush=True))

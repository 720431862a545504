"""Regenerate the table in ``benchmarks/README.md`` from ``benchmarks/results/*.json``.

    python benchmarks/make_table.py          # rewrite the table between the README's markers
    python benchmarks/make_table.py --check  # exit 1 if the README's table is out of date

Each results file gets one row: the benchmark, its date (the file's ``date``, else "—"), the
machine (CPU count and platform as recorded), the sizes, and the headline medians.  A file whose
layout is not known here still gets a row (its ``benchmark`` name and any top-level medians), so
a new benchmark never disappears from the table.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import sys

HERE = pathlib.Path(__file__).resolve().parent
README = HERE / "README.md"
BEGIN, END = "<!-- table: benchmarks/make_table.py -->", "<!-- end of table -->"


def _machine(d) -> str:
    m = d.get("machine", {})
    cpus = m.get("cpu_count", m.get("cpus"))
    plat = str(m.get("platform", "")).split("-with-")[0]
    dev = m.get("devices") or m.get("jax_devices")
    out = f"{cpus} CPUs" if cpus else "?"
    if plat:
        out += f", {plat}"
    if dev:
        out += f", {'/'.join(dev)}"
    return out


def _s(x) -> str:
    return "—" if x is None else (f"{x:.3g} s" if x < 100 else f"{x:.0f} s")


def _row_array(d):
    z = d["sizes"]
    sizes = (f"{z['pulsars']} pulsars, {z['toas_total']} TOAs, {z['amplitudes']} × {z['realisations']} × "
             f"{z['sources']} sources, {z.get('path', 'direct' if z.get('small') else 'fast')} path")
    runs = "; ".join(f"{r['executor']} {_s(r['wall_s'])} (compile {_s(r['compile_s'])})" for r in d["runs"])
    return sizes, runs + f"; executors agree to {d['max_relative_difference']:.1e}"


def _row_paper(d):
    med = d["median_wall_s"]
    return (f"`paper --quick`{' with --switch-data' if d.get('switch_data') else ''}",
            f"cold {_s(med['cold'])}, warm {_s(med['warm'])} (medians of {len(d['runs']['cold'])})")


def _row_pint(d):
    parts = []
    for name, p in d["pulsars"].items():
        parts.append(f"{name} ({p['ntoa']} TOAs, {p['nfit_jaxtiming']} fitted): PINT/jaxtiming "
                     f"{d['ratio_pint_over_jaxtiming'][name]:.3g}×")
    return "one inject + WLS refit realisation", "; ".join(parts)


def _row_planewave(d):
    z = d["sizes"]
    best = max((r for r in d["results"] if "g_evals_per_s" in r), key=lambda r: r["g_evals_per_s"])
    return (f"{z['n_toa']} TOAs × {z['n_src']} sources × {z['realisations']} realisations",
            f"best {best['g_evals_per_s']:.3g} G source-TOA evaluations/s ({best['method']}, {best['band']}); "
            f"{len(d['results'])} configurations")


def _row_predict(d):
    z = d.get("sizes", {})
    size = ", ".join(f"{k} {v}" for k, v in z.items()) if isinstance(z, dict) else str(z)
    return (f"{d['amplitudes']} amplitudes; {size}",
            f"median {_s(d['median_s'])}, cached {_s(d['cached_median_s'])}, first call {_s(d['first_call_s'])}")


def _row_sweep(d):
    per = []
    for name, p in d["pulsars"].items():
        walls = [r["wall_s"] for r in p["runs"]]
        per.append(f"{name} {_s(statistics.median(walls))}")
    return (f"{d['grid']} × {d['realisations']} × {d['sources']} sources; cache: {d['cache']}",
            f"both pulsars {_s(d['both_median_wall_s'])} (median); " + ", ".join(per))


def _row_generic(d):
    meds = {k: v for k, v in d.items() if isinstance(v, (int, float)) and ("median" in k or k.endswith("_s"))}
    sizes = d.get("sizes")
    sizes = ", ".join(f"{k} {v}" for k, v in sizes.items()) if isinstance(sizes, dict) else (sizes or "—")
    return str(sizes), ", ".join(f"{k} {_s(v)}" for k, v in meds.items()) or "see the file"


def _row_release(d):
    z = d["summary"]
    cold = z.get("jaxtiming_cold_median_s", z.get("jaxtiming_cold_s"))
    pint = z.get("pint_median_s", z.get("pint_s"))
    n = z.get("repeat", 1)
    split = z.get("split_cold_median")
    comp = (f"compile {_s(split['compile_s'])} in a worker thread (the fits waited {_s(split['wait_compile_s'])})"
            if split and "wait_compile_s" in split else f"compile {_s(split['compile_s'])}" if split else "")
    how = (f" (medians of {n}; cold: {split['programs_compiled']} XLA programs, {comp}, "
           f"parse {_s(split['parse_s'])}, clock+barycentre {_s(split['clock_barycentre_s'])}, "
           f"fit {_s(split['fit_s'])})") if split else ""
    cpu = (f"; CPU time: cold {_s(z['jaxtiming_cold_cpu_median_s'])}, warm {_s(z['jaxtiming_warm_cpu_median_s'])}, "
           f"PINT {_s(z['pint_cpu_median_s'])} (×{z['speedup_cold_cpu']:.2g}, ×{z['speedup_warm_cpu']:.2g})"
           if "pint_cpu_median_s" in z else "")
    return (f"{z['pulsars']} pulsars, {z['ntoa']} TOAs: load, barycentre, one WLS fit each",
            f"jaxtiming cold {_s(cold)}, warm {_s(z['jaxtiming_warm_median_s'])}; PINT "
            f"{_s(pint)} (×{z['speedup_cold']:.2g} cold, ×{z['speedup_warm']:.2g} warm){cpu}{how}")


def _row_gls_sweep(d):
    med, rat = d["median_wall_s"], d["ratio_to_wls"]
    return (f"J0437-4715, {d['grid']} × {d['realisations']} × {d['sources']} sources; WLS vs GLS (red + DM noise) "
            f"in one run",
            f"WLS {_s(med['wls'])}, GLS noise at the TOAs {_s(med['gls_toas'])} "
            f"(×{rat['gls_toas']['median_wall']:.2f}), GLS noise in parameter space {_s(med['gls_parameter'])} "
            f"(×{rat['gls_parameter']['median_wall']:.2f}); medians of {len(d['runs']['wls'])}")


def _row_gls_sweep_predict(d):
    per = "; ".join(f"{k} {p['comparisons']} parameters, max /z/ {p['max_abs_z']:.2f}, sweep {_s(p['sweep_s'])}"
                    for k, p in d["pulsars"].items())
    first = next(iter(d["pulsars"].values()))
    return (f"GLS sweep MC ({first['realisations']} realisations) vs predict --fitter gls, A = {d['amplitude']:g}",
            per)


def _row_impact(d):
    z, peer = d["summary"], d.get("peer")
    parts = [f"{k.replace('_', ' ')} {_s(v['wall_median_s'])} (prediction {_s(v['predict_median_s'])})"
             for k, v in z.items()]
    if peer:
        parts.append(f"prediction {_s(peer['report_prediction_s'])} against {_s(peer['direct_prediction_s'])} "
                     f"with all 1600 sinusoids and jitted factors (×{peer['direct_prediction_s'] / peer['report_prediction_s']:.2g}), "
                     f"error ratios equal to {peer['max_relative_ratio_difference']:.1e}"
                     + (f" (GLS + GWB, where both are 1 to round-off: report {peer['gls_gwb_max_abs_ratio_minus_1']['report']:.1e}, "
                        f"direct {peer['gls_gwb_max_abs_ratio_minus_1']['direct']:.1e})"
                        if "gls_gwb_max_abs_ratio_minus_1" in peer else ""))
    n = len(d["runs"][next(iter(d["runs"]))])
    z2 = d["sizes"]
    return (f"`jaxtiming impact` on {z2['release']} ({z2.get('pulsars_full', '?')} pulsars) and `--quick` "
            f"({z2.get('pulsars_quick', '?')})",
            "; ".join(parts) + f" (medians of {n})")


def _row_commands(d):
    code, parts = d["code"], []
    for c, z in d["summary"].items():
        m, r = z["median_wall_s"], z["ratio_baseline_over_this"]
        kinds = [k for k in ("cold", "warm") if k in r]         # a run may be cold only
        args = z.get("args")
        if isinstance(args, dict) and "--common-random" in args.get("this", ()):
            c += (" (--common-random in both)" if "--common-random" in args.get("baseline", ())
                  else " (this tree with --common-random, the baseline without: it has no such option)")
        parts.append(f"{c}: {code['baseline']} " + ", ".join(f"{k} {_s(m['baseline'][k])}" for k in kinds)
                     + "; this " + ", ".join(f"{k} {_s(m['this'][k])}" for k in kinds)
                     + " (" + ", ".join(f"×{r[k]:.2f} {k}" for k in kinds) + ")")
    return (f"CLI commands, this tree ({code['this']}) against {code['baseline']} in one run",
            "; ".join(parts) + f" (medians of {d['repeat']})")


def _row_grid_floor(d):
    def f32(r):
        if "sinusoids_and_chebyshev_float32_s" not in r:
            return ""
        return (f"; accumulation in float32 ×{r['sinusoids_and_chebyshev_s'] / r['sinusoids_and_chebyshev_float32_s']:.2f}"
                f" faster, error {r['float32_max_error_of_largest']:.1e} of the largest coefficient")

    parts = [f"{n}: task {_s(r['task_s'])} (host {_s(r['host_inputs_s'])}, device {_s(r['device_task_s'])}), "
             f"floor {_s(r['floor_s']['total'])}, ×{r['task_over_floor']:.1f}{f32(r)}" for n, r in d["pulsars"].items()]
    return ("one grid task: 1000 realisations × 1000 sources", "; ".join(parts) + f" (medians of {d['repeat']})")


def _row_chebyshev(d):
    parts = [f"K {r['sources']}, {r['n_cheb']} terms: unrolled {_s(r['unrolled']['compile_s'])} + "
             f"{r['unrolled']['run_s'] * 1e3:.0f} ms, scan {_s(r['scan']['compile_s'])} + {r['scan']['run_s'] * 1e3:.0f} ms"
             + (f" (differ by {r['max_difference_eps_sum_abs']:.2g} ε Σ abs(a))" if r["max_difference_eps_sum_abs"] else "")
             for r in d["rows"]]
    return (f"Chebyshev accumulation, {d['realisations_per_call']} realisations per call; compile + run; "
            f"scan below {d['scan_below_sources']} sources", "; ".join(parts) + f" (medians of {d['repeat']})")


def _row_identity(d):
    parts = []
    for check, r in d["results"].items():
        for name, x in (r.items() if check.startswith("grid") else [(check, r)]):
            v = x.get("max_scaled", x["max_rel"])[0]
            parts.append(f"{check + ' ' if check.startswith('grid') else ''}{name}: {x['compared']} numbers, "
                         f"largest difference {v:.2g}"
                         + (" of the rms" if "max_scaled" in x else " relative"))
    return (f"this tree ({d['this']}) against {d['baseline']}", "; ".join(parts))


ROWS = {"commands.json": _row_commands, "commands_grid.json": _row_commands, "commands_paper.json": _row_commands,
        "commands_crn.json": _row_commands, "commands_paper_crn.json": _row_commands,
        "commands_impact_crn.json": _row_commands,
        "grid_floor.json": _row_grid_floor, "chebyshev.json": _row_chebyshev,
        "identity.json": _row_identity, "gls_sweep.json": _row_gls_sweep, "impact.json": _row_impact, "gls_sweep_predict.json": _row_gls_sweep_predict,
        "bench_release.json": _row_release, "bench_release_ng12nb.json": _row_release, "array.json": _row_array, "array_direct.json": _row_array, "paper_quick.json": _row_paper,
        "pint_comparison.json": _row_pint, "planewave.json": _row_planewave, "predict.json": _row_predict,
        "sweep.json": _row_sweep, "sweep_cold.json": _row_sweep}


def table() -> str:
    lines = ["| results file | benchmark | date | machine | sizes | medians |", "| --- | --- | --- | --- | --- | --- |"]
    for f in sorted((HERE / "results").glob("*.json")):
        d = json.loads(f.read_text())
        try:
            sizes, med = ROWS.get(f.name, _row_generic)(d)
        except (KeyError, TypeError, ValueError):
            sizes, med = _row_generic(d)
        name = d.get("benchmark", f.stem)
        cells = [f"`results/{f.name}`", str(name), str(d.get("date", "—"))[:10], _machine(d), sizes, med]
        lines.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true")
    a = ap.parse_args(argv)
    text = README.read_text()
    if BEGIN not in text or END not in text:
        print(f"{README}: markers {BEGIN!r} / {END!r} not found", file=sys.stderr)
        return 1
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    new = f"{head}{BEGIN}\n{table()}\n{END}{tail}"
    if a.check:
        if new != text:
            print("benchmarks/README.md is out of date: run python benchmarks/make_table.py", file=sys.stderr)
            return 1
        return 0
    README.write_text(new)
    print(table())
    return 0


if __name__ == "__main__":
    sys.exit(main())

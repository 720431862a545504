"""``jaxtiming fake``: TOAs consistent with a par file (zero residual), on a uniform or session
schedule or on the schedule of an existing tim file, with white noise at their uncertainties
(unless ``--no-noise``), written as a tim file."""

from __future__ import annotations

import numpy as np

from jaxtiming.cli.common import add_clock, count, finite, output_file, positive, seed
from jaxtiming.errors import JaxtimingError
from jaxtiming.io.par import read_par
from jaxtiming.io.tim import read_tim, write_tim
from jaxtiming.simulate.builtin import read_builtin_par
from jaxtiming.simulate.fake import fake_toas, make_timfile
from jaxtiming.simulate.schedule import session_schedule, uniform_schedule

__all__ = ["add_parser", "run"]


def add_parser(sub):
    p = sub.add_parser("fake", help="fake TOAs consistent with a par file")
    p.add_argument("--par", help="par file (or --pulsar)")
    p.add_argument("--pulsar", help="the par file of a built-in pulsar: J0437-4715 or J1713+0747")
    p.add_argument("--mjd", nargs=2, type=finite, metavar=("START", "END"))
    p.add_argument("--ntoa", type=count)
    p.add_argument("--error-us", type=positive, help="TOA uncertainty [µs]")
    p.add_argument("--freq-mhz", type=positive, nargs="+",
                   help="observing frequencies, cycled over the TOAs (default 1400)")
    p.add_argument("--site", default="pks")
    p.add_argument("--schedule", choices=["uniform", "sessions"], default="uniform",
                   help="evenly spaced (default) or observing sessions with gaps")
    p.add_argument("--like", help="copy the schedule, frequencies, sites and flags of this tim file")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--no-noise", action="store_true", help="noise-free TOAs")
    p.add_argument("-o", "--output", required=True)
    add_clock(p)
    p.set_defaults(func=run)
    return p


def _par(a):
    if (a.par is None) == (a.pulsar is None):
        raise JaxtimingError("give --par FILE or --pulsar NAME (one of them)")
    return read_par(a.par) if a.par is not None else read_builtin_par(a.pulsar)


def _schedule(a):
    """The TOAs to move onto the model: --like's tim file (its errors or --error-us), or a schedule."""
    if a.like:
        like = read_tim(a.like)
        return like if a.error_us is None else make_timfile(
            like.mjd_int, like.mjd_frac, freq_mhz=like.freq_mhz, error_us=a.error_us,
            site=like.site[0], flags=like.flags, names=like.names)
    if a.mjd is None or a.ntoa is None or a.error_us is None:
        raise JaxtimingError("--mjd START END, --ntoa N and --error-us S are required without --like")
    if a.schedule == "uniform":
        mi, mf = uniform_schedule(a.mjd[0], a.mjd[1], a.ntoa)
    else:
        mi, mf = session_schedule(a.mjd[0], a.mjd[1], a.ntoa, rng=np.random.default_rng(a.seed))
    freq = np.resize(np.asarray(a.freq_mhz or [1400.0], dtype=np.float64), a.ntoa)
    return make_timfile(mi, mf, freq_mhz=freq, error_us=a.error_us, site=a.site)


def run(a):
    output_file(a.output, ".tim")
    par = _par(a)
    out, worst = fake_toas(par, _schedule(a), noise=not a.no_noise, seed=a.seed, clock_dir=a.clock_dir,
                           ephem=a.ephem)
    write_tim(out, a.output)
    print(f"wrote {len(out.mjd_int)} TOAs to {a.output} (noise-free residuals ≤ {worst:.1e} s"
          f"{'' if a.no_noise else f', white noise added, seed {a.seed}'})")

"""Malformed command lines: every subcommand with bad option values exits with status 2 and one
error line on stderr (``jaxtiming CMD: error: ...``; warnings may precede it), no traceback, before
any work; internal errors (bugs) still raise with their traceback."""

import pytest

from jaxtiming.cli import main

#: par text B and a two-TOA tim file T of issue 20's reproducers
PAR_B = "PSRJ J0000+0000\nRAJ 10:00:00.0 1\nDECJ 10:00:00.0 1\nF0 100.0 1\nPEPOCH 55000\nDM 10.0\n"
TIM_T = "FORMAT 1\nt1 1400.0 55000.0 1.5 pks\nt2 1400.0 55001.0 1.5 pks\n"


@pytest.fixture
def files(tmp_path):
    par, tim = tmp_path / "b.par", tmp_path / "t.tim"
    par.write_text(PAR_B)
    tim.write_text(TIM_T)
    return str(par), str(tim), tmp_path


# (arguments with {par} {tim} {out} {dir} placeholders, a fragment the message must contain)
CASES = [
    ("sweep --pulsar J1713+0747 --realisations 0 -o {out}/x.nc", "--realisations"),
    ("sweep --pulsar J1713+0747 --realisations -3 -o {out}/x.nc", "--realisations"),
    ("sweep --pulsar J1713+0747 --sources 0 -o {out}/x.nc", "--sources"),
    ("sweep --pulsar J1713+0747 --chunk 0 -o {out}/x.nc", "--chunk"),
    ("sweep --pulsar J1713+0747 --workers 0 -o {out}/x.nc", "--workers"),
    ("sweep --pulsar J1713+0747 --workers -1 -o {out}/x.nc", "--workers"),
    ("sweep --pulsar J1713+0747 --seed -1 -o {out}/x.nc", "--seed"),
    ("sweep --pulsar J1713+0747 --amplitudes inf -o {out}/x.nc", "amplitudes"),
    ("sweep --pulsar J1713+0747 --amplitudes 1e-15:1e-13:0 -o {out}/x.nc", "amplitude grid"),
    ("sweep --pulsar J1713+0747 --amplitudes a:b:c -o {out}/x.nc", "amplitude grid"),
    ("sweep --pulsar J1713+0747 --band a:b -o {out}/x.nc", "--band"),
    ("sweep --pulsar J1713+0747 --band 1e-7:1e-9 -o {out}/x.nc", "--band"),
    ("sweep --pulsar J1713+0747 --spectrum powerlaw:nan -o {out}/x.nc", "finite"),
    ("sweep --pulsar J1713+0747 --distance-kpc -1 -o {out}/x.nc", "--distance-kpc"),
    ("sweep --pulsar J1713+0747 --distance-kpc 0 -o {out}/x.nc", "--distance-kpc"),
    ("sweep --pulsar J1713+0747 -o {dir}", "is a directory"),
    ("sweep --pulsar J1713+0747 -o {out}/missing/x.nc", "does not exist"),
    ("sweep --pulsar J1713+0747 --par {par} --tim {tim} -o {out}/x.nc", "not both"),
    ("sweep -o {out}/x.nc", "--pulsar"),
    ("sweep --pulsar B0000+00 -o {out}/x.nc", "no built-in pulsar"),
    ("predict --pulsar J1713+0747 --band 1e-7:1e-9", "--band"),
    ("inject --par {par} --tim {tim} --amplitude 1e-14 -o {out}/x.txt", ".tim or .npz"),
    ("inject --par {par} --tim {tim} --amplitude 0 -o {out}/x.npz", "--amplitude"),
    ("inject --par {par} --tim {tim} --amplitude nan -o {out}/x.npz", "--amplitude"),
    ("inject --par {par} --tim {tim} --amplitude 1e-14 --sources 0 --no-pulsar-term -o {out}/x.npz", "--sources"),
    ("fake --par {par} --mjd 55000 55100 --error-us 1 -o {out}/f.tim", "--ntoa"),
    ("fake --par {par} --mjd 55000 55100 --ntoa 0 --error-us 1 -o {out}/f.tim", "--ntoa"),
    ("fake --par {par} --mjd 55000 55100 --ntoa 5 --error-us -1 -o {out}/f.tim", "--error-us"),
    ("fake --par {par} --mjd 55000 55100 --ntoa 5 --error-us 1 -o {out}/f.txt", ".tim"),
    ("design --par {par} --tim {tim} --fit F0,F0 -o {out}/d.npz", "more than once"),
    ("design --par {par} --tim {tim} --fit PB -o {out}/d.npz", "no BINARY"),
    ("design --par {par} --tim {tim} -o {out}/d", ".npz"),
    ("fit --par {par} --tim {out}/missing.tim", "missing.tim"),
    ("fit --par {par} --tim {tim} --iterations 0", "--iterations"),
    ("fit --par {par} --tim {tim} --fitter xyz", "--fitter"),
    ("fit --par {par} --tim {tim} --noise {out}/n.txt", "--fitter gls"),
    ("residuals --par {par} --tim {tim} --iterations -3", "--iterations"),
    ("residuals --par {par} --tim {tim} --downhill", "--downhill needs --fit"),
    ("fit --par {par} --tim {tim} --fitter gls --downhill", "--downhill applies to --fitter wls"),
    ("nosuchcommand", "invalid choice"),
]


@pytest.mark.parametrize("args, fragment", CASES, ids=[c[0].split(" -o")[0][:60] for c in CASES])
def test_malformed_command_line_is_one_line_exit_2(args, fragment, files, capsys):
    par, tim, tmp = files
    argv = args.format(par=par, tim=tim, out=tmp, dir=tmp).split()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("warning: ")]
    assert len(lines) == 1, err                       # warnings aside, one line
    assert lines[0].startswith("jaxtiming") and "error:" in lines[0], err
    assert fragment in lines[0], err


def test_internal_errors_keep_their_traceback(monkeypatch):
    """A bug (here a KeyError raised inside a command) is not dressed up as a user error."""
    from jaxtiming.cli import predict as cli_predict

    def boom(a):
        raise KeyError("internal")

    monkeypatch.setattr(cli_predict, "run", boom)
    with pytest.raises(KeyError):
        main(["predict", "--pulsar", "J1713+0747"])

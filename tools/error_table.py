"""Print, as Markdown, the one-line message of every malformed-command-line case of
``tests/cli/test_cli_errors.py`` (each run through ``jaxtiming.cli.main``, its stderr captured) and of
every semantic-validation case of ``tests/model/test_validation.py`` (the message its test asserts).

Run from the repository root::

    PYTHONPATH=. python tools/error_table.py > /tmp/errors.md
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import pathlib
import sys
import tempfile
import warnings

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _module(rel):
    """The test module ``tests/<rel>.py`` (e.g. ``cli/test_cli_errors``), loaded as a plain module."""
    name = rel.rsplit("/", 1)[-1]
    spec = importlib.util.spec_from_file_location(name, ROOT / "tests" / f"{rel}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(ROOT / "tests"))
    spec.loader.exec_module(mod)
    return mod


def cli_rows():
    from jaxtiming.cli import main

    t = _module("cli/test_cli_errors")
    with tempfile.TemporaryDirectory() as d:
        d = pathlib.Path(d)
        (d / "b.par").write_text(t.PAR_B)
        (d / "t.tim").write_text(t.TIM_T)
        for args, _ in t.CASES:
            argv = args.format(par=d / "b.par", tim=d / "t.tim", out=d, dir=d).split()
            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()), \
                    warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rc = main(argv)
            line = [ln for ln in err.getvalue().splitlines() if ln.strip() and not ln.startswith("warning: ")]
            yield args.replace(str(d), "DIR"), rc, (line[-1] if line else "").replace(str(d), "DIR")


def validation_rows():
    t = _module("model/test_validation")
    for test in (t.test_parameter_checks, t.test_noise_term_checks):
        mark = next(m for m in test.pytestmark if m.name == "parametrize")
        for case in mark.args[1]:
            *inputs, msg = case
            yield test.__name__, inputs[-1], msg


if __name__ == "__main__":
    print("| command line | exit | message |\n|---|---|---|")
    for args, rc, msg in cli_rows():
        print(f"| `{args}` | {rc} | {msg.replace('|', '/')} |")
    print("\n| check | input | message (asserted) |\n|---|---|---|")
    for name, inp, msg in validation_rows():
        print(f"| {name} | `{inp}` | {msg} |")

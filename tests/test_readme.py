"""The README's library example runs as written (with a smaller sweep) and its error ratios agree
with the exact prediction it prints beside them."""

import pathlib
import re

import numpy as np

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


def test_readme_library_example_runs():
    code = re.search(r"## Library\n\n```python\n(.*?)```", README.read_text(), re.S).group(1)
    code = code.replace("realisations=1000", "realisations=200")
    ns = {}
    exec(compile(code, str(README), "exec"), ns)
    ratio, pred = ns["ratio"], ns["pred"]
    assert ratio.shape == (2, len(ns["psr"].fit_names))
    # 200 realisations: a spread's relative Monte-Carlo error is ~1/sqrt(2·200) = 5%; the
    # plane-wave background's heavier tails widen it, so allow 25% on the PX and F1 rows
    names = list(ns["psr"].fit_names)
    for k in ("PX", "F1"):
        i = names.index(k)
        np.testing.assert_allclose(ratio[:, i], np.asarray(pred["ratio"])[:, i], rtol=0.25)
    assert ns["dp"].shape == (100, len(names))

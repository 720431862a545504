"""Generate the WLS sweep expectation with the unmodified code of /work/main (run from /work/main)."""
import subprocess
import sys

import numpy as np

import jaxtiming  # noqa: F401  (float64)
from jaxtiming.montecarlo import SweepConfig, sweep
from jaxtiming.simulate.builtin import builtin_pulsar

psr = builtin_pulsar("J0437-4715")
out = {}
for path in ("fast", "direct"):
    cfg = SweepConfig(amplitudes=(2e-15, 2e-14), realisations=50, sources=64, seed=5, path=path)
    r = sweep(psr, cfg)
    for k in ("offset", "formal_error", "formal_error_scaled", "chi2", "wrms_us"):
        out[f"{path}_{k}"] = r[k]
    out[f"{path}_config"] = np.array(cfg.to_json())
out["parameters"] = np.array(r["parameters"])
out["commit"] = np.array(subprocess.check_output(["git", "-C", "/work/main", "rev-parse", "HEAD"]).decode().strip())
np.savez(sys.argv[1], **out)
print({k: v.shape for k, v in out.items()})

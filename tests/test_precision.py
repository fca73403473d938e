"""f32, the default precision of runs, in a process of its own (Taichi fixes precision at start-up)."""

import json
import subprocess
import sys

SCRIPT = r"""
import json
import numpy as np
from tirbc import runtime
runtime.init("cpu", "f32")
from tirbc.fluid import FluidConfig
from tirbc.fluid import numpy_reference as npref
from tirbc.fluid import cases
from tirbc.fluid.solver import FluidSolver
from tirbc.lattice import W

rng = np.random.default_rng(0)
f = W[None, None, :] * (1 + 0.01 * rng.standard_normal((12, 10, 9)))
s = FluidSolver(FluidConfig(nx=12, ny=10, tau=0.7, body_force=(1e-4, 0.0)))
s.set_populations(f)
g = np.moveaxis(f, -1, 0)
for _ in range(10):
    s.step()
    g = npref.step(g, 0.7, (1e-4, 0.0))
dtype = str(s.populations().dtype)
diff = float(np.abs(np.moveaxis(s.populations(), -1, 0) - g).max())
# steady in f32: u of 0.05 changes by a few ulps (4e-9) from step to step at the end, whether
# the run settles on a fixed point or a cycle; 1e-8 per step over a 500-step chunk allows 70
pois = cases.poiseuille_halfway(16, tau=0.8, rtol=1e-8)["l2_rel_err"]
print(json.dumps({"dtype": dtype, "diff": diff, "pois": pois}))
"""


def test_f32_matches_f64_oracle_to_single_precision():
    out = subprocess.run([sys.executable, "-c", SCRIPT], check=True, capture_output=True, text=True)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["dtype"] == "float32"
    # populations ~0.1, 10 steps of f32 arithmetic: a few ulps of 0.1 (6e-9 each)
    assert r["diff"] < 1e-6
    # The f64 run gives 2.781e-3 at this width and tau. In f32 the run stops at a fixed point of
    # f32 arithmetic, set by how precisely the forcing is added each step: 3 w F = 5e-5 added to
    # populations of 0.11 (ulp 7.5e-9) keeps it to 1.4e-4 relative, and the velocity that the
    # force drives to that. Measured: 5.2e-5 off with the velocity taken from the post-collision
    # populations, 2.9e-5 off with the pre-collision ones (an earlier version of the step).
    assert abs(r["pois"] - 2.7814e-3) < 1.4e-4

"""The test session, and the scenes it starts, compile without Taichi's advanced optimisations
(tests/conftest.py); users' runs compile with them: both must compute the same flow and cell. A
small coupled set-up, a cell in a uniform stream, is stepped here and in a process started with
the optimisations, and the two states compared to f64 round-off."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from coupled_cases import coupled

pytestmark = pytest.mark.slow
"""Compiles coupled simulations: the whole suite (CI) runs it, the everyday tier leaves it out."""

TESTS = Path(__file__).resolve().parent
STEPS = 120
ARGS = (48, 32, 16, (20.3, 16.2))
STREAM_LU = 0.01

OPTIMISED = textwrap.dedent(
    f"""
    import json, sys
    sys.path.insert(0, {str(TESTS)!r})
    from tirbc import runtime
    runtime.init(arch="cpu", precision="f64", optimize=True, threads=1)
    from coupled_cases import coupled
    sim = coupled(*{ARGS!r}, stream_lu={STREAM_LU!r})
    sim.run({STEPS})
    print(json.dumps({{"f": sim.fluid.f.to_numpy().tolist(),
                       "x": sim.cells.positions().tolist()}}))
    """
)


def test_the_optimised_build_computes_what_the_tests_check():
    sim = coupled(*ARGS, stream_lu=STREAM_LU)  # the same set-up, here (optimisations off)
    sim.run(STEPS)
    env = dict(os.environ, PYTHONPATH=str(TESTS.parent))
    out = subprocess.run(
        [sys.executable, "-c", OPTIMISED], capture_output=True, text=True, env=env, timeout=600,
        check=True,
    )  # fmt: skip
    other = json.loads(out.stdout.strip().splitlines()[-1])
    f, x = sim.fluid.f.to_numpy(), sim.cells.positions()
    assert np.abs(sim.velocity()).max() > 1e-3  # the flow moved the cell: something to compare
    # the same arithmetic: equal to round-off (measured after 120 steps: 5e-16 in the populations,
    # 7e-21 m in the particle positions)
    np.testing.assert_allclose(np.asarray(other["f"]), f, rtol=0, atol=1e-13)
    np.testing.assert_allclose(np.asarray(other["x"]), x, rtol=1e-12, atol=0)

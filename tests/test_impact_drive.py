"""The impact's drive: by default the drag its launch measures on the lattice, or a fixed
multiple of η U d (``--drive-coefficient``), shared among the particles as that drag is."""

import numpy as np
import pytest

from tirbc import runtime
from tirbc.scenes.impact import Impact


def released(**values):
    v = {p.name: p.default for p in Impact.PARAMS} | {"resolution": 8.0, "frames": 0} | values
    scene = Impact(v)
    scene.sim.step(scene.launch_steps - scene.average_steps)
    scene.before_chunk()  # the launch's last quarter, then the release
    assert scene.released_at is not None
    return scene


@pytest.mark.slow  # a coupled scene run in the test's process: 20-50 s
def test_a_drive_coefficient_fixes_the_push_and_keeps_the_launchs_shares():
    """And the squeeze film (``--lubrication-nodes``) is listed only when asked, its range in
    nodes; it acts on the free cell only, so the launch it leaves alone measures the same drag."""
    own = released()
    assert own.sim.forces.named("lubrication") is None
    viscous = own.params.viscosity_pa_s * own.speed * own.sim.depth_m
    measured = own.derived["launch_drag_coefficient"]
    assert own.drive_n == pytest.approx(measured * viscous, rel=1e-9)  # the launch's own drag
    own_shares = np.asarray(own.release_drive_n) / own.drive_n
    # Taichi started again: the second scene's fluid is then the first's set-up, loaded from the
    # kernel cache instead of compiled again (nothing of the first scene is used below)
    runtime.restart()
    fixed = released(drive_coefficient=2.0 * measured, lubrication_nodes=1.5)
    assert fixed.drive_n == pytest.approx(2.0 * measured * viscous, rel=1e-9)
    shares = np.asarray(fixed.release_drive_n) / fixed.drive_n
    np.testing.assert_allclose(shares, own_shares, atol=1e-12)
    film = fixed.sim.forces.named("lubrication")
    assert film.range_m == pytest.approx(1.5 * fixed.sim.units.dx_m, rel=1e-12)
    assert film.wall_y.to_numpy()[0] == pytest.approx(fixed.wall_y, rel=1e-6)
    assert fixed.sim.cells.has_resistance


def test_the_contact_range_is_half_a_node_unless_given_in_micrometres():
    v = {p.name: p.default for p in Impact.PARAMS}
    assert Impact.contact_range_m(v, 0.6e-6) == pytest.approx(0.3e-6)
    assert Impact.contact_range_m(v | {"contact_range_um": 0.2}, 0.6e-6) == pytest.approx(0.2e-6)


def test_a_contact_range_past_the_start_gap_is_refused_naming_both_flags():
    from tirbc.scenes.params import SceneInputError

    v = Impact.Spec.of({"contact_range_um": 3.0})
    with pytest.raises(SceneInputError, match="--contact-range-um=3.*--gap-um=2"):
        Impact.check(v)

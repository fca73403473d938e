"""A scene run builds its plan once and each cell's network once.

The runner computes the plan and the networks before Taichi starts (``Scene.preflight``) and hands
both to the scene's constructor, which builds the simulation from them. The constructors of
:class:`~tirbc.scenes.base.Plan` and :class:`~tirbc.cell.network.Network` are spied on for a
whole tiny run of each registered scene, from the command line to the summary.
"""

import json

import pytest

from tirbc.cell.network import Network
from tirbc.scenes import registry, runner
from tirbc.scenes.base import Plan

RUN = [
    "--resolution", "10", "--max-steps", "40", "--sample-every", "10", "--no-settle", "--quiet",
    "--frames", "0", "--threads", "1",
]  # fmt: skip
"""The smoke runs' tiny settings (tests/test_scenes.py), with no frames."""


@pytest.fixture
def counted(monkeypatch):
    """The number of Plan and Network objects made while the test runs."""
    made = {"plan": 0, "network": 0}
    plan_init, network_post_init = Plan.__init__, Network.__post_init__

    def plan(self, *args, **kwargs):
        made["plan"] += 1
        plan_init(self, *args, **kwargs)

    def network(self):
        made["network"] += 1
        network_post_init(self)

    monkeypatch.setattr(Plan, "__init__", plan)
    monkeypatch.setattr(Network, "__post_init__", network)
    return made


@pytest.mark.slow  # a coupled scene run in the test's process: 20-50 s
@pytest.mark.parametrize("name", sorted(registry.SCENES))
def test_a_run_makes_one_plan_and_one_network_per_cell(name, tmp_path, counted):
    entry = registry.SCENES[name]
    argv = [*RUN, *entry.smoke_options, "--out", str(tmp_path)]
    code = runner.main(registry.scene_class(name), argv)
    assert code == entry.smoke_status[1]
    config = json.loads((tmp_path / "config.json").read_text())
    cells = config["parameters"].get("cells", 1)
    assert counted == {"plan": 1, "network": cells}, (name, cells)


@pytest.mark.parametrize("name", sorted(registry.SCENES))
def test_preflight_leaves_the_values_alone_and_returns_the_chosen_substeps(name):
    scene = registry.scene_class(name)
    values = {p.name: p.default for p in scene.PARAMS}
    before = dict(values)
    chosen, networks = scene.preflight(values, scene.plan(values))
    assert values == before and values["cell_substeps"] is None
    assert chosen == {**before, "cell_substeps": chosen["cell_substeps"]}
    assert chosen["cell_substeps"] >= 1 and len(networks) == chosen.get("cells", 1)

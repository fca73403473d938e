"""A scene's spec: typed, checked when made, frozen, and the one source of config.json's
parameters, the sweep's case key and the resume comparison."""

import dataclasses

import pytest

from tirbc.batch import Case
from tirbc.scenes import registry
from tirbc.scenes.channel import Channel
from tirbc.scenes.params import RUN_CONTROLS, SceneInputError
from tirbc.scenes.stenosis import Stenosis


def test_a_spec_holds_every_parameter_at_its_type_and_default():
    spec = Channel.Spec()
    assert list(spec) == [p.name for p in Channel.PARAMS]
    for p in Channel.PARAMS:
        assert spec[p.name] == getattr(spec, p.name) == p.default, p.name
    assert Channel.Spec(tau="1.5", resolution=18).tau == 1.5
    assert type(Channel.Spec(resolution=18).resolution) is float


def test_a_spec_is_frozen_and_a_change_is_a_checked_copy():
    spec = Channel.Spec()
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.tau = 2.0
    with pytest.raises(TypeError):
        spec["tau"] = 2.0
    faster = spec.replace(velocity_um_s=2 * spec.velocity_um_s)
    assert faster.velocity_um_s == 2 * spec.velocity_um_s and spec == Channel.Spec()
    with pytest.raises(SceneInputError, match=r"--tau=0\.5: must be > 0\.5"):
        spec.replace(tau=0.5)


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"tau": 0.4}, r"--tau=0\.4: must be > 0\.5"),
        ({"precision": "f16"}, "--precision='f16': must be one of f32, f64"),
        ({"threads": 2.5}, r"--threads=2\.5: must be a int"),
        ({"taux": 1.0}, r"unknown parameters \['taux'\]"),
    ],
)
def test_a_spec_refuses_a_bad_value_by_name(values, message):
    with pytest.raises(SceneInputError, match=message):
        Channel.Spec.of(values)


def test_each_scene_has_its_own_spec_class():
    for name in registry.SCENES:
        scene = registry.scene_class(name)
        assert [f.name for f in dataclasses.fields(scene.Spec)] == [p.name for p in scene.PARAMS]
    assert Stenosis.Spec is not Channel.Spec and "throat_um" in Stenosis.Spec()
    assert "throat_um" not in Channel.Spec()


def test_a_spec_reads_like_the_mapping_it_was_made_from():
    given = {p.name: p.default for p in Channel.PARAMS}
    spec = Channel.Spec.of(given)
    assert spec == given and {**spec} == given and Channel.Spec.of(spec) is spec
    assert hash(spec) == hash(Channel.Spec.of(dict(given)))
    assert set(spec.physics()) == set(given) - RUN_CONTROLS


def test_the_case_key_is_the_specs_so_one_value_in_two_spellings_is_one_case():
    assert Case("channel", {"tau": 1}).key == Case("channel", {"tau": 1.0}).key
    assert Case("channel", {"tau": 1}).key == Case("channel", {}).key
    assert Case("channel", {"tau": 1.2}).key != Case("channel", {}).key
    assert Case("channel", {"tau": 0.3}).key  # refused by the spec: keyed as given, fails on run

"""A scene's spec: every parameter of one run, typed, checked and frozen.

Each scene's :attr:`~tirbc.scenes.base.Scene.Spec` is a frozen dataclass made from its parameter
table (:mod:`tirbc.scenes.params`): one field per :class:`~tirbc.scenes.params.Param`, of its
type, with its default. Making a spec converts and checks every value against its limits, so a
spec that exists is one a run can start from; it cannot be changed afterwards, only copied with
:meth:`Spec.replace`. The run's ``config.json``, the sweep's case key and the resume comparison
are all read from the spec (:meth:`Spec.as_dict`, :meth:`Spec.physics`).

A spec reads as a mapping too (``spec["tau"]`` as well as ``spec.tau``), so code that only reads
parameters takes a spec or a plain dict alike.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from typing import ClassVar

from tirbc.scenes.params import RUN_CONTROLS, Param, SceneInputError


class Spec(Mapping):
    """Base of the generated spec classes; see :func:`spec_type`."""

    PARAMS: ClassVar[tuple[Param, ...]] = ()

    def __post_init__(self):
        for p in self.PARAMS:
            value = p.convert(getattr(self, p.name))
            p.check(value)
            object.__setattr__(self, p.name, value)

    @classmethod
    def of(cls, values: Mapping) -> Spec:
        """``values`` as a spec of this class: a spec of it as it is, a mapping by name (the
        parameters it leaves out take their defaults). SceneInputError for a name the scene
        does not take."""
        if type(values) is cls:
            return values
        known = {p.name for p in cls.PARAMS}
        unknown = sorted(set(values) - known)
        if unknown:
            raise SceneInputError(f"unknown parameters {unknown} (see --help)")
        return cls(**dict(values))

    def replace(self, **changes) -> Spec:
        """A copy with ``changes``, converted and checked like any spec."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        """Every parameter by name, in the table's order."""
        return {p.name: getattr(self, p.name) for p in self.PARAMS}

    def physics(self) -> dict:
        """The parameters that set what the run computes: all but the run controls (output,
        threads, cadence of frames and rows, ...), which a resumed run may change."""
        return {k: v for k, v in self.as_dict().items() if k not in RUN_CONTROLS}

    def __getitem__(self, name: str):
        if name not in self.__dataclass_fields__:
            raise KeyError(name)
        return getattr(self, name)

    def __iter__(self):
        return (p.name for p in self.PARAMS)

    def __len__(self) -> int:
        return len(self.PARAMS)

    def __hash__(self) -> int:  # equal to a dict of the same items (Mapping's ==), and hashable
        return hash(tuple(self.as_dict().items()))


@functools.cache
def spec_type(name: str, params: tuple[Param, ...]) -> type[Spec]:
    """The frozen spec class ``<name>Spec`` of a parameter table."""
    fields = [
        (
            p.name,
            p.type | None if p.default is None else p.type,
            dataclasses.field(default=p.default),
        )
        for p in params
    ]
    return dataclasses.make_dataclass(
        f"{name}Spec", fields, bases=(Spec,), namespace={"PARAMS": params}, frozen=True, eq=False
    )

"""Checkpoints: the whole state of a :class:`~tirbc.simulation.Simulation` in one file, and back.

The state is every Taichi field of the simulation's parts (fluid, cells, moving boundary, wall
forces) and their plain Python numbers (step counters, buffer parity, clock, mass target), plus any
``extra`` state the caller adds (a scene's phase, its CSV rows). Nothing is chosen by hand, so a field
added to a part is saved without changing this module. A simulation built from the same
parameters and loaded from a checkpoint continues exactly as the saved one would have, on the same
backend and thread count (the membrane forces are summed with atomics, whose order varies between
threads; with one thread every run repeats to the bit).

The file is a numpy ``.npz`` written whole (temp file + rename). Its ``extra`` part is pickled: load
only checkpoints you wrote.
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path

import numpy as np
import taichi as ti

from tirbc.io_utils import atomic_write_bytes

FORMAT = 1
"""Version of the file layout; a file of another version is refused."""

_PLAIN = (bool, int, float, str, type(None), np.generic)


def parts(sim) -> dict[str, object]:
    """The objects whose state a checkpoint holds, by name."""
    named = {
        "simulation": sim,
        "fluid": sim.fluid,
        "cells": sim.cells,
        "boundary": sim.boundary,
    }
    if sim.wall_forces is not None:
        named["wall_forces"] = sim.wall_forces
    return named


def _is_field(value) -> bool:
    return isinstance(value, ti.Field)


def capture(obj) -> tuple[dict[str, np.ndarray], dict]:
    """(arrays, numbers) of one object: each Taichi field (lists of fields as ``name.k``) as a
    numpy array, and each attribute that is a plain number, string, bool or None."""
    arrays: dict[str, np.ndarray] = {}
    numbers: dict = {}
    for name, value in vars(obj).items():
        if _is_field(value):
            arrays[name] = value.to_numpy()
        elif isinstance(value, list | tuple) and value and all(_is_field(v) for v in value):
            for k, v in enumerate(value):
                arrays[f"{name}.{k}"] = v.to_numpy()
        elif isinstance(value, _PLAIN):
            numbers[name] = value.item() if isinstance(value, np.generic) else value
    return arrays, numbers


def _field_of(obj, key: str):
    name, _, index = key.partition(".")
    value = getattr(obj, name, None)
    if index:
        value = value[int(index)] if isinstance(value, list | tuple) else None
    return value if _is_field(value) else None


def restore(obj, arrays: dict[str, np.ndarray], numbers: dict, label: str) -> None:
    """Load what :func:`capture` returned into ``obj`` (built with the same parameters)."""
    for key, data in arrays.items():
        field = _field_of(obj, key)
        if field is None:
            raise ValueError(f"checkpoint: {label}.{key} has no field in this simulation")
        if _numpy_shape(field) != data.shape:
            raise ValueError(
                f"checkpoint: {label}.{key} has shape {data.shape}, this simulation's "
                f"{_numpy_shape(field)}; the checkpoint was written with other parameters"
            )
        field.from_numpy(data)
    for name, value in numbers.items():
        setattr(obj, name, value)


def _numpy_shape(field) -> tuple[int, ...]:
    """Shape of ``field.to_numpy()``: the field's shape, then (n,) of a vector or (n, m) of a
    matrix field."""
    if isinstance(field, ti.MatrixField):
        tail = (field.n,) if field.ndim == 1 else (field.n, field.m)
        return tuple(field.shape) + tail
    return tuple(field.shape)


def state(sim, extra=None) -> dict[str, np.ndarray]:
    """The simulation's state as arrays of an npz file (``extra`` pickled into it)."""
    out: dict[str, np.ndarray] = {"format": np.array(FORMAT)}
    sim.fluid.refresh_moments()  # rho and vel, computed on demand, made to match the populations
    numbers = {}
    for label, obj in parts(sim).items():
        arrays, numbers[label] = capture(obj)
        out.update({f"{label}/{k}": v for k, v in arrays.items()})
    blob = pickle.dumps({"numbers": numbers, "extra": extra})
    out["meta"] = np.frombuffer(blob, dtype=np.uint8)
    return out


def write(path, arrays: dict[str, np.ndarray]) -> Path:
    """Write a :func:`state` to ``path`` whole (temp file + rename)."""
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    atomic_write_bytes(path, buffer.getvalue())
    return Path(path)


def save(path, sim, extra=None) -> Path:
    """Write the simulation's state (and ``extra``) to ``path``."""
    return write(path, state(sim, extra))


def read(path) -> dict[str, np.ndarray]:
    """The arrays of a checkpoint file, checked for its format."""
    path = Path(path)
    try:
        with np.load(path) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError) as err:
        raise ValueError(f"checkpoint {str(path)!r}: cannot read: {err}") from None
    if "meta" not in arrays or int(arrays.get("format", -1)) != FORMAT:
        raise ValueError(f"checkpoint {str(path)!r}: not a tirbc checkpoint of format {FORMAT}")
    return arrays


def extra_of(arrays: dict[str, np.ndarray]):
    """The ``extra`` object saved with a checkpoint."""
    return pickle.loads(arrays["meta"].tobytes())["extra"]


def load(path, sim):
    """Load the checkpoint at ``path`` into ``sim`` (built with the same parameters); returns the
    ``extra`` saved with it."""
    arrays = read(path)
    meta = pickle.loads(arrays["meta"].tobytes())
    named = parts(sim)
    missing = set(meta["numbers"]) ^ set(named)
    if missing:
        raise ValueError(
            f"checkpoint {str(path)!r}: its parts {sorted(meta['numbers'])} differ from this "
            f"simulation's {sorted(named)}"
        )
    for label, obj in named.items():
        prefix = f"{label}/"
        own = {k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)}
        restore(obj, own, meta["numbers"][label], label)
    return meta["extra"]

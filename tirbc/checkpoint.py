"""Checkpoints: the whole state of a :class:`~tirbc.simulation.Simulation` in one file, and back.

The state is what each of the simulation's parts (fluid, cells, moving boundary, force terms,
observers) declares: the Taichi fields its checkpoint holds (``STATE_FIELDS``; those it uses as
scratch or holds as lattice constants are ``REBUILT_FIELDS``, not saved) and its plain attributes
(``RUN_STATE``: step counters, buffer parity, clock, mass target; never a switch its kernels
compile with). Nothing is found by looking through a part's attributes. Added to this is
any ``extra`` state the caller adds (a scene's declared state, its CSV rows). Each part's
``STATE_VERSION`` is saved with it, and a checkpoint whose parts, versions or declared attributes
differ from the simulation's is refused, naming the part. A simulation built from the same
parameters and loaded from a checkpoint continues exactly as the saved one would have, on the same
backend and thread count (the membrane forces are summed with atomics, whose order varies between
threads; with one thread every run repeats to the bit).

The file is a numpy ``.npz`` written whole (temp file + rename), and read as data only: the
numbers and the ``extra`` are one JSON text (numpy arrays inside ``extra`` are stored as arrays of
their own and referenced from it), loaded with ``allow_pickle=False``. A file that is not such a
checkpoint (truncated, foreign, of another format, or carrying pickled objects) is refused with a
ValueError; nothing in it is ever executed.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import taichi as ti

from tirbc.fieldcopy import copier_of
from tirbc.io_utils import atomic_write_bytes

FORMAT = 4
"""Version of the file layout; a file of another version is refused (format 1 pickled its
metadata; format 2 held the fluid's two population buffers as two arrays, ``f.0`` and ``f.1``;
format 3 saved every plain attribute of a part, its compile-time switches included)."""
_EXTRA = "extra/"
"""Prefix of the arrays that ``extra`` holds."""

_PLAIN = (bool, int, float, str, type(None), np.generic)


def parts(sim) -> dict[str, object]:
    """The objects whose state a checkpoint holds, by name."""
    named = {
        "simulation": sim,
        "fluid": sim.fluid,
        "cells": sim.cells,
        "boundary": sim.boundary,
    }
    for term in sim.forces:
        named[term.NAME] = term
    for observer in sim.observers:
        named[observer.NAME] = observer
    return named


def _is_field(value) -> bool:
    return isinstance(value, ti.Field)


def _fields(obj) -> dict:
    """The Taichi fields ``obj`` declares as its state (its class's ``STATE_FIELDS``), by name."""
    names = getattr(type(obj), "STATE_FIELDS", None)
    if names is None:
        raise TypeError(f"checkpoint: {type(obj).__name__} declares no STATE_FIELDS")
    named = {}
    for name in names:
        value = getattr(obj, name, None)
        if not _is_field(value):
            raise TypeError(f"checkpoint: {type(obj).__name__}.{name} is declared but not a field")
        named[name] = value
    return named


def _declared(obj, label: str) -> tuple[str, ...]:
    """The run state ``obj`` declares (its class's ``RUN_STATE``)."""
    names = getattr(type(obj), "RUN_STATE", None)
    if names is None:
        raise TypeError(f"checkpoint: {label} ({type(obj).__name__}) declares no RUN_STATE")
    return tuple(names)


def _numbers(obj, label: str) -> dict:
    """The declared run state of ``obj``: plain numbers, strings, bools or None."""
    out = {}
    for name in _declared(obj, label):
        value = getattr(obj, name)
        if not isinstance(value, _PLAIN):
            raise TypeError(f"checkpoint: {label}.{name} is a {type(value).__name__}, not plain")
        out[name] = value.item() if isinstance(value, np.generic) else value
    return out


def _version(obj) -> int:
    return int(getattr(type(obj), "STATE_VERSION", 1))


def _all_fields(sim) -> dict:
    """Every field of every part, keyed ``part/name`` as in the file."""
    return {
        f"{label}/{name}": field
        for label, obj in parts(sim).items()
        for name, field in _fields(obj).items()
    }


def _field_of(obj, key: str):
    return _fields(obj).get(key)


def restore(obj, arrays: dict[str, np.ndarray], numbers: dict, label: str) -> None:
    """Load one part's arrays (keyed by field name) and plain numbers into ``obj`` (built with
    the same parameters)."""
    loaded = _checked_fields(obj, arrays, label)
    fields = _fields(obj)
    if loaded.keys() == fields.keys():
        copier_of(obj, fields).from_numpy(arrays)
    else:  # a part of the fields: each on its own
        for key, field in loaded.items():
            field.from_numpy(arrays[key])
    _restore_numbers(obj, numbers, label)


def _checked_fields(obj, arrays: dict[str, np.ndarray], label: str) -> dict:
    """The field of ``obj`` for each array, each checked for its shape (ValueError)."""
    loaded = {}
    for key, data in arrays.items():
        field = _field_of(obj, key)
        if field is None:
            raise ValueError(f"checkpoint: {label}.{key} has no field in this simulation")
        if _numpy_shape(field) != data.shape:
            raise ValueError(
                f"checkpoint: {label}.{key} has shape {data.shape}, this simulation's "
                f"{_numpy_shape(field)}; the checkpoint was written with other parameters"
            )
        loaded[key] = field
    return loaded


def _check_numbers(obj, numbers: dict, label: str) -> None:
    """ValueError unless ``numbers`` holds exactly the run state ``obj`` declares."""
    declared = _declared(obj, label)
    if set(numbers) != set(declared):
        raise ValueError(
            f"checkpoint: {label} holds {sorted(numbers)}, this simulation's {label} declares "
            f"{sorted(declared)} as its run state"
        )


def _restore_numbers(obj, numbers: dict, label: str) -> None:
    _check_numbers(obj, numbers, label)
    for name, value in numbers.items():
        now = getattr(obj, name, _MISSING)
        if now is _MISSING or not (
            now is None or value is None or type(now) is type(value) or _both_numbers(now, value)
        ):
            raise ValueError(
                f"checkpoint: {label}.{name} = {value!r} does not fit this simulation's "
                f"{label}.{name}"
            )
        setattr(obj, name, value)


_MISSING = object()


def _both_numbers(a, b) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in (a, b))


def _numpy_shape(field) -> tuple[int, ...]:
    """Shape of ``field.to_numpy()``: the field's shape, then (n,) of a vector or (n, m) of a
    matrix field."""
    if isinstance(field, ti.MatrixField):
        tail = (field.n,) if field.ndim == 1 else (field.n, field.m)
        return tuple(field.shape) + tail
    return tuple(field.shape)


def state(sim, extra=None) -> dict[str, np.ndarray]:
    """The simulation's state as arrays of an npz file, ``extra`` (plain data: numbers, strings,
    None, numpy arrays, and lists, tuples or string-keyed dicts of them) included."""
    out: dict[str, np.ndarray] = {"format": np.array(FORMAT)}
    sim.fluid.refresh_moments()  # rho and vel, computed on demand, made to match the populations
    # all the parts' fields with one copier: a handful of copy kernels for the whole simulation
    out.update(copier_of(sim, _all_fields(sim)).to_numpy())
    named = parts(sim)
    numbers = {label: _numbers(obj, label) for label, obj in named.items()}
    versions = {label: _version(obj) for label, obj in named.items()}
    text = json.dumps({"numbers": numbers, "versions": versions, "extra": _encode(extra, out)})
    out["meta"] = np.frombuffer(text.encode("utf-8"), dtype=np.uint8)
    return out


def _encode(value, arrays: dict):
    """``value`` as JSON data; its numpy arrays go into ``arrays`` (under ``extra/<n>``)."""
    if isinstance(value, np.ndarray):
        key = f"{_EXTRA}{sum(k.startswith(_EXTRA) for k in arrays)}"
        arrays[key] = value
        return {"__array__": key}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, tuple):
        return {"__tuple__": [_encode(v, arrays) for v in value]}
    if isinstance(value, list):
        return [_encode(v, arrays) for v in value]
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value) or {"__array__", "__tuple__"} & set(value):
            raise TypeError(f"checkpoint extra: a dict with keys {sorted(map(str, value))}")
        return {k: _encode(v, arrays) for k, v in value.items()}
    if isinstance(value, bool | int | float | str) or value is None:
        return value
    raise TypeError(f"checkpoint extra: {type(value).__name__} is not plain data")


def _decode(value, arrays: dict):
    if isinstance(value, list):
        return [_decode(v, arrays) for v in value]
    if isinstance(value, dict):
        if set(value) == {"__array__"}:
            return arrays[value["__array__"]]
        if set(value) == {"__tuple__"}:
            return tuple(_decode(v, arrays) for v in value["__tuple__"])
        return {k: _decode(v, arrays) for k, v in value.items()}
    return value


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
    """The arrays of a checkpoint file, checked for its format and its metadata (read as data).

    Raises:
        ValueError: the file cannot be read, is truncated, is not a tirbc checkpoint of this
            format, or holds anything but plain arrays and JSON metadata.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as err:
        reason = str(err) or type(err).__name__
        if isinstance(err, zipfile.BadZipFile | EOFError):
            reason = f"truncated or not an npz file ({reason})"
        raise ValueError(f"checkpoint {str(path)!r}: cannot read: {reason}") from None
    fmt = arrays.get("format")
    if fmt is None or fmt.shape != () or not np.issubdtype(fmt.dtype, np.integer):
        raise ValueError(f"checkpoint {str(path)!r}: not a tirbc checkpoint")
    if int(fmt) != FORMAT:
        raise ValueError(
            f"checkpoint {str(path)!r}: format {int(fmt)}, this tirbc reads format {FORMAT} only"
        )
    _meta(arrays, path)  # refuse unreadable metadata here, not half-way through a load
    return arrays


def _meta(arrays: dict[str, np.ndarray], path="checkpoint") -> dict:
    meta = arrays.get("meta")
    try:
        if meta is None or meta.dtype != np.uint8 or meta.ndim != 1:
            raise ValueError("no metadata")
        value = json.loads(meta.tobytes().decode("utf-8"))
        if not isinstance(value, dict) or not {"numbers", "versions", "extra"} <= set(value):
            raise ValueError("metadata without numbers, versions and extra")
        value["extra"] = _decode(value["extra"], arrays)
    except (ValueError, KeyError, TypeError, UnicodeDecodeError) as err:
        raise ValueError(
            f"checkpoint {str(path)!r}: its metadata is not a tirbc checkpoint's ({err})"
        ) from None
    return value


def extra_of(arrays: dict[str, np.ndarray]):
    """The ``extra`` object saved with a checkpoint."""
    return _meta(arrays)["extra"]


def load(path, sim):
    """Load the checkpoint at ``path`` into ``sim`` (built with the same parameters); returns the
    ``extra`` saved with it."""
    arrays = read(path)
    meta = _meta(arrays, path)
    named = parts(sim)
    missing = set(meta["numbers"]) ^ set(named)
    if missing:
        raise ValueError(
            f"checkpoint {str(path)!r}: its parts {sorted(meta['numbers'])} differ from this "
            f"simulation's {sorted(named)}"
        )
    own = {}
    for label, obj in named.items():
        saved = meta["versions"].get(label)
        if saved != _version(obj):
            raise ValueError(
                f"checkpoint {str(path)!r}: its {label} state is version {saved}, this "
                f"simulation's {label} reads version {_version(obj)}"
            )
        prefix = f"{label}/"
        if not isinstance(meta["numbers"].get(label), dict):
            raise ValueError(f"checkpoint {str(path)!r}: no numbers of {label}")
        _check_numbers(obj, meta["numbers"][label], label)  # before anything is loaded
        own[label] = {k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)}
        _checked_fields(obj, own[label], label)  # every array fits, before anything is loaded
    fields = _all_fields(sim)
    given = {k: v for k, v in arrays.items() if k in fields}
    try:
        if given.keys() == fields.keys():
            copier_of(sim, fields).from_numpy(given)
            for label, obj in named.items():
                _restore_numbers(obj, meta["numbers"][label], label)
        else:  # a checkpoint of a part of the fields: each part on its own
            for label, obj in named.items():
                restore(obj, own[label], meta["numbers"][label], label)
    except (TypeError, RuntimeError) as err:  # e.g. an array of a kind no field takes
        raise ValueError(f"checkpoint {str(path)!r}: {err}") from None
    return meta["extra"]

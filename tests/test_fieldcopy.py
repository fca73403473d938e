"""FieldCopier: every field, of every element type, shape and layout, copied exactly both ways."""

import numpy as np
import pytest
import taichi as ti

from tirbc.fieldcopy import FieldCopier, read_field


def make_fields() -> dict:
    soa = {"order": "ikj", "layout": ti.Layout.SOA}
    return {
        "scalar_2d": ti.field(ti.f64, shape=(5, 3)),
        "vector_1d": ti.Vector.field(2, ti.f64, shape=7),
        "scalar_0d": ti.field(ti.i32, shape=()),
        "vector_0d": ti.Vector.field(3, ti.i32, shape=()),
        "int64_3d": ti.field(ti.i64, shape=(2, 4, 3)),
        "populations": ti.Vector.field(9, ti.f32, shape=(2, 6, 5), **soa),
        "x_fastest": ti.field(ti.f64, shape=(4, 6), order="ji"),
    }


def numpy_shape(field) -> tuple:
    return tuple(field.shape) + ((field.n,) if isinstance(field, ti.MatrixField) else ())


def random_values(fields: dict, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    values = {}
    for name, field in fields.items():
        dtype = field.to_numpy().dtype
        data = rng.standard_normal(numpy_shape(field)) * 1000
        if name == "int64_3d":
            data += 2.0**40  # beyond 32 bits, and exact in int64
        values[name] = data.astype(dtype)
    return values


def put(field, data: np.ndarray) -> None:
    if field.shape == ():
        field[None] = data.tolist() if data.ndim else data.item()
    else:
        field.from_numpy(data)


def test_copies_every_field_out_and_back_exactly():
    fields = make_fields()
    values = random_values(fields, seed=1)
    for name, field in fields.items():
        put(field, values[name])
    copier = FieldCopier(fields)
    out = copier.to_numpy()
    assert out.keys() == fields.keys()
    for name, field in fields.items():
        assert out[name].dtype == field.to_numpy().dtype, name
        np.testing.assert_array_equal(out[name], values[name], err_msg=name)

    again = random_values(fields, seed=2)
    copier.from_numpy(again)
    for name, field in fields.items():
        np.testing.assert_array_equal(field.to_numpy(), again[name], err_msg=name)


def test_refuses_a_missing_or_misshapen_array():
    fields = make_fields()
    copier = FieldCopier(fields)
    values = random_values(fields, seed=3)
    with pytest.raises(ValueError, match="no array for vector_1d"):
        copier.from_numpy({k: v for k, v in values.items() if k != "vector_1d"})
    values["scalar_2d"] = values["scalar_2d"][:4]
    with pytest.raises(ValueError, match="scalar_2d has shape"):
        copier.from_numpy(values)


class _Holder:
    """An object holding fields by name, as the solver and the cell model do."""


def test_read_field_reads_what_to_numpy_reads_after_every_change():
    holder = _Holder()
    holder.position = ti.Vector.field(2, ti.f64, shape=7)
    holder.count = ti.field(ti.i32, shape=(3, 4))
    holder.speed = ti.field(ti.f64, shape=())
    rng = np.random.default_rng(3)
    for _ in range(3):  # the first read goes through Taichi, the later ones launch directly
        holder.position.from_numpy(rng.standard_normal((7, 2)))
        holder.count.from_numpy(rng.integers(-9, 9, (3, 4)).astype(np.int32))
        holder.speed[None] = rng.standard_normal()
        for name in ("position", "count", "speed"):
            read = read_field(holder, name)
            expected = getattr(holder, name).to_numpy()
            assert read.shape == expected.shape and read.dtype == expected.dtype
            np.testing.assert_array_equal(read, expected)
    holder.position = ti.Vector.field(2, ti.f64, shape=2)  # another field under the same name
    holder.position.from_numpy(np.ones((2, 2)))
    np.testing.assert_array_equal(read_field(holder, "position"), np.ones((2, 2)))

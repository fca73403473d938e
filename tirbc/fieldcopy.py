"""Many Taichi fields to numpy and back, with one kernel per element type instead of one per field.

``field.to_numpy()`` and ``field.from_numpy()`` run a kernel of Taichi's that takes the field as a
template argument, so each field has a copy kernel of its own, prepared and compiled (or loaded
from the kernel cache) the first time. A checkpoint of the coupled simulation holds about a hundred
fields: their copy kernels took 1.7 s of a warm start of the impact scene and 5.8 s of a cold
one (docs/performance.md). A :class:`FieldCopier` copies a fixed set of fields through one flat
numpy array per element type (f32, f64, i32, i64, ...), each filled or read by kernels of one
parallel loop over the cells of all the fields of that type. Values are copied exactly: no field
changes type.
"""

import numpy as np
import taichi as ti
from taichi.lang.util import to_numpy_type
from taichi.types import primitive_types

from tirbc import runtime
from tirbc.launch import DirectLaunch

UNROLL_FIELDS = 32
"""Fields per copy kernel at most (each field is a branch of the kernel's loop, unrolled by Taichi,
which warns beyond 32)."""


class FieldCopier:
    """Copies a fixed, named set of scalar and vector fields to numpy arrays and back.

    Args:
        fields: name -> Taichi field (scalar or vector fields, any shape, 0-d included).

    ``to_numpy()`` returns name -> array shaped as ``field.to_numpy()`` returns it (the field's
    shape, then the vector's length); ``from_numpy(arrays)`` takes the same, all names present.
    The kernels are built here, compiled at their first use and launched directly after it
    (:mod:`tirbc.launch`).
    """

    def __init__(self, fields: dict[str, ti.Field]):
        self.names = tuple(fields)
        self.layout: dict[str, tuple] = {}  # name -> (group dtype, offset, numpy shape)
        groups: dict[np.dtype, list] = {}
        self.sizes: dict[np.dtype, int] = {}  # elements of each group's flat array
        self.cells: dict[str, int] = {}  # elements of each field
        for name, field in fields.items():
            if isinstance(field, ti.MatrixField) and field.ndim != 1:
                raise TypeError(f"FieldCopier: {name} is a matrix field; only scalars and vectors")
            dtype = np.dtype(to_numpy_type(field.dtype))
            members = groups.setdefault(dtype, [])
            width = field.n if isinstance(field, ti.MatrixField) else 0
            shape = tuple(field.shape) + ((width,) if width else ())
            offset = self.sizes.get(dtype, 0)
            members.append((name, field, shape, offset, width))
            self.layout[name] = (dtype, offset, shape)
            self.cells[name] = int(np.prod(shape, dtype=np.int64))
            self.sizes[dtype] = offset + self.cells[name]
        self.kernels = {
            dtype: [
                tuple(DirectLaunch(kernel) for kernel in _kernels(members[k : k + UNROLL_FIELDS]))
                for k in range(0, len(members), UNROLL_FIELDS)
            ]
            for dtype, members in groups.items()
        }

    def to_numpy(self) -> dict[str, np.ndarray]:
        flat = {}
        for dtype, kernels in self.kernels.items():
            flat[dtype] = np.empty(self.sizes[dtype], dtype=dtype)
            for pack, _ in kernels:
                pack(flat[dtype])
        ti.sync()  # as field.to_numpy() does: on a GPU the copies finish before they are read
        out = {}
        for name in self.names:
            dtype, offset, shape = self.layout[name]
            out[name] = flat[dtype][offset : offset + self.cells[name]].reshape(shape)
        return out

    def from_numpy(self, arrays: dict[str, np.ndarray]) -> None:
        missing = [n for n in self.names if n not in arrays]
        if missing:
            raise ValueError(f"FieldCopier.from_numpy: no array for {', '.join(missing)}")
        flat = {dtype: np.empty(size, dtype=dtype) for dtype, size in self.sizes.items()}
        for name in self.names:
            dtype, offset, shape = self.layout[name]
            data = np.asarray(arrays[name])
            if data.shape != shape:
                raise ValueError(
                    f"FieldCopier.from_numpy: {name} has shape {data.shape}, the field {shape}"
                )
            flat[dtype][offset : offset + data.size] = data.reshape(-1)
        for dtype, kernels in self.kernels.items():
            for _, unpack in kernels:
                unpack(flat[dtype])


def _kernels(members):
    """(pack, unpack) kernels of one element type: every member field to and from one flat
    array, row-major over the field's indices, then the vector's components.

    Each kernel is one parallel loop over the cells of all its fields together (a cell: one
    index of a field, holding a scalar or a vector), each cell finding its field by its place in
    that count. One loop compiles to one task, where a loop per field compiled to as many: the
    tasks' code generation was most of what the copy kernels cost a start (docs/performance.md)."""
    count = len(members)
    fields = [m[1] for m in members]
    offsets = [m[3] for m in members]
    widths = [m[4] for m in members]
    dims = [tuple(field.shape) for field in fields]
    cells = [int(np.prod(d, dtype=np.int64)) for d in dims]
    firsts = [int(sum(cells[:k])) for k in range(count)]
    ranks = [len(d) for d in dims]
    zeros = [[0] * r for r in ranks]  # an index of each field's rank
    steps = [max(w, 1) for w in widths]  # numbers a cell holds
    total = int(sum(cells))
    # Taichi tells a scalar type by identity: a field's dtype equals ti.f64 but is not it
    element = next(t for t in primitive_types.all_types if t == fields[0].dtype)
    flat = ti.types.ndarray(dtype=element, ndim=1)
    serial = runtime.serial_below(total)  # a few numbers: the thread pool's hand-over costs more

    @ti.func
    def index_of(k: ti.template(), cell):
        """The index of a field's cell from its place in the field, row-major."""
        index = ti.Vector(zeros[k], dt=ti.i32)
        rest = cell
        for d in ti.static(range(ranks[k] - 1, -1, -1)):
            index[d] = rest % dims[k][d]
            rest = rest // dims[k][d]
        return index

    # pack and unpack are written out each: one ti.func for both directions (measured: reading a
    # cell's numbers through a function, or moving a cell either way) took Taichi 0.2-0.4 s more
    # to turn into IR in every process, for the same compiled code
    @ti.kernel
    def pack(out: flat):
        ti.loop_config(serialize=serial)
        for i in range(total):
            for k in ti.static(range(count)):
                if firsts[k] <= i < firsts[k] + cells[k]:
                    at = offsets[k] + (i - firsts[k]) * steps[k]
                    if ti.static(ranks[k] == 0):
                        if ti.static(widths[k]):
                            for c in ti.static(range(widths[k])):
                                out[at + c] = fields[k][None][c]
                        else:
                            out[at] = fields[k][None]
                    else:
                        index = index_of(k, i - firsts[k])
                        if ti.static(widths[k]):
                            for c in ti.static(range(widths[k])):
                                out[at + c] = fields[k][index][c]
                        else:
                            out[at] = fields[k][index]

    @ti.kernel
    def unpack(data: flat):
        ti.loop_config(serialize=serial)
        for i in range(total):
            for k in ti.static(range(count)):
                if firsts[k] <= i < firsts[k] + cells[k]:
                    at = offsets[k] + (i - firsts[k]) * steps[k]
                    if ti.static(ranks[k] == 0):
                        if ti.static(widths[k]):
                            for c in ti.static(range(widths[k])):
                                fields[k][None][c] = data[at + c]
                        else:
                            fields[k][None] = data[at]
                    else:
                        index = index_of(k, i - firsts[k])
                        if ti.static(widths[k]):
                            for c in ti.static(range(widths[k])):
                                fields[k][index][c] = data[at + c]
                        else:
                            fields[k][index] = data[at]

    return pack, unpack


def copier_of(owner, fields: dict[str, ti.Field]) -> FieldCopier:
    """The :class:`FieldCopier` of ``fields`` kept on ``owner`` (one per set of names; built at
    the first use, and again if a name holds another field): its kernels compile once for the
    object, not at every copy."""
    held = owner.__dict__.setdefault("_field_copiers", {})
    names, current = tuple(fields), tuple(fields.values())
    entry = held.get(names)
    if entry is None or any(a is not b for a, b in zip(entry[0], current, strict=True)):
        entry = held[names] = (current, FieldCopier(fields))
    return entry[1]


def read_field(owner, name: str) -> np.ndarray:
    """``getattr(owner, name).to_numpy()``, through a one-field :class:`FieldCopier` kept on
    ``owner`` (:func:`copier_of`) whose kernel is launched directly after its first use
    (:mod:`tirbc.launch`): about a tenth of ``to_numpy``'s cost for the few numbers the scenes
    read between steps (docs/performance.md)."""
    return copier_of(owner, {name: getattr(owner, name)}).to_numpy()[name]


def write_fields(pairs) -> None:
    """Write each (field, array) of ``pairs`` (arrays shaped as ``field.from_numpy`` takes them,
    cast to the field's type), with one kernel per element type for all of them: what an
    object's set-up writes, in a handful of kernels instead of one per field."""
    pairs = list(pairs)
    if not pairs:
        return
    fields = {str(k): field for k, (field, _) in enumerate(pairs)}
    FieldCopier(fields).from_numpy({str(k): data for k, (_, data) in enumerate(pairs)})

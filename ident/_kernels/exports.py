"""The kernels compiled ahead of time, with the one signature each is compiled for.

A table, without numba: :mod:`ident._kernels.aot` reads it to check the arguments of a call
before it runs the compiled function, and :mod:`ident._kernels.build` to compile it.

Argument specs are short strings:

- ``"f8[:, :]"``: a C-contiguous, aligned array of that dtype (``u1``, ``i1``, ``i4``, ``i8``,
  ``f8``, ``b1``) and number of dimensions; a trailing ``!`` marks an output (written by the
  kernel, so it must be writeable);
- ``"i8"``, ``"f8"``, ``"b1"``: a Python or numpy integer, a float, a bool;
- ``"tree"``: a :class:`~ident._kernels.tree.KinematicTree` whose fields are :data:`TREE`.

The compiled function takes exactly these types; any other call (another dtype, a strided
view, a read-only output) runs the numba kernel itself, which compiles what it is given.
"""

from __future__ import annotations

from typing import NamedTuple

#: the fields of :class:`~ident._kernels.tree.KinematicTree`, in order (what pack_tree makes)
TREE: tuple[str, ...] = (
    "i8[:]",  # parents
    "b1[:]",  # prismatic
    "f8[:, :, :]",  # rot0
    "f8[:, :]",  # trans0
    "f8[:, :]",  # axes
    "b1[:, :]",  # ancestors
    "f8[:]",  # a_root
    "f8[:, :]",  # sensor
)


class Export(NamedTuple):
    """One kernel compiled ahead of time.

    Attributes
    ----------
    module : str
        The module of the numba kernel: the reference, compiled as it is, and the fallback.
    name : str
        The kernel's name there, and in the compiled extension.
    args : tuple of str
        One spec per argument (see the module docstring).
    returns : str
        ``"void"``, or a parenthesized tuple of specs for a kernel that returns arrays.
    parallel : bool
        A ``prange`` kernel: ahead of time it runs serially (one thread), see
        :mod:`ident._kernels.aot` for when the parallel JIT takes over.
    """

    module: str
    name: str
    args: tuple[str, ...]
    returns: str = "void"
    parallel: bool = False


_CDR = "ident.ingest.mcap._cdr_kernels"
_REG = "ident._kernels.regressors"
_BYTES, _IDX = "u1[:]", "i8[:]"  # a chunk's bytes; offsets or lengths into it
_Q = "f8[:, :]"  # time-major arrays (N, n)
_OUT = "f8[:, :]!"
_ROWS = "f8[:, :, :]!"  # regressor outputs (N, rows, columns)

EXPORTS: tuple[Export, ...] = (
    Export(_CDR, "index_records", (_BYTES,), "(u1[:], i8[:], i8[:], i4[:], i8[:], i8, i8)"),
    Export(
        _CDR,
        "decode_joint_states",
        (_BYTES, _IDX, _IDX, _BYTES, "i8", "i8[:]!", _OUT, _OUT, _OUT, "i1[:]!", "i4[:, :]!"),
    ),
    Export(_CDR, "decode_wrench_stamped", (_BYTES, _IDX, _IDX, "i8[:]!", _OUT, "i1[:]!")),
    Export("ident.filtering._sos", "sosfilt_kernel", (_Q, _Q, "f8[:, :, :]!", _OUT)),
    Export("ident.filtering._central", "delayed_minus_derivative", (_Q, _Q, _Q, _Q, "f8", _OUT)),
    Export("ident._kernels.friction", "dahl_kernel", (_Q, "f8", "f8[:]!", _OUT)),
    Export(_REG, "wrench_regressor", ("tree", _Q, _Q, _Q, _ROWS), parallel=True),
    Export(_REG, "momentum_regressor", ("tree", _Q, _Q, _ROWS), parallel=True),
    Export(_REG, "gravity_regressor", ("tree", _Q, _ROWS), parallel=True),
    Export(_REG, "gravity_momentum_regressor", ("tree", _Q, _Q, _ROWS, _ROWS), parallel=True),
    Export(
        _REG,
        "gravity_momentum_columns",
        ("tree", _Q, _Q, _IDX, _IDX, "f8[:]", _ROWS, _ROWS),
        parallel=True,
    ),
    Export(_REG, "torque_regressor", ("tree", _Q, _Q, _Q, _Q, "b1", _ROWS), parallel=True),
    Export(_REG, "momentum_torque_regressor", ("tree", _Q, _Q, _ROWS, _ROWS), parallel=True),
)

BY_NAME: dict[str, Export] = {export.name: export for export in EXPORTS}


class ArraySpec(NamedTuple):
    """A parsed array spec: numpy dtype code, number of dimensions, written by the kernel."""

    dtype: str
    ndim: int
    output: bool


def parse(spec: str) -> ArraySpec | str:
    """An :class:`ArraySpec` for an array spec; the spec itself (``"i8"``, ``"b1"``, ``"tree"``)
    for the others."""
    if "[" not in spec:
        return spec
    output = spec.endswith("!")
    dtype, _, dims = spec.rstrip("!").partition("[")
    return ArraySpec(dtype, dims.count(":"), output)


def returned(export: Export) -> tuple[str, ...]:
    """The specs of what ``export`` returns (empty for ``"void"``)."""
    if export.returns == "void":
        return ()
    inner = export.returns.strip()[1:-1]
    specs, depth, start = [], 0, 0
    for i, char in enumerate(inner):
        depth += char == "["
        depth -= char == "]"
        if char == "," and depth == 0:
            specs.append(inner[start:i].strip())
            start = i + 1
    return (*specs, inner[start:].strip())

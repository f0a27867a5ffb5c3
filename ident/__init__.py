"""ident: inertial parameter identification of fixed-base robots from the base reaction wrench.

The library is pure numerics and file formats; the HTTP service lives in the separate
``ident_service`` package (the repository's ``service/`` folder), which depends on this one and
never the other way round.

The Python API, with the command line's words as keyword arguments (:mod:`ident.api`)::

    import ident

    logs = ident.datasets_dir() / "logs"
    est = ident.identify(logs / "planar3_excitation.mcap", "planar3", filter="butter:4:10")
    est.to_frame()                                   # a pandas DataFrame of the parameters
    table = ident.feedforward(est, "planar3", "paper")

- :func:`load_robot`, :func:`read_log`, :func:`datasets_dir`;
- :func:`identify` ``(logs, robot, **words)``, :func:`predict` ``(estimate, robot, log)``,
  :func:`feedforward` ``(estimate, robot, trajectory)``, :func:`export_urdf`
  ``(estimate, robot)``;
- :class:`Estimate`, :class:`Log`, :class:`Robot`.

The names are imported on first use (:pep:`562`): ``import ident`` loads no numerics.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from ident._version import __version__ as __version__

_HOME: dict[str, str] = {
    "Estimate": "ident.estimation.estimate",
    "Log": "ident.ingest.log",
    "Robot": "ident.robot.description",
    "datasets_dir": "ident.robot.loader",
    "export_urdf": "ident.api",
    "feedforward": "ident.feedforward",  # the package, callable: the function too
    "identify": "ident.api",
    "load_robot": "ident.robot.loader",
    "predict": "ident.api",
    "read_log": "ident.ingest.dispatch",
}
__all__ = [
    "Estimate",
    "Log",
    "Robot",
    "__version__",
    "datasets_dir",
    "export_urdf",
    "feedforward",
    "identify",
    "load_robot",
    "predict",
    "read_log",
]


def __getattr__(name: str) -> Any:
    # the submodules (ident.robot, ...) are attributes once imported; these names on first use
    try:
        module = _HOME[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    imported = import_module(module)
    value = imported if module == f"{__name__}.{name}" else getattr(imported, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})

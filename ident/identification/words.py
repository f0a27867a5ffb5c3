"""The user's words for regressor rows: the one home of the row forms and the default filter.

The CLI (``--filter``, ``--zero-phase``), the HTTP API (``form``, ``filter``) and the
websocket's first message (``filter``) all say how rows are formed with these words, and
:meth:`ident.identification.RowSpec.parse` reads them. This module imports nothing heavy, so
the CLI and the service can show the words and the default in their help and schemas.
"""

from __future__ import annotations

FILTERED = "filtered"
ZERO_PHASE = "zero-phase"
ACCEL = "accel"
FORMS: tuple[str, ...] = (FILTERED, ZERO_PHASE, ACCEL)
"""Row forms: causal filtered (no accelerations), zero-phase filtered, the log's accelerations."""

ACCEL_WORDS: tuple[str, ...] = (ACCEL, "acceleration", "none")
"""Filter words meaning "no filter: use the log's accelerations" (case-insensitive)."""

DEFAULT_FILTER = "butter:4:5"
"""The row filter when none is given: a 4th-order Butterworth low-pass at 5 Hz."""

FILTER_PATTERN = rf"^([a-z-]+(:[0-9.eE+-]+){{1,2}}|{'|'.join(ACCEL_WORDS)})$"
"""What a filter text looks like (``butter:ORDER:HZ``, ``first:LAMBDA``, or an accel word)."""


def means_accelerations(filter: str | None) -> bool:
    """Whether a filter text asks for the log's accelerations instead of a filter."""
    return filter is not None and filter.strip().lower() in ACCEL_WORDS


GRAVITY = "gravity"
"""The static model: the base wrench of static postures, gravity only."""
DEFAULT_STATIC_THRESHOLD = 0.01
"""Speed below which a sample is static (``--static-threshold``): every ``|dq_j|`` under it,
rad/s (m/s for prismatic joints)."""

FRICTION_TERMS: tuple[str, ...] = ("viscous", "coulomb", "offset")
"""Words of ``--friction`` (comma-separated, any subset)."""
TANH_EPS = 0.01
"""Default velocity scale of the smooth Coulomb shape ``tanh(dq / eps)``, rad/s."""
DAHL_XC = 0.002
"""Default Dahl displacement ``xc``, rad (chosen on the Panda log's training part)."""

RESAMPLE_NONE = "none"
RESAMPLE_MEDIAN = "median"
RESAMPLINGS: tuple[str, ...] = (RESAMPLE_NONE, RESAMPLE_MEDIAN)
"""Words of ``--resample``: the stamps as they are (the filtered forms need them uniform), or
every segment interpolated linearly onto a uniform grid at the log's median step."""
DEFAULT_MAX_GAP_STEPS = 5.0
"""A step longer than this many median steps splits a log into segments (``--max-gap``
default; the readers split at the same multiple of each stream's median period)."""
DEFAULT_RESAMPLE = RESAMPLE_NONE
"""``--resample`` when not given."""

METHOD_NAMES: tuple[str, ...] = ("ols", "wls", "constrained", "gradient", "rls", "kalman")
"""Names of the estimation methods, in the order of
:data:`~ident.identification.methods.METHODS` (a test keeps the two equal); here so that the
CLI's and the service's choices need not import the estimators."""
STREAM_METHODS: tuple[str, ...] = tuple(m for m in METHOD_NAMES if m != "constrained")
"""The methods of the websocket (a cvxpy solve per report is batch only)."""
DEFAULT_METHOD = "wls"
"""The method when none is given, in every front end: two-step weighted least squares. Each
row group (measured axis, joint torque) is weighted by its own residual variance, so a noisy
axis does not swamp a clean one; with equal noise it gives the OLS estimate (the table in
docs/workflows.md, "Which method")."""

MODEL_NAMES: tuple[str, ...] = ("wrench", "torque", "combined", GRAVITY)
"""Words of ``--model`` (:data:`ident.baseparams.ALL_MODELS`; a test keeps the two equal)."""
DEFAULT_MODEL = "wrench"
"""The row groups when none is given: the base wrench on the measured axes."""
DEFAULT_FRICTION: str | None = None
"""``--friction`` when not given (None: no friction terms)."""
DEFAULT_ARMATURE = False
"""``--armature`` when not given."""

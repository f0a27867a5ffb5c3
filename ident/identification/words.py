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

FRICTION_TERMS: tuple[str, ...] = ("viscous", "coulomb", "stribeck", "offset")
"""Words of ``--friction`` (comma-separated, any subset)."""
STRIBECK_SPEED = 0.05
"""Default Stribeck speed ``vs`` of ``stribeck`` (``stribeck:VS``), rad/s: the extra
friction at low speed ``fs tanh(dq / eps) exp(-(dq / vs)^2)`` has fallen to 1/e at it."""
TANH_EPS = 0.01
"""Default velocity scale of the smooth Coulomb shape ``tanh(dq / eps)``, rad/s."""
DAHL_XC = 0.002
"""Default Dahl displacement ``xc``, rad (chosen on the Panda log's training part)."""

RESAMPLE_AUTO = "auto"
RESAMPLE_NONE = "none"
RESAMPLE_MEDIAN = "median"
RESAMPLINGS: tuple[str, ...] = (RESAMPLE_AUTO, RESAMPLE_NONE, RESAMPLE_MEDIAN)
"""Words of ``--resample``: ``auto``, the segments whose stamps are irregular (when the rows
are filtered, which needs them uniform) interpolated linearly onto a uniform grid at the log's
median step, the others as they are; ``none``, the stamps as they are (irregular stamps are
refused by the filtered forms); ``median``, every irregular segment put on that grid."""
RESAMPLE_GAP_CYCLES = 0.1
"""When a segment is resampled (``auto``, ``median``) and ``--max-gap`` is not given, a step
up to this fraction of the row filter's corner period (20 ms at 5 Hz; never less than
:data:`DEFAULT_MAX_GAP_STEPS` median steps) is interpolated over instead of splitting the log:
linear interpolation over it is off by at most 5 % of a motion at the corner frequency, and a
split costs a filter start-up trim (1.7 s at 5 Hz). Longer steps split."""
DEFAULT_MAX_GAP_STEPS = 5.0
"""A step longer than this many median steps splits a log into segments (``--max-gap``
default; the readers split at the same multiple of each stream's median period)."""
DEFAULT_RESAMPLE = RESAMPLE_AUTO
"""``--resample`` when not given: irregular stamps of filtered rows resampled (and said so in
the estimate's data summary); ``--resample none`` refuses them."""

METHOD_NAMES: tuple[str, ...] = ("ols", "wls", "constrained", "irls", "gradient", "rls", "kalman")
"""Names of the estimation methods, in the order of
:data:`~ident.identification.methods.METHODS` (a test keeps the two equal); here so that the
CLI's and the service's choices need not import the estimators."""
BATCH_ONLY: tuple[str, ...] = ("constrained", "irls")
"""Methods a stream cannot run: a cvxpy solve per report, passes over all the rows."""
STREAM_METHODS: tuple[str, ...] = tuple(m for m in METHOD_NAMES if m not in BATCH_ONLY)
"""The methods of the websocket."""
DEFAULT_METHOD = "wls"
"""The method when none is given, in every front end: two-step weighted least squares. Each
row group (measured axis, joint torque) is weighted by its own residual variance, so a noisy
axis does not swamp a clean one; with equal noise it gives the OLS estimate (the table in
docs/workflows.md, "Which method")."""

MODEL_NAMES: tuple[str, ...] = ("wrench", "torque", "combined", GRAVITY)
"""Words of ``--model`` (:data:`ident.baseparams.ALL_MODELS`; a test keeps the two equal)."""
DEFAULT_MODEL = "wrench"
"""The row groups when none is given: the base wrench on the measured axes."""
TORQUE_MODELS: tuple[str, ...] = ("torque", "combined")
"""The models with joint-torque rows, which see joint friction and armature."""
NO_FRICTION = "none"
"""``--friction none``: no friction terms (also of the torque and combined models)."""
DEFAULT_FRICTION = f"viscous,coulomb:dahl:{DAHL_XC:g},offset"
"""``--friction`` of the torque and combined models when not given (the wrench and gravity
models: none, the base does not see joint friction): viscous, Coulomb with Dahl's shape at
``xc`` = :data:`DAHL_XC`, and an offset per joint; measured best on the held-out part of the
real Panda log (docs/realdata.md, "Defaults")."""
DEFAULT_ARMATURE = True
"""``--armature`` of the torque and combined models when not given (the wrench and gravity
models: off); ``--no-armature`` turns it off."""
SELECT_CV = "cv"
SELECT_NONE = "none"
SELECTIONS: tuple[str, ...] = (SELECT_CV, SELECT_NONE)
"""Words of ``--select``: ``cv``, the options of the torque and combined models left at their
defaults (the friction's shape and offset, the armature, the default filter's corner) chosen
by cross-validation over contiguous time blocks of the training logs
(:mod:`ident.identification.selection`); ``none``, the options as they are."""
DEFAULT_SELECT = SELECT_CV
"""``--select`` when not given: cross-validation (it changes nothing for the wrench and
gravity models, whose rows have no joint side)."""
DEFAULT_DERIVATIVE_WINDOW = 0.1
"""``ident predict --derivative-window``: seconds spanned by the local quadratic fits that
differentiate ``dq`` when a log has no accelerations (gain 0.707 at about 5.8 Hz, near the
row filter's 5 Hz corner; measured best on the held-out part of the real Panda log)."""


def model_friction(model: str, friction: str | None = None) -> str | None:
    """The friction words of ``model`` for ``--friction`` (None: the model's default, see
    :data:`DEFAULT_FRICTION`; ``none`` or an empty text: no friction)."""
    if friction is None:
        return DEFAULT_FRICTION if model in TORQUE_MODELS else None
    text = friction.strip()
    return None if not text or text.lower() == NO_FRICTION else text


def model_armature(model: str, armature: bool | None = None) -> bool:
    """``--armature`` of ``model`` (None: the model's default, see :data:`DEFAULT_ARMATURE`)."""
    if armature is None:
        return DEFAULT_ARMATURE and model in TORQUE_MODELS
    return bool(armature)

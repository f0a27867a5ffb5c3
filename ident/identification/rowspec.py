"""How a log becomes regressor rows: :class:`RowSpec`, parsed once from the user's words.

- ``form=filtered`` (default): the causal acceleration-free form
  ``L[F] = (L[G] - L[dH/dt]) pi`` with a fourth-order derivative of ``H``
  (:mod:`ident.filtering.central`; the identity holds to ``(omega dt)^4``), streamed with the
  filter state carried between chunks, memory flat in N; the start-up transient is trimmed.
- ``form=zero-phase``: the same filtered forward and backward (no phase lag), one segment at
  a time (memory proportional to the longest segment).
- ``form=accel``: ``F = W(q, dq, ddq) pi`` with the log's accelerations.

The model picks the row groups: ``"wrench"`` (the measured axes), ``"torque"`` (one group per
joint, needs ``tau``) or ``"combined"`` (both stacked). The ``"gravity"`` model takes the
static samples only (every ``|dq_j|`` below ``static_threshold``) and their rows are the
static base wrench ``F = G(q) pi`` on the measured axes: no filter, no accelerations, the
form is not used. The filtered forms of the torque rows
use the generalized momentum, ``L[tau] = L[B + dP/dt] pi``
(:func:`ident.filtering.central_torque_rows`), so no model needs accelerations.

Examples
--------
>>> RowSpec.parse(filter="none", model="torque").uses_accelerations
True
>>> RowSpec.parse(model="combined").uses_accelerations
False
>>> RowSpec.parse("first:30", zero_phase=True).form
'zero-phase'
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ident.baseparams import ALL_MODELS
from ident.errors import InputError
from ident.filtering import (
    DELAY,
    Butterworth,
    FilterSpec,
    design,
    impulse_response,
    parse_filter,
    transient_samples,
)
from ident.identification.jointside import JointSide
from ident.identification.words import (
    ACCEL,
    DEFAULT_FILTER,
    DEFAULT_MAX_GAP_STEPS,
    DEFAULT_RESAMPLE,
    DEFAULT_STATIC_THRESHOLD,
    FILTERED,
    FORMS,
    GRAVITY,
    RESAMPLE_AUTO,
    RESAMPLE_GAP_CYCLES,
    RESAMPLE_MEDIAN,
    RESAMPLE_NONE,
    RESAMPLINGS,
    ZERO_PHASE,
    means_accelerations,
    model_armature,
    model_friction,
)
from ident.robot import Robot

TRIM_DECADES = 9.0
"""The default trim of the filtered forms: the filter's start-up transient, decayed by
``10**-TRIM_DECADES`` (1.73 s for ``butter:4:5``)."""


@dataclass(frozen=True)
class RowSpec:
    """How to turn a log into regressor rows.

    The fields are taken as they are (``friction=None``: no friction, ``armature=False``,
    ``resample="none"``); :meth:`parse` reads the words of the front ends and gives their
    defaults (the torque and combined models' friction and armature, ``resample="auto"``).

    Parameters
    ----------
    form : str
        One of :data:`~ident.identification.words.FORMS` (``filtered``, ``zero-phase``,
        ``accel``).
    filter : str
        Filter text for :func:`ident.filtering.parse_filter` (``butter:ORDER:HZ`` or
        ``first:LAMBDA``); unused by ``accel``.
    model : {"wrench", "torque", "combined", "gravity"}
    bias : bool
        Estimate a constant sensor bias per measured axis.
    trim : float or None
        Seconds dropped at the start of every segment (default: the filter's start-up
        transient, 9 decades, for the filtered forms; 0 for ``accel``).
    chunk_size : int
        Samples per chunk.
    friction : str or None
        Joint friction terms of the torque rows, ``--friction`` words
        (:class:`~ident.identification.jointside.JointSide`): any of ``viscous``, ``coulomb``
        (``coulomb:tanh:EPS`` or ``coulomb:dahl:XC``), ``offset``, comma-separated; None or
        ``none``: no friction.
    armature : bool
        Estimate each joint's rotor inertia ``Ia<j>`` (torque and combined models).
    resample : {"auto", "none", "median"}
        ``"median"``: segments with irregular stamps go onto a uniform grid at the log's
        median step by linear interpolation, stale rows dropped
        (:mod:`~ident.identification.segments`); ``"auto"``: the same when the rows are
        filtered (which needs uniform stamps), the stamps as they are otherwise; ``"none"``:
        stamps as they are.
    max_gap : float or None
        A step longer than this, s, splits the log into segments, each filtered on its own
        (default: :data:`~ident.identification.words.DEFAULT_MAX_GAP_STEPS` median steps; when
        resampling, :meth:`gap_limit`).
    static_threshold : float
        The gravity model's static samples: every ``|dq_j|`` below it, rad/s (m/s).
    defaulted : frozenset of str
        Which of ``filter``, ``friction``, ``armature`` :meth:`parse` took from the defaults
        (not given): those a model selection may choose
        (:mod:`~ident.identification.selection`); empty for a spec built field by field.
    """

    form: str = FILTERED
    filter: str = DEFAULT_FILTER
    model: str = "wrench"
    bias: bool = False
    trim: float | None = None
    chunk_size: int = 4096
    friction: str | None = None
    armature: bool = False
    resample: str = RESAMPLE_NONE
    max_gap: float | None = None
    static_threshold: float = DEFAULT_STATIC_THRESHOLD
    defaulted: frozenset[str] = field(default=frozenset(), compare=False)
    _spec: FilterSpec = field(default=Butterworth(), repr=False, compare=False)
    _joint: JointSide = field(default=JointSide(), repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.form not in FORMS:
            raise InputError(f"row form must be one of {FORMS}, got {self.form!r}")
        if self.model not in ALL_MODELS:
            raise InputError(f"model must be one of {ALL_MODELS}, got {self.model!r}")
        if not self.static_threshold > 0:
            raise InputError(f"static_threshold must be > 0 rad/s, got {self.static_threshold!r}")
        if self.chunk_size < 1:
            raise InputError(f"chunk_size must be >= 1, got {self.chunk_size}")
        if self.trim is not None and not self.trim >= 0:
            raise InputError(f"trim must be >= 0 s, got {self.trim!r}")
        if self.resample not in RESAMPLINGS:
            raise InputError(f"resample must be one of {RESAMPLINGS}, got {self.resample!r}")
        if self.max_gap is not None and not _positive(self.max_gap):
            raise InputError(f"max_gap must be a positive number of seconds, got {self.max_gap!r}")
        object.__setattr__(self, "_spec", parse_filter(self.filter))
        joint = JointSide.parse(self.friction, self.armature)
        if self.model in ("wrench", GRAVITY) and not joint.empty:
            raise InputError(
                "friction and armature are joint-side parameters: the base wrench does not see "
                "them; use --model torque or combined"
            )
        object.__setattr__(self, "_joint", joint)

    @classmethod
    def parse(
        cls,
        filter: str | None = None,
        *,
        zero_phase: bool = False,
        model: str = "wrench",
        bias: bool = False,
        trim: float | None = None,
        form: str | None = None,
        friction: str | None = None,
        armature: bool | None = None,
        resample: str | None = None,
        max_gap: float | None = None,
        static_threshold: float | None = None,
    ) -> RowSpec:
        """The row spec from the words of the CLI, the HTTP API or the websocket.

        Parameters
        ----------
        filter : str, optional
            A filter (``butter:ORDER:HZ``, ``first:LAMBDA``; default
            :data:`~ident.identification.words.DEFAULT_FILTER`) for acceleration-free rows, or
            one of :data:`~ident.identification.words.ACCEL_WORDS` (``accel``,
            ``acceleration``, ``none``) for the log's accelerations.
        zero_phase : bool
            Filter forward and backward (``--zero-phase``).
        model : {"wrench", "torque", "combined"}
        bias : bool
        trim : float, optional
            Seconds dropped at each segment start (default: the filter's transient).
        form : str, optional
            The form by name (the HTTP API's ``form``); an accelerations word in ``filter``
            wins over it.
        friction : str, optional
            ``--friction`` words (``viscous,coulomb:tanh:0.05,offset``; ``none``: no
            friction). Default: the model's,
            :data:`~ident.identification.words.DEFAULT_FRICTION` for the torque and combined
            models, none for the others.
        armature : bool, optional
            ``--armature`` / ``--no-armature``. Default: the model's,
            :data:`~ident.identification.words.DEFAULT_ARMATURE` for the torque and combined
            models, off for the others.
        resample : {"auto", "none", "median"}, optional
            ``--resample`` (default :data:`~ident.identification.words.DEFAULT_RESAMPLE`).
        max_gap : float, optional
            ``--max-gap`` seconds (default: a multiple of the median step).
        static_threshold : float, optional
            ``--static-threshold``, rad/s (default
            :data:`~ident.identification.words.DEFAULT_STATIC_THRESHOLD`).

        Raises
        ------
        InputError
            On an unknown form, model, filter text or resampling, or friction asked of the
            wrench model.
        """
        if form is not None and form not in FORMS:
            raise InputError(f"row form must be one of {FORMS}, got {form!r}")
        if means_accelerations(filter) or form == ACCEL:
            form = ACCEL
            filter = filter if filter and not means_accelerations(filter) else None
        elif zero_phase or form == ZERO_PHASE:
            form = ZERO_PHASE
        else:
            form = form or FILTERED
        threshold = DEFAULT_STATIC_THRESHOLD if static_threshold is None else static_threshold
        given = {"filter": filter, "friction": friction, "armature": armature}
        defaulted = frozenset(name for name, value in given.items() if value is None)
        return cls(form=form, filter=filter or DEFAULT_FILTER, model=model, bias=bias, trim=trim,
                   friction=model_friction(model, friction),
                   armature=model_armature(model, armature),
                   resample=(resample or DEFAULT_RESAMPLE).strip().lower(),
                   max_gap=max_gap, static_threshold=float(threshold),
                   defaulted=defaulted)  # fmt: skip

    @property
    def spec(self) -> FilterSpec:
        """The parsed filter."""
        return self._spec

    @property
    def joint_side(self) -> JointSide:
        """The parsed friction and armature choice."""
        return self._joint

    @property
    def static(self) -> bool:
        """Whether the rows are the gravity model's static rows (no filter, no accelerations)."""
        return self.model == GRAVITY

    @property
    def has_wrench(self) -> bool:
        """Whether the rows hold base-wrench groups (every model but ``torque``)."""
        return self.model != "torque"

    @property
    def has_torque(self) -> bool:
        """Whether the rows hold joint-torque groups (``torque``, ``combined``)."""
        return self.model in ("torque", "combined")

    @property
    def uses_accelerations(self) -> bool:
        """Whether the rows need the log's accelerations (form ``accel``)."""
        return self.form == ACCEL and not self.static

    @property
    def filtered(self) -> bool:
        """Whether the rows are filtered (and need uniformly spaced samples)."""
        return not (self.uses_accelerations or self.static)

    @property
    def resamples(self) -> bool:
        """Whether segments with irregular stamps are resampled (``median``; ``auto`` when the
        rows are filtered; never for the gravity model's static rows)."""
        if self.static or self.resample == RESAMPLE_NONE:
            return False
        return self.resample == RESAMPLE_MEDIAN or (
            self.resample == RESAMPLE_AUTO and self.filtered
        )

    def gap_limit(self, dt: float) -> float:
        """The longest step, s, that does not split a log of median step ``dt``.

        ``max_gap`` when given; otherwise
        :data:`~ident.identification.words.DEFAULT_MAX_GAP_STEPS` median steps, or, when the
        segments are resampled (:attr:`resamples`), up to
        :data:`~ident.identification.words.RESAMPLE_GAP_CYCLES` of the filter's corner period
        (20 ms at 5 Hz) if that is longer: a short drop of samples is interpolated over.
        """
        if self.max_gap is not None:
            return float(self.max_gap)
        steps = DEFAULT_MAX_GAP_STEPS * dt
        if not self.resamples or not self.filtered:
            return steps
        return max(steps, RESAMPLE_GAP_CYCLES / self.spec.corner_hz())

    @property
    def filter_text(self) -> str | None:
        """The filter text, or None when the rows are not filtered."""
        return self.filter if self.filtered else None

    def delay(self, dt: float | None) -> float:
        """How late the rows are, s (the derivative's two samples for the filtered forms)."""
        return DELAY * dt if self.filtered else 0.0

    def trim_time(self) -> float:
        """Seconds dropped at the start of each segment: ``trim``, or the filter's start-up
        transient (9 decades) for the filtered forms, 0 for ``accel`` and the static rows.

        :meth:`trim_samples` at a step ``dt`` is at least ``trim_time() / dt - 0.5``.
        """
        if self.trim is not None:
            return float(self.trim)
        if not self.filtered:
            return 0.0
        _, poles, _ = self.spec.analog_zpk()
        return TRIM_DECADES * float(np.log(10.0)) / float(np.min(np.abs(np.real(poles))))

    def trim_samples(self, dt: float | None) -> int:
        """Samples dropped at the start of each segment (``dt`` in s; None for ``accel``)."""
        if self.trim is not None:
            return round(self.trim / dt) if dt else 0
        if not self.filtered:
            return 0
        return transient_samples(self.spec, dt, decades=TRIM_DECADES) + 2 * DELAY

    def group_names(self, robot: Robot) -> tuple[str, ...]:
        """Names of the row groups: measured axes and/or ``tau_<joint>``."""
        axes = robot.sensor.axes if self.has_wrench else ()
        joints = tuple(f"tau_{j}" for j in robot.joint_names) if self.has_torque else ()
        return tuple(axes) + joints

    def n_bias(self, robot: Robot) -> int:
        """Number of sensor-bias columns (one per measured axis when ``bias``)."""
        return len(robot.sensor.axes) if self.bias and self.has_wrench else 0

    def noise_inflation(self, dt: float) -> float:
        """Variance factor of white measurement noise after the row filter (1 for accel).

        The filtered noise ``h * e`` has long-run variance ``(sum h)^2 sigma^2`` but sample
        variance ``sum(h^2) sigma^2``; for regressors that vary slowly against the filter the
        estimate's variance is the white-noise formula times ``(sum h)^2 / sum(h^2)``.
        """
        if not self.filtered:
            return 1.0
        pair = design(self.spec, dt)
        n = max(4 * transient_samples(self.spec, dt, decades=8.0), 16)
        h = impulse_response(pair.sos_l, n)
        if self.form == ZERO_PHASE:
            spectrum = np.fft.rfft(h, 2 * h.size)  # h * reversed h by FFT: n is up to 10^6
            h = np.fft.irfft(spectrum * spectrum.conj(), 2 * h.size)
        return float(h.sum() ** 2 / (h @ h))


def _positive(value: object) -> bool:
    """Whether ``value`` is a finite number > 0."""
    return isinstance(value, int | float) and bool(np.isfinite(value)) and value > 0

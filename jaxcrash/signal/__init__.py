"""Signal layer: conditioning and measurement of sampled crash-test channels.

``filters`` (CFC filters after SAE J211-1 and ISO 6487, bias removal, resampling,
integration) and ``metrics`` (ΔV, crush, restitution, centroid, OLC, …) are pure JAX on arrays
and import only ``jaxcrash.models`` helpers; ``plausibility`` says which of a pulse's
quantities its input leaves meaningless; ``pulses`` applies them to the readers' records
(``jaxcrash.io``), which never import this layer. Bad settings and arrays raise
:class:`SignalError` (a ValueError) whose ``kind`` is a :class:`SignalKind`; each module's
docstring says where its checks run (in Python before tracing, or under ``checkify``).
"""

from .errors import SignalError, SignalKind
from .filters import (
    CFC_CLASSES,
    DESIGN_FACTOR,
    PADDING_MODES,
    cfc_coefficients,
    cfc_filter,
    cumulative_integral,
    default_pad_samples,
    minimum_samples,
    remove_bias,
    resample,
)
from .metrics import METRIC_UNITS, detect_time_zero, kinematics, olc, pulse_metrics
from .plausibility import PulseCheck, pulse_check, violations
from .pulses import (
    BarrierForce,
    Pulse,
    barrier_force,
    barrier_traces,
    combine_traces,
    condition,
    force_crush,
    measure,
)

__all__ = [
    "CFC_CLASSES",
    "DESIGN_FACTOR",
    "METRIC_UNITS",
    "PADDING_MODES",
    "BarrierForce",
    "Pulse",
    "PulseCheck",
    "SignalError",
    "SignalKind",
    "barrier_force",
    "barrier_traces",
    "cfc_coefficients",
    "cfc_filter",
    "combine_traces",
    "condition",
    "cumulative_integral",
    "default_pad_samples",
    "detect_time_zero",
    "force_crush",
    "kinematics",
    "measure",
    "minimum_samples",
    "olc",
    "pulse_check",
    "pulse_metrics",
    "remove_bias",
    "resample",
    "violations",
]

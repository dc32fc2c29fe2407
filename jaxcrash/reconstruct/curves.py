"""Reconstruction layer: a vehicle's force–crush curve from a load-cell barrier test, for the
direct integration of §3.3 (``jaxcrash.models.forcecrush``).

The barrier's load cells give the force F(t) on the vehicle, and the vehicle's accelerometers,
integrated twice, its crush x(t) (``jaxcrash.signal.force_crush``); their compression branch
is the curve, and the test's measured restitution its straight unloading. (The model layer
reads no tests, so this lives here rather than in ``forcecrush`` itself.)
"""

from __future__ import annotations

from collections.abc import Sequence

from ..io import Test
from ..models import forcecrush
from ..signal import condition
from ..signal.pulses import barrier_force, force_crush
from .errors import ReconstructionError, ReconstructionKind

__all__ = ["from_barrier_test"]


def from_barrier_test(
    test: Test, channels: Sequence[int], *, cfc: int | None = 60, knots: int = 25
) -> tuple[forcecrush.Curve, dict[str, float]]:
    """The curve of a load-cell barrier test (module docstring).

    Args:
        test: the test.
        channels: the vehicle's X accelerometer curves to average (e.g. 93 and 94, the rear
            seat crossmembers of NHTSA's frontal tests).
        cfc: the filter class for the pulse and the barrier force.
        knots: the curve's knots (``forcecrush.from_force_crush``).

    Returns:
        (the Curve, the measured pulse's metrics: X, t_X, ΔV, ε, …, SI).

    Raises:
        ReconstructionError: a test without barrier load cells (``ReconstructionKind.STIFFNESS``).
        DataError: channels that cannot be read or conditioned.
    """
    pulse = condition([test.trace(curve) for curve in channels], cfc=cfc)
    barrier = barrier_force(test, cfc=cfc)
    if barrier is None:
        raise ReconstructionError(
            f"test {test.test_id} has no barrier load cells: its force–crush curve is not measured",
            ReconstructionKind.STIFFNESS,
        )
    crush, force = force_crush(pulse, barrier)
    restitution = pulse.metrics["restitution"]
    params = forcecrush.from_force_crush(crush, force, knots=knots, restitution=restitution)
    return params, dict(pulse.metrics)

"""Pair layer, measured: the two vehicles of a vehicle-to-vehicle test in one frame, and the
pair's numbers from their records (what ``jaxcrash pulse`` reports for two vehicles' channels).

Frame: the line of vehicle 1's travel, +x forward, as its own longitudinal axis. Each vehicle's
X channel is read in its own vehicle's axes (SAE J211; the EV5 codes XG and XL both name the
vehicle's X: XG its axes at time zero, XL a component's, taken here as aligned with it).
Vehicle 2's longitudinal axis makes the heading h with vehicle 1's; its X channel and its speed
are projected onto the line by cos h. The heading comes, first found, from the user, from the
header's impact angle (EV5 IMPANG, ISO-MME "impact angle": the direction of the impact on the
vehicles, 0° frontal, 180° rear, so h = 180° − IMPANG: head-on 180°, struck from behind 0°), or
from the records themselves: opposite axes (180°) where both pulses act the same way in their
own axes (both pushed backward: head-on), the same axis (0°) where they act opposite ways (one
pushed forward: rear-end). Which one was used is part of the result, and a header the records
contradict is noted. Only near-collinear impacts are measured (h within 45° of 0° or 180°): in a
side impact the pair's line is not vehicle 2's X axis.

Pair quantities (SI, vehicle 1's frame): closing speed V_R = |v1(0) − v2(0)| and the sense s of
the approach (+1 where vehicle 1 runs into vehicle 2 along +x, −1 where vehicle 2 runs into
vehicle 1); each ΔV and the relative velocity change; the mutual dynamic crush, the largest
α = s·(x1 − x2) after first contact; the time of common velocity (α̇ = 0); the pair's
restitution −α̇(t_end)/V_R at the later of the two pulse ends; and the momentum residual
(m1·ΔV1 + m2·ΔV2)/(m1·|ΔV1|), a data-quality figure (0 for records that keep momentum). Where
a quantity has no meaning (the vehicles never reach a common velocity, a restitution outside
[0, 1], a missing mass) it is NaN and ``notes`` says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..io import DataError
from ..signal import Pulse

__all__ = ["MeasuredPair", "measure"]

#: Two records' sample rates must agree to this relative tolerance to share one time base.
RATE_TOLERANCE = 1e-6
#: ε may leave [0, 1] by this much before it is undefined (integration of two records).
RESTITUTION_TOLERANCE = 0.01
#: The largest angle (deg) between vehicle 2's axis and the pair's line that is projected.
MAX_OBLIQUITY_DEG = 45.0
#: The header's closing speed and the records' may differ by this fraction before a note.
CLOSING_SPEED_TOLERANCE = 0.05


@dataclass(frozen=True)
class MeasuredPair:
    """The pair of a two-vehicle test: the frame (``heading_deg`` of vehicle 2's axis from
    vehicle 1's, and ``heading_source``: ``"given"`` or ``"records"``), the pair quantities (SI,
    NaN where undefined) and the ``notes`` on what is undefined and why (or where the header and
    the records disagree). ``time_s`` and
    ``relative_displacement_m`` are α(t) = s·(x1 − x2) on vehicle 1's times (the test's clock
    aligns the two records); ``velocity_2_mps`` and ``accel_2_mps2`` are vehicle 2's velocity
    and acceleration in vehicle 1's frame (NaN outside its record)."""

    heading_deg: float
    heading_source: str
    closing_speed_mps: float
    sense: float
    delta_v_1_mps: float
    delta_v_2_mps: float
    relative_delta_v_mps: float
    mutual_crush_m: float
    t_common_velocity_s: float
    restitution: float
    momentum_residual: float
    notes: tuple[str, ...]
    time_s: np.ndarray
    velocity_2_mps: np.ndarray
    accel_2_mps2: np.ndarray
    relative_displacement_m: np.ndarray

    @property
    def convention(self) -> str:
        """The frame, in words, for reports."""
        source = {"given": "given", "header": "from the header's impact angle"}.get(
            self.heading_source, "inferred from the records"
        )
        return (
            f"vehicle 1's line of travel (+x forward); vehicle 2's axis at {self.heading_deg:g}° to it "
            f"({source}), its X channel and speed projected by cos {self.heading_deg:g}°"
        )


def _on_times(pulse: Pulse, record_times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` of ``pulse`` at the test's record times (the clock both vehicles share,
    before each pulse's own time zero), NaN outside its record."""
    return np.interp(record_times, pulse.time_s + pulse.time_zero_s, values, left=math.nan, right=math.nan)


def measure(
    first: Pulse,
    second: Pulse,
    *,
    heading_deg: float | None = None,
    impact_angle_deg: float | None = None,
    header_closing_speed_mps: float | None = None,
) -> MeasuredPair:
    """Both vehicles of a test in vehicle 1's frame, and the pair's numbers (module docstring).

    Args:
        first: vehicle 1's conditioned pulse (its own axes).
        second: vehicle 2's.
        heading_deg: vehicle 2's axis from vehicle 1's (deg); None: from the header, else the
            records.
        impact_angle_deg: the header's impact angle (deg; None where it gives none).
        header_closing_speed_mps: the header's closing speed, checked against the records'.

    Returns:
        The :class:`MeasuredPair`.

    Raises:
        DataError: the two records' sample rates differ, they share no time after first
            contact, or the impact is not near-collinear.
    """
    name = f"test {first.test_id}"
    if abs(first.sample_rate_hz - second.sample_rate_hz) > RATE_TOLERANCE * first.sample_rate_hz:
        raise DataError(
            name,
            f"vehicle 1 is sampled at {first.sample_rate_hz:g} Hz and vehicle 2 at "
            f"{second.sample_rate_hz:g} Hz: their records cannot share one time base",
        )
    notes: list[str] = []
    dv1_local, dv2_local = first.metrics["delta_v"], second.metrics["delta_v"]
    from_records = 180.0 if dv1_local * dv2_local > 0 else 0.0
    if heading_deg is not None:
        heading, source = float(heading_deg), "given"
    elif impact_angle_deg is not None and math.isfinite(impact_angle_deg):
        heading, source = (180.0 - float(impact_angle_deg)) % 360.0, "header"
    else:
        heading, source = from_records, "records"
    projection = math.cos(math.radians(heading))
    if abs(projection) < math.cos(math.radians(MAX_OBLIQUITY_DEG)):
        raise DataError(
            name,
            f"vehicle 2's axis is at {heading:g}° to vehicle 1's ({source}): not a near-collinear "
            f"impact (within {MAX_OBLIQUITY_DEG:g}° of head-on or rear-end), so its X channel is "
            "not along the pair's line; give --heading-deg if the header's angle is not the heading",
        )
    if source == "header" and (projection < 0) != (from_records == 180.0) and dv1_local * dv2_local != 0:
        notes.append(
            f"the header's impact angle says vehicle 2's axis is at {heading:g}° to vehicle 1's, but "
            f"the two pulses' signs say {from_records:g}°: check the channels' signs, or give "
            "--heading-deg"
        )

    t = first.time_s
    v1, x1 = first.velocity_mps, first.displacement_m
    clock = t + first.time_zero_s
    v2, x2, a2 = (
        projection * _on_times(second, clock, values)
        for values in (second.velocity_mps, second.displacement_m, second.accel_mps2)
    )
    after = (t >= 0.0) & np.isfinite(v2)
    if not after.any():
        raise DataError(name, "the two vehicles' records share no time after first contact")
    # The sense of the approach: +1 where vehicle 1 runs into vehicle 2 along +x, −1 where
    # vehicle 2 runs into vehicle 1 (struck from behind, or vehicle 1 at rest hit head-on
    # from −x); α and the closing rate are taken along it, so both grow in the compression.
    approach = first.impact_speed_mps - projection * second.impact_speed_mps
    sense = -1.0 if approach < 0.0 else 1.0
    closing = abs(approach)
    if (
        header_closing_speed_mps is not None
        and header_closing_speed_mps > 0
        and abs(closing - header_closing_speed_mps) > CLOSING_SPEED_TOLERANCE * header_closing_speed_mps
    ):
        notes.append(
            f"the header's closing speed {header_closing_speed_mps:.3g} m/s differs from the vehicles' "
            f"speeds in this frame ({closing:.3g} m/s): check the heading and the speeds"
        )
    dv1, dv2 = dv1_local, projection * dv2_local
    alpha, closing_rate = sense * (x1 - x2), sense * (v1 - v2)

    reached = after & (closing_rate <= 0.0)
    if closing == 0.0:
        notes.append("the vehicles do not close on each other (both speeds give V_R = 0 in this frame)")
        mutual, t_common, restitution = math.nan, math.nan, math.nan
    elif not reached.any():
        notes.append(
            "the vehicles never reach a common velocity in the records: no mutual crush or restitution"
        )
        mutual, t_common, restitution = math.nan, math.nan, math.nan
    else:
        i = int(np.argmax(reached))
        t_common = float(np.interp(0.0, closing_rate[[i, i - 1]], t[[i, i - 1]])) if i > 0 else float(t[i])
        mutual = float(np.nanmax(np.where(after, alpha, -np.inf)))
        t_end = max(first.metrics["t_end"], second.metrics["t_end"])
        restitution = -float(np.interp(t_end, t[after], closing_rate[after])) / closing
        if not -RESTITUTION_TOLERANCE <= restitution <= 1.0 + RESTITUTION_TOLERANCE:
            notes.append(
                f"the pair's restitution −α̇(t_end)/V_R = {restitution:.3g} is outside [0, 1]: undefined "
                "(check the heading, the speeds and the channels' signs)"
            )
            restitution = math.nan
    masses = (first.mass_kg, second.mass_kg)
    if None in masses or dv1 == 0.0:
        notes.append("a vehicle's mass is missing: no momentum residual")
        residual = math.nan
    else:
        m1, m2 = (float(m) for m in masses)  # type: ignore[arg-type]
        residual = (m1 * dv1 + m2 * dv2) / (m1 * abs(dv1))
    return MeasuredPair(
        heading_deg=heading,
        heading_source=source,
        closing_speed_mps=closing,
        sense=sense,
        delta_v_1_mps=dv1,
        delta_v_2_mps=dv2,
        relative_delta_v_mps=dv1 - dv2,
        mutual_crush_m=mutual,
        t_common_velocity_s=t_common,
        restitution=restitution,
        momentum_residual=residual,
        notes=tuple(notes),
        time_s=t,
        velocity_2_mps=v2,
        accel_2_mps2=a2,
        relative_displacement_m=alpha,
    )

"""Reconstruction layer: the impact from its evidence (crush, masses, stiffness, ΔV), the other
half of Chapter 3. :mod:`jaxcrash.reconstruct.pulses`: a pulse's P and T by the methods 1–3 of
§3.2. It builds on the models and the pair layer and never imports the app.
"""

from __future__ import annotations

from .pulses import Estimate, method_1, method_2, method_3, vehicle_pulses

__all__ = ["Estimate", "method_1", "method_2", "method_3", "vehicle_pulses"]

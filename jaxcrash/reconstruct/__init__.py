"""Reconstruction layer: the impact from its evidence (crush, masses, stiffness, ΔV), the other
half of Chapter 3. :mod:`jaxcrash.reconstruct.pulses`: a pulse's P and T by the methods 1–3 of
§3.2; :mod:`jaxcrash.reconstruct.energy`: crush → absorbed energy → EES, ETS and two vehicles'
closing speed and ΔVs. It builds on the models and the pair layer and never imports the app.
"""

from __future__ import annotations

from .errors import ReconstructionError, ReconstructionKind
from .pulses import Estimate, method_1, method_2, method_3, vehicle_pulses

__all__ = [
    "Estimate",
    "ReconstructionError",
    "ReconstructionKind",
    "method_1",
    "method_2",
    "method_3",
    "vehicle_pulses",
]

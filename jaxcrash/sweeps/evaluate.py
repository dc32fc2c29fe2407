"""Sweeps layer: a system evaluated at many points, vmapped in chunks and sharded over devices.

:func:`evaluate` maps the system's compiled, vmapped evaluation over the points in chunks of a
fixed size (:func:`jaxcrash.batching.map_chunked`: one compilation for any number of points).
With more than one device each chunk is laid out on a ``jax.sharding.NamedSharding`` of a
one-axis ``Mesh`` over all of them (:func:`batch_sharding`), so XLA runs a chunk's rows on every
device at once. After ``jax.distributed.initialize()`` the mesh spans every process's devices:
each process passes the same points (a design is deterministic), lays out its own rows, and
the results are gathered to every process.
"""

from __future__ import annotations

import math
from typing import Any

import jax
import numpy as np

from ..batching import map_chunked, wants_progress
from .systems import System

__all__ = ["batch_sharding", "evaluate"]

#: The mesh axis the points are split along.
BATCH_AXIS = "points"


def batch_sharding(devices: list[Any] | None = None) -> jax.sharding.NamedSharding:
    """Rows split over ``devices`` (default: all of them, every process's), along one mesh axis.

    Args:
        devices: the devices of the mesh.

    Returns:
        A NamedSharding whose first array axis is split over the mesh.
    """
    mesh = jax.sharding.Mesh(np.array(devices or jax.devices()), (BATCH_AXIS,))
    return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec(BATCH_AXIS))


def evaluate(
    system: System,
    points: np.ndarray,
    *,
    chunk_size: int | None = None,
    devices: list[Any] | None = None,
    progress: bool | None = None,
    label: str = "sweep",
) -> np.ndarray:
    """The system's outputs at each full input vector.

    Args:
        system: the system.
        points: (n, len(system.inputs)) full input vectors (:meth:`System.full_points`).
        chunk_size: points per compiled call (default: the system's ``chunk_size``; rounded up
            to a multiple of the device count).
        devices: the devices to shard over (default: all; one device runs unsharded).
        progress: draw a progress bar on stderr (default: on a terminal, for several chunks).
        label: the bar's label.

    Returns:
        (n, len(system.outputs)) float array; NaN where an output is undefined at that point.
    """
    points = np.asarray(points, dtype=np.float64)
    n = len(points)
    devices = list(devices or jax.devices())
    count = len(devices)
    chunk = max(1, min(int(chunk_size or system.chunk_size), n))
    chunk = count * math.ceil(chunk / count)
    target = batch_sharding(devices) if count > 1 else devices[0]
    fn = system.compiled_batch
    prepared = system.prepare(points)
    result = map_chunked(
        fn,
        prepared,
        chunk,
        devices=[target],
        in_flight=2,
        label=label,
        progress=wants_progress(progress, n > chunk),
    )
    return np.asarray(result, dtype=np.float64).reshape(n, len(system.outputs))

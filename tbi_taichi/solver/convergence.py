"""When the inter-history iteration has converged: measured where the checks read.

The iteration (method.md §5) stops an instance when the last iteration changed nothing the
checks read by more than the tolerance:

- the rail loads, per group of channels (vertical forces, lateral forces, moments), each
  against its own dynamic part Σ (F − F̄)² over the crossing. One norm over every channel with
  the static loads in it, as before, is dominated by the static vertical load: at 1e-4 it
  let the deck's lateral peaks still move by 2 % between iterations;
- the deck response at the output points (displacement and acceleration, each direction):
  max_n |Δu| / max_n |u|, the change of the very histories whose peaks are checked: the deck
  under the modal loads of this iteration's vehicle pass against the deck under the last
  iteration's (:func:`.interhistory.solve_batch`).

A group whose dynamic part is negligible (below 1e-9 of the RMS static vertical load, or of
the other direction's deck peak: a track on the girder axis with vertical irregularity only
has no lateral response at all) is measured against that floor instead, so that round-off
in a response that is not there cannot hold an instance back.
"""

from __future__ import annotations

import numpy as np

#: floor of a group's RMS dynamic part, relative to the RMS static vertical load (forces) or
#: to the larger direction's deck peak at that point (deck)
NEGLIGIBLE = 1e-9

#: residual components, in the order of :func:`residuals`' columns
RESIDUAL_NAMES = ("vertical force", "lateral force", "moment", "deck displacement", "deck acceleration")


def channel_group(rail_inputs: int, n_channels: int) -> np.ndarray:
    """Group of every rail-load channel, wheelset-major (0 vertical force, 1 lateral force,
    2 moment): 1 input a wheelset (z) in the vertical models; 4 in 3D (z, roll moment, y, yaw
    moment; :mod:`tbi_taichi.vehicle.model`)."""
    per_wheelset = np.array([0]) if rail_inputs == 1 else np.array([0, 2, 1, 2])
    return np.tile(per_wheelset, n_channels // rail_inputs).astype(np.int32)


def load_residuals(sums: np.ndarray, static_load: np.ndarray, n_steps: np.ndarray, rail_inputs: int) -> np.ndarray:
    """(n_inst, 3): RMS change of each channel group over the RMS of its dynamic part.

    ``sums``: (n_inst, 3 groups, 2) sums over the crossing and the group's channels of
    (F_k − F_{k−1})² and (F_k − F̄)² (:func:`channel_group`); ``static_load``: (n_channels,) F̄.
    A group a model does not have has no change and gives 0.
    """
    vertical = static_load[0 :: int(rail_inputs)]
    floor = (NEGLIGIBLE**2) * np.sum(vertical**2) * np.asarray(n_steps, float)  # (n_inst,)
    den = np.maximum(np.maximum(sums[:, :, 1], floor[:, None]), 1e-300)
    return np.sqrt(sums[:, :, 0] / den)


def deck_residuals(change: np.ndarray, peak: np.ndarray) -> np.ndarray:
    """(n_inst, 2): max over points and directions of max_n |Δ| / max_n |.| for the deck's
    displacement and acceleration (``change``, ``peak``: (n_inst, n_points, 2 dirs, 2 kinds))."""
    floor = NEGLIGIBLE * peak.max(axis=2, keepdims=True)  # the larger direction at each point
    den = np.maximum(np.maximum(peak, floor), 1e-300)
    rel = np.where(change > 0.0, change / den, 0.0)
    return rel.max(axis=(1, 2)) if rel.shape[1] else np.zeros((rel.shape[0], 2))


def residuals(load: np.ndarray, deck: np.ndarray) -> np.ndarray:
    """(n_inst, 5) in the order of :data:`RESIDUAL_NAMES`."""
    return np.concatenate([load, deck], axis=1)


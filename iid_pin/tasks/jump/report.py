"""The jump summary report: push-off time, take-off COM state, apex, jump height, peak GRF."""

import numpy as np


def jump_report(result, built) -> tuple[dict, dict]:
    """The jump summary of a solved problem (the ``jump`` report)."""
    return jump_summary(result, built.body_weight, float(built.standing_com[2]))


def jump_summary(result, body_weight: float, standing_com_height: float) -> tuple[dict, dict]:
    """Push-off time, take-off COM height and vertical velocity, apex and jump height, peak vertical GRF.

    Jump height is the rise of the COM above its upright-standing height: z(T) + vz(T)²/2g − z_stand."""
    gravity = float(np.linalg.norm(result.provenance.gravity))
    z, vz = float(result.motion.com_position[-1, 2]), float(result.motion.com_velocity[-1, 2])
    apex = z + max(vz, 0.0) ** 2 / (2 * gravity)
    force = result.forces.contacts.force
    total_fz = force[:, :, 2].sum(axis=1) if force.size else np.zeros(result.n_nodes)
    values = {
        "push_off_time": float(result.motion.time[-1]),
        "takeoff_com_height": z,
        "takeoff_com_vertical_velocity": vz,
        "apex_com_height": apex,
        "standing_com_height": standing_com_height,
        "jump_height": apex - standing_com_height,
        "peak_vertical_grf": float(np.max(total_fz) / body_weight),
        "body_weight": body_weight,
    }
    units = {
        "push_off_time": "s", "takeoff_com_height": "m", "takeoff_com_vertical_velocity": "m/s",
        "apex_com_height": "m", "standing_com_height": "m", "jump_height": "m",
        "peak_vertical_grf": "body weights", "body_weight": "N",
    }
    return values, units


LABELS = [("push_off_time", "push-off time"), ("takeoff_com_height", "take-off COM height"),
          ("takeoff_com_vertical_velocity", "take-off COM vz"), ("apex_com_height", "apex COM height"),
          ("jump_height", "jump height"), ("peak_vertical_grf", "peak vertical GRF")]

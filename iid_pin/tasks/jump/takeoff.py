"""Why a jump leaves the floor where it does: the take-off posture of a jump result, read three ways.

- ``muscle_state``: each muscle's normalized fibre length, force-length and force-velocity multipliers and
  activation at take-off (rigid-tendon fibre state, DeGroote-Fregly 2016 curves, as the strength uses them).
- ``com_split``: the COM's vertical velocity as the sum of each joint's share (J_z,j v_j, J_z = ∂z_COM/∂q)
  and its vertical acceleration as J_z a (what the joint accelerations buy) plus J̇_z v (what the moving
  segments cost: the velocity-product term), at the result's last points.
- ``balanced_height``: the highest COM over the toe (x_COM = x_toe, the support of a heel-up foot) that the
  model's joint ranges allow with the knee (and optionally the ankle) held at given angles.

Used by ``scripts/takeoff_posture.py``; the numbers are in docs/mesh_convergence.md (Take-off posture).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from iid_pin.model.muscles import active_force_length, fiber_state, force_velocity


def muscle_state(result, human, point: int = -1, element: str = "muscles") -> list[dict]:
    """Per muscle at ``point`` (default take-off): l_f/l_opt, f_L, v_f/(v_max l_opt), f_V and the activation
    (outputs ``<element>_lengthening_velocity`` and ``<element>_activation`` of the muscles element)."""
    velocity = result.outputs.values[f"{element}_lengthening_velocity"]
    activation = result.outputs.values.get(f"{element}_activation")
    rows = []
    for j, muscle in enumerate(human.muscles):
        l_f, v_f, _ = (float(x) for x in fiber_state(muscle, float(result.forces.muscles.length[point, j]),
                                                        float(velocity[point, j])))
        l_n = l_f / muscle.optimal_fiber_length
        v_n = v_f / (muscle.max_contraction_velocity * muscle.optimal_fiber_length)
        rows.append({"muscle": muscle.name, "l_norm": l_n,
                     "f_L": float(active_force_length(l_n, muscle.active_force_width_scale)),
                     "v_norm": v_n, "f_V": float(force_velocity(v_n)),
                     "activation": None if activation is None else float(activation[point, j])})
    return rows


def com_split(model: pin.Model, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> dict:
    """Vertical COM velocity and acceleration of one point split by joint: ``leverage`` J_z (m per joint
    unit), ``velocity_share`` J_z,j v_j, ``by_acceleration`` J_z a and ``by_velocity`` J̇_z v (m/s²)."""
    data = model.createData()
    pin.centerOfMass(model, data, q, v, np.zeros(model.nv))
    velocity_product = float(data.acom[0][2])
    jac = pin.jacobianCenterOfMass(model, data, q)[2]
    return {"leverage": jac.copy(), "velocity_share": jac * v, "vz": float(jac @ v),
            "by_acceleration": float(jac @ a), "by_velocity": velocity_product}


def balanced_height(human, knee: float, ankle: float | None = None, toe: str = "toe",
                    free=("root_pitch", "ankle_angle", "hip_flexion", "lumbar_extension")) -> tuple[float, dict]:
    """Highest COM (m) with x_COM = x_toe at q(knee_angle) = ``knee`` (and ankle_angle = ``ankle`` if given),
    the other ``free`` joints within their URDF ranges (SLSQP from a few starts); returns (height, angles)."""
    from scipy.optimize import minimize

    model = human.pin_model
    data = model.createData()
    names = human.joint_names()
    fixed = {"knee_angle": knee} | ({} if ankle is None else {"ankle_angle": ankle})
    moving = [n for n in free if n not in fixed]
    index = [names.index(n) for n in moving]
    bounds = [(model.lowerPositionLimit[i], model.upperPositionLimit[i]) for i in index]

    def posture(x) -> np.ndarray:
        q = pin.neutral(model)
        for n, value in fixed.items():
            q[names.index(n)] = value
        q[index] = x
        return q

    def com(x) -> np.ndarray:
        return pin.centerOfMass(model, data, posture(x))

    pin.framesForwardKinematics(model, data, pin.neutral(model))
    toe_x = float(data.oMf[model.getFrameId(toe)].translation[0])  # the pivot: root_pitch turns about it
    best = None
    for start in (0.3, 0.6, 0.9):   # heel-rise angles (rad) to start from; the other joints at 0
        x0 = np.clip([start if n == "root_pitch" else 0.0 for n in moving], *zip(*bounds))
        sol = minimize(lambda x: -com(x)[2], x0, bounds=bounds, method="SLSQP",
                       constraints=[{"type": "eq", "fun": lambda x: com(x)[0] - toe_x}])
        if sol.success and (best is None or sol.fun < best.fun):
            best = sol
    if best is None:
        raise RuntimeError("no balanced posture found")
    return -float(best.fun), {n: math.degrees(x) for n, x in zip(moving, best.x)}


"""The motion of a result on its Pinocchio model: configurations in the model's order and link poses.

`Motion` holds, node by node, q and v in Pinocchio order; `link_kinematics` the pose and velocity of one
link (world axes), the raw material of the OpenSim root coordinates and of the load points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from iid_pin.base.errors import UserError
from iid_pin.result import Result


@dataclass
class Motion:
    """q (N, nq), v (N, nv) of ``result`` in ``model``'s order."""

    model: pin.Model
    q: np.ndarray
    v: np.ndarray

    def joint_id(self, name: str) -> int:
        if not self.model.existJointName(name):
            raise UserError(f"the model has no joint {name!r}", key="opensim")
        return self.model.getJointId(name)

    def link_frame(self, link: str) -> int:
        """Pinocchio frame id of a link (a BODY frame)."""
        if not self.model.existFrame(link, pin.FrameType.BODY):
            raise UserError(f"the model has no link {link!r}", key="opensim")
        return self.model.getFrameId(link, pin.FrameType.BODY)

    def frame(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise UserError(f"the model has no frame {name!r}", key="opensim")
        return self.model.getFrameId(name)

    def ancestors(self, link: str) -> set[str]:
        """Names of the joints between the world and ``link``."""
        j, out = self.model.frames[self.link_frame(link)].parentJoint, set()
        while j > 0:
            out.add(self.model.names[j])
            j = self.model.parents[j]
        return out


def motion_of(result: Result, model: pin.Model, model_file=None) -> Motion:
    """The result's q and v reordered to ``model`` (one-dof joints only); UserError if they do not fit."""
    names = [model.names[j] for j in range(1, model.njoints)]
    if any(model.joints[j].nq != 1 or model.joints[j].nv != 1 for j in range(1, model.njoints)):
        raise UserError("OpenSim export supports models of one-dof joints only", file=model_file)
    if sorted(names) != sorted(result.motion.joint_names) or result.motion.nq != result.motion.nv:
        raise UserError(f"the result's joints ({', '.join(result.motion.joint_names)}) are not the model's "
                        f"({', '.join(names)})", file=model_file, key="joint_names")
    cols = [result.motion.joint(n) for n in names]
    return Motion(model, result.motion.q[:, cols], result.motion.v[:, cols])


def link_kinematics(motion: Motion, frame: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(R (N, 3, 3), p (N, 3), omega (N, 3), v (N, 3)) of a frame: rotation, origin, angular velocity and
    origin velocity, all in world axes."""
    model = motion.model
    data = model.createData()
    n = motion.q.shape[0]
    rot, pos, omega, vel = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    for k in range(n):
        pin.forwardKinematics(model, data, motion.q[k], motion.v[k])
        pin.updateFramePlacements(model, data)
        placement = data.oMf[frame]
        twist = pin.getFrameVelocity(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        rot[k], pos[k] = placement.rotation, placement.translation
        omega[k], vel[k] = twist.angular, twist.linear
    return rot, pos, omega, vel

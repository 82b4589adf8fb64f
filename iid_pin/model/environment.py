"""Environment bodies (crank, pedals, handle): bodies of the same Pinocchio model that are not the person,
left out of body weight and the centre of mass."""

import tomllib

import numpy as np
import pinocchio as pin

from iid_pin.base.errors import UserError
from iid_pin.base.toml_reader import suggest


def environment_joints(model: pin.Model, links: list, file=None, key: str = "model.environment") -> list:
    """Indices of the joints that carry the listed links. Each such joint may carry environment links
    only: a crank welded to a human body would merge its inertia into the person's."""
    bodies = {f.name: f for f in model.frames if f.type == pin.FrameType.BODY}
    joints = set()
    for link in links:
        if link not in bodies:
            raise UserError(f"no link {link!r} in the model{suggest(link, bodies)}", file=file, key=key)
        joints.add(int(bodies[link].parentJoint))
    for name, frame in bodies.items():
        if int(frame.parentJoint) in joints and name not in links and frame.parentJoint != 0:
            raise UserError(f"link {name!r} moves with environment link(s) on joint "
                            f"{model.names[frame.parentJoint]!r}: list it too, or join the environment body "
                            f"to the person by a moving joint", file=file, key=key)
    joints.discard(0)
    return sorted(joints)


def move_environment_joints(model: pin.Model, origins: dict, env_joints: list, file=None,
                            key: str = "model.joint_origins") -> None:
    """Set the origin (translation in the parent link, m) of the named environment joints in place. The
    person's joints are refused: their geometry comes with the muscle paths, rebuild the model instead."""
    for name, xyz in origins.items():
        if not model.existJointName(name):
            known = [model.names[j] for j in env_joints]
            raise UserError(f"no joint {name!r} in the model{suggest(name, known)}; environment joints: "
                            f"{', '.join(known) or '(none)'}", file=file, key=f"{key}.{name}")
        jid = model.getJointId(name)
        if jid not in env_joints:
            raise UserError(f"{name!r} is a joint of the person; only environment joints (of the links in "
                            f"model.environment) can be moved here", file=file, key=f"{key}.{name}")
        placement = model.jointPlacements[jid]
        model.jointPlacements[jid] = pin.SE3(placement.rotation, np.asarray(xyz, dtype=float))


def move_stored_joints(model: pin.Model, problem_text: str, file=None) -> None:
    """Put the environment joints where the problem text stored in a result had them (its ``[model]
    joint_origins``, e.g. a bike fit), in place: a viewer or an export of the result then moves the same
    bodies the solve did. Text that is not TOML moves nothing (the stored text was checked when solved);
    ``file`` (the result) is named in a UserError when the model lacks a stored joint or link."""
    try:
        table = tomllib.loads(problem_text or "").get("model", {})
    except tomllib.TOMLDecodeError:
        return
    origins = table.get("joint_origins") or {}
    if origins:
        env = environment_joints(model, table.get("environment", []), file=file)
        move_environment_joints(model, origins, env, file=file)


def stored_environment_joints(model: pin.Model, problem_text: str) -> list:
    """The environment joints (of ``[model] environment``) of the problem text stored in a result; none
    when the text is not TOML or names no environment."""
    try:
        links = tomllib.loads(problem_text or "").get("model", {}).get("environment", [])
    except tomllib.TOMLDecodeError:
        return []
    return environment_joints(model, links) if links else []


def person_model(model: pin.Model, env_joints: list) -> pin.Model:
    """A copy whose environment bodies have no mass: its centre of mass and mass are the person's."""
    person = pin.Model(model)
    for j in env_joints:
        person.inertias[j] = pin.Inertia(0.0, np.zeros(3), np.zeros((3, 3)))
    return person


def graded_gravity(gravity: np.ndarray, grade: float) -> np.ndarray:
    """Gravity in the model's axes (x forward, z up) on a slope of ``grade`` (rise over run, > 0 uphill): the
    model is pitched nose-up by β = atan(grade), so the gravity vector turns backwards by β about +y,
    (0, 0, −g) → g (−sin β, 0, −cos β)."""
    beta = np.arctan(grade)
    c, s = np.cos(beta), np.sin(beta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]) @ np.asarray(gravity, float)

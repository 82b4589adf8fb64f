"""Force elements, looked up by the ``element`` name of a ``[forces.NAME]`` table in a problem file."""

from iid_pin.elements.coordinate_coupler import CoordinateCoupler
from iid_pin.elements.external_load import ExternalLoad
from iid_pin.elements.foot_contact import FootContact
from iid_pin.elements.joint_torque import JointTorque
from iid_pin.elements.loop_closure import LoopClosure
from iid_pin.elements.muscles import Muscles
from iid_pin.elements.passive_joint import PassiveJoint
from iid_pin.elements.point_contact import PointContact
from iid_pin.elements.reserve import Reserve
from iid_pin.elements.sphere_contact import SphereContactElement

# each: read(table) -> settings at load time; build(name, settings, ModelContext, key) once the model is known
ELEMENTS = {
    "muscles": Muscles,
    "foot_contact": FootContact,
    "reserve": Reserve,
    "loop_closure": LoopClosure,
    "point_contact": PointContact,
    "external_load": ExternalLoad,
    "coordinate_coupler": CoordinateCoupler,
    "passive_joint": PassiveJoint,
    "joint_torque": JointTorque,
    "sphere_contact": SphereContactElement,
}

"""An external load on one joint: a generalized force (N m, or N on a sliding joint) given as an expression
of time, state and parameters, e.g. a crank resistance ``"-(M_offset + (M_offset - M_top)*sin(4*pi*f*t))"``
or a damping ``"-0.37*v"``.

Names in the expression: ``t``; ``q``, ``v``, ``a`` of the loaded joint; ``q_<joint>``, ``v_<joint>``,
``a_<joint>`` of every joint; and every problem parameter."""

from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from iid_pin.elements.base import PointContribution, PointOutput
from iid_pin.base.errors import UserError
from iid_pin.base.expressions import expression_names, parse_expression


def state_symbols(inputs, joint_names: list, index: int) -> dict:
    """Expression names of the point's time and state."""
    symbols = {"t": inputs.t, "q": inputs.q[index], "v": inputs.v[index], "a": inputs.a[index]}
    for i, joint in enumerate(joint_names):
        symbols.update({f"q_{joint}": inputs.q[i], f"v_{joint}": inputs.v[i], f"a_{joint}": inputs.a[i]})
    return symbols


@dataclass
class ExternalLoad:
    """No variables: the load is a known function of the point's time, state and parameters."""

    name: str
    joint: str
    index: int
    torque: str
    joint_names: list
    file: Path
    key: str                  # problem-file key of the expression
    kind: str = "load"

    @staticmethod
    def read(table) -> dict:
        """The element's settings from its problem-file table (checked strictly)."""
        torque = table.raw("torque", required=True)
        expression_names(torque, table.file, f"{table.key}.torque")    # syntax checked at load time
        return {"joint": table.string("joint", required=True), "torque": torque}

    @classmethod
    def build(cls, name, settings, model, key):
        index = model.joint_index(settings["joint"], f"{key}.joint")
        if model.sym.nq != model.sym.nv:
            raise UserError("an external load needs nq = nv (1-dof joints)", file=model.problem_file, key=key)
        return cls(name, settings["joint"], index, settings["torque"], list(model.joint_names),
                   model.problem_file, f"{key}.torque")

    def variables(self) -> list:
        return []

    def guess_from(self, outputs: dict) -> dict:
        return {}

    def point(self, inputs, u: dict) -> PointContribution:
        symbols = state_symbols(inputs, self.joint_names, self.index)
        clash = sorted(set(symbols) & set(inputs.parameters))
        if clash:
            raise UserError(f"parameter {clash[0]!r} has the name of a state symbol of this expression; "
                            "rename the parameter", file=self.file, key=self.key)
        symbols.update(inputs.parameters)
        value = ca.SX(parse_expression(self.torque, symbols, self.file, self.key))
        tau = ca.SX(inputs.v.shape[0], 1)
        tau[self.index] = value
        output = PointOutput(f"{self.name}_torque", value, "N m", [], (), [],
                             f"external load on {self.joint} (N on a sliding joint)")
        return PointContribution(tau, [], [output])

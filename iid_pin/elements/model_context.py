"""The fixed facts about a model that force elements and goals are built from."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.base.toml_reader import suggest


@dataclass
class ModelContext:
    """The model as elements see it while they are built (numbers, not NLP symbols)."""

    sym: object                  # SymbolicDynamics of the whole model (person and environment)
    joint_names: list            # velocity coordinates, one per 1-dof joint
    muscles: tuple               # the URDF's muscles (iid_pin.model.muscles.Muscle)
    body_weight: float           # N, the person only (environment bodies left out)
    gravity: float               # m/s², magnitude
    q_reference: np.ndarray      # the posture of fixed coordinates (others 0): support geometry is read here
    problem_file: Path
    couplers: tuple = ()         # the URDF's couplers (iid_pin.model.couplers.Coupler)
    contacts: tuple = ()         # the URDF's contact spheres (iid_pin.model.contacts.SphereContact)

    def joint_index(self, name, key: str) -> int:
        """Index of a coordinate, or a UserError naming the problem-file key."""
        if not isinstance(name, str) or name not in self.joint_names:
            raise UserError(f"unknown joint {name!r}{suggest(str(name), self.joint_names)}; the model's joints: "
                            f"{', '.join(self.joint_names)}", file=self.problem_file, key=key)
        return self.joint_names.index(name)

    def check_frame(self, name, key: str) -> str:
        """A frame name of the model, or a UserError naming the key."""
        frames = [f.name for f in self.sym.model.frames]
        if not isinstance(name, str) or name not in frames:
            raise UserError(f"frame {name!r} is not in the model{suggest(str(name), frames)}",
                            file=self.problem_file, key=key)
        return name

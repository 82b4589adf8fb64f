"""Result dataclass and the HDF5 result file: round trip, atomic writes, read errors, units."""

import dataclasses
import datetime
import hashlib
import math

import h5py
import numpy as np
import pytest

from iid_pin.base.errors import UserError
from iid_pin.io import hdf5
from iid_pin.base.atomic import atomic_path, temp_path_for
from iid_pin.io.hdf5 import read_result, write_result
from iid_pin.result import (Contacts, Forces, Motion, Muscles, Outputs, Parameters, Provenance, Result, Solve,
                            Summary, file_sha256, units_from_model)

JOINTS = ["root_x", "root_z", "root_pitch", "ankle_angle", "knee_angle"]
UNITS = ["m", "m", "rad", "rad", "rad"]
MUSCLES = ["soleus", "gastrocnemius", "vasti"]

#: Where each field of the schema sits in the nested Result (the test speaks the file's flat names).
FLAT = {
    **{k: "motion." + k for k in ("time", "joint_names", "joint_units", "q_units", "q", "v", "a", "com_position",
                                  "com_velocity")},
    **{k: "forces." + k for k in ("tau_muscle", "tau_contact", "tau_reserve")},
    **{"muscle_" + k: "forces.muscles." + k for k in ("force", "strength", "length", "moment_arm")},
    "muscle_names": "forces.muscles.names", "contact_names": "forces.contacts.names",
    **{"contact_" + k: "forces.contacts." + k for k in ("force", "moment", "cop")},
    **{k: "solve." + k for k in ("objective", "objective_terms", "constraint_violations", "solver", "status",
                                 "converged", "iterations", "wall_time", "transcription", "midpoint_acceleration",
                                 "n_intervals")},
    "summary": "summary.values", "summary_units": "summary.units",
    **{k: "provenance." + k for k in ("problem_text", "problem_path", "reports", "model_path", "model_sha256",
                                      "subject", "gravity", "notes", "case")},
    "outputs": "outputs.values",
    **{"output_" + k: "outputs." + k for k in ("units", "dims", "labels", "descriptions")},
    "parameters": "parameters.values", **{"parameter_" + k: "parameters." + k for k in ("units", "free", "descriptions")},
    "outer": "outer",
}
ARRAY_FIELDS = ("time", "q", "v", "a", "muscle_force", "muscle_strength", "muscle_length", "muscle_moment_arm",
                "contact_force", "contact_moment", "contact_cop", "tau_muscle", "tau_contact", "tau_reserve",
                "com_position", "com_velocity", "gravity")
RECORDS = {"motion": Motion, "forces": Forces, "forces.muscles": Muscles, "forces.contacts": Contacts,
           "solve": Solve, "summary": Summary, "provenance": Provenance, "outputs": Outputs, "parameters": Parameters}


def build(flat: dict) -> Result:
    """A Result from the flat field names of FLAT."""
    parts: dict[str, dict] = {name: {} for name in RECORDS}
    top = {}
    for name, value in flat.items():
        record, _, key = FLAT[name].rpartition(".")
        (parts[record] if record else top)[key] = value
    for sub in ("muscles", "contacts"):
        parts["forces"][sub] = RECORDS["forces." + sub](**parts.pop("forces." + sub))
    return Result(**top, **{name: RECORDS[name](**fields) for name, fields in parts.items()})


def flatten(r: Result) -> dict:
    """The flat field names of FLAT with their values in ``r``."""
    out = {}
    for name, path in FLAT.items():
        value = r
        for key in path.split("."):
            value = getattr(value, key)
        out[name] = value
    return out


def replace_flat(r: Result, **changes) -> Result:
    return build(flatten(r) | changes)


def make_result(n=9, seed=0, **changes) -> Result:
    """A synthetic result with consistent shapes; tau_muscle = sum_i r_i f_i, cop NaN in 'flight'."""
    rng = np.random.default_rng(seed)
    nv, nm = len(JOINTS), len(MUSCLES)
    force = rng.uniform(0, 3000, (n, nm))
    arm = rng.normal(0, 0.05, (n, nm, nv))
    cop = rng.normal(0, 0.1, (n, 1, 3))
    cop[-2:] = np.nan  # flight phase: no normal force
    terms = {"jump_height": -0.4123456789, "smoothness": 1e-3 * rng.random()}
    fields = dict(
        time=np.linspace(0.0, 0.57, n),
        joint_names=JOINTS, joint_units=UNITS,
        q=rng.normal(size=(n, nv)), v=rng.normal(size=(n, nv)), a=rng.normal(size=(n, nv)),
        muscle_names=MUSCLES, muscle_force=force, muscle_strength=force + rng.uniform(1, 10, (n, nm)),
        muscle_length=rng.uniform(0.2, 0.5, (n, nm)), muscle_moment_arm=arm,
        contact_names=["foot"], contact_force=rng.normal(size=(n, 1, 3)),
        contact_moment=rng.normal(size=(n, 1, 3)), contact_cop=cop,
        tau_muscle=np.einsum("nmj,nm->nj", arm, force), tau_contact=rng.normal(size=(n, nv)),
        tau_reserve=rng.normal(size=(n, nv)),
        com_position=rng.normal(size=(n, 3)), com_velocity=rng.normal(size=(n, 3)),
        objective=math.fsum(terms.values()), objective_terms=terms,
        summary={"jump_height": 0.412, "push_off_time": 0.57}, summary_units={"jump_height": "m",
                                                                               "push_off_time": "s"},
        constraint_violations={"dynamics": 3.2e-9, "cop_in_support": 0.0},
        solver="ipopt", status="Solve_Succeeded", converged=True, iterations=87, wall_time=1.25,
        transcription="trapezoidal", n_intervals=n - 1,
        problem_text='[task]\nname = "svj"  # µ = 0.25, Margaria — ü\n', problem_path="problems/svj.toml",
        model_path="urdf/svj.urdf", model_sha256="ab" * 32,
        subject={"height": 1.766, "mass": 69.8}, gravity=np.array([0.0, 0.0, -9.81]), notes="synthetic ✓",
        **declared_fields(n, rng),
    )
    fields.update(changes)
    return build(fields)


def declared_fields(n, rng) -> dict:
    """Problem-declared outputs (1-D, 2-D, 3-D, one empty), parameters (free and fixed) and reports."""
    drift = rng.normal(0, 1e-3, (n, 2))
    drift[0] = np.nan  # NaN survives the round trip
    outputs = {
        "crank_angle": np.linspace(0, 2 * np.pi, n),
        "metabolic_power": rng.uniform(0, 400, (n, len(MUSCLES))),
        "loop_drift_foot": drift,
        "segment_force": rng.normal(size=(n, 2, 3)),
        "activation": np.zeros((n, 0)),
    }
    return dict(
        outputs=outputs,
        output_units={"crank_angle": "rad", "metabolic_power": "W", "loop_drift_foot": "m",
                      "segment_force": "N", "activation": "1"},
        output_dims={"crank_angle": ["node"], "metabolic_power": ["node", "muscle"],
                     "loop_drift_foot": ["node", "xz"], "segment_force": ["node", "segment", "xyz"],
                     "activation": ["node", "muscle"]},
        output_labels={"metabolic_power": MUSCLES, "loop_drift_foot": ["x", "z"],
                       "segment_force": ["x", "y", "z"], "activation": []},
        output_descriptions={"crank_angle": "crank angle from top dead centre", "metabolic_power": "Umberger µ"},
        parameters={"crank_length": 0.175, "seat_height": 0.71},
        parameter_units={"crank_length": "m", "seat_height": "m"},
        parameter_free={"crank_length": False, "seat_height": True},
        parameter_descriptions={"seat_height": "saddle height above the crank axis"},
        reports=["jump", "pedaling"],
    )


def assert_results_equal(a: Result, b: Result) -> None:
    fa, fb = flatten(a), flatten(b)
    for name in FLAT:
        x, y = fa[name], fb[name]
        if name in ARRAY_FIELDS:
            assert_arrays_equal(x, y, name)
        elif name == "outputs":
            assert list(x) == list(y), name
            for key in x:
                assert_arrays_equal(x[key], y[key], f"outputs[{key!r}]")
        else:
            assert type(x) is type(y), name
            assert x == y, name


def assert_arrays_equal(x, y, what):
    assert x.dtype == y.dtype == np.float64, what
    assert x.shape == y.shape, what
    assert np.array_equal(x, y, equal_nan=True), what


def listing(directory):
    return sorted(p.name for p in directory.iterdir())


# ---------------------------------------------------------------------------- Result itself
def test_result_helpers_and_derived_units():
    r = make_result()
    assert r.n_nodes == 9 and r.motion.nq == r.motion.nv == 5
    assert r.forces.muscles.count == 3 and r.forces.contacts.count == 1
    assert r.motion.joint("knee_angle") == 4 and r.forces.muscles.index("vasti") == 2
    assert r.forces.contacts.index("foot") == 0
    with pytest.raises(KeyError, match="ankle_angle"):  # the message lists the known names
        r.motion.joint("elbow_flex")
    assert r.motion.generalized_force_units == ["N", "N", "N m", "N m", "N m"]
    assert r.motion.velocity_units[0] == "m/s" and r.motion.acceleration_units[2] == "rad/s^2"
    assert r.motion.moment_arm_units == ["1", "1", "m", "m", "m"]
    np.testing.assert_allclose(r.forces.tau_total, r.forces.tau_muscle + r.forces.tau_contact + r.forces.tau_reserve)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.status = "changed"


def test_result_without_muscles_or_contacts_gets_empty_arrays():
    r = make_result(muscle_names=[], muscle_force=None, muscle_strength=None, muscle_length=None,
                    muscle_moment_arm=None, contact_names=[], contact_force=None, contact_moment=None,
                    contact_cop=None, tau_muscle=np.zeros((9, 5)))
    r.validate()
    assert r.forces.muscles.moment_arm.shape == (9, 0, 5) and r.forces.contacts.cop.shape == (9, 0, 3)


@pytest.mark.parametrize("changes, field", [
    (dict(v=np.zeros((9, 4))), "Result.v"),
    (dict(muscle_moment_arm=np.zeros((9, 3, 4))), "Result.muscle_moment_arm"),
    (dict(contact_cop=np.zeros((9, 2, 3))), "Result.contact_cop"),
    (dict(time=np.linspace(1, 0, 9)), "Result.time"),
    (dict(joint_units=["m", "m", "deg", "rad", "rad"]), "Result.joint_units"),
    (dict(joint_names=["a", "b", "a", "c", "d"]), "Result.joint_names"),
    (dict(q=np.zeros((9, 7))), "Result.q_units"),  # nq != nv needs q_units
    (dict(summary_units={"jump_height": "m"}), "Result.summary_units"),
    (dict(objective=1.0), "Result.objective_terms"),  # terms no longer sum to the objective
    (dict(muscle_force=None), "Result.muscle_force"),
    (dict(reports=["jump", "jump"]), "Result.reports"),
])
def test_validate_names_the_bad_field(changes, field):
    with pytest.raises(ValueError, match=field):
        make_result(**changes).validate()


def changed_declared(**changes) -> dict:
    """declared_fields with some entries of its dicts replaced (value None: entry removed)."""
    fields = declared_fields(9, np.random.default_rng(0))
    for name, entries in changes.items():
        fields[name] = {**fields[name], **entries}
        fields[name] = {k: v for k, v in fields[name].items() if v is not None}
    return fields


@pytest.mark.parametrize("changes, message", [
    (dict(outputs={"crank_angle": np.zeros(8)}), r"Result\.outputs: 'crank_angle' has shape \(8,\)"),
    (dict(outputs={"crank_angle": np.float64(1.0)}), r"Result\.outputs: 'crank_angle' has shape \(\)"),
    (dict(output_units={"crank_angle": None}), r"Result\.output_units: .*missing \['crank_angle'\]"),
    (dict(output_units={"pedal_force": "N"}), r"Result\.output_units: .*extra \['pedal_force'\]"),
    (dict(output_dims={"segment_force": ["node", "xyz"]}), r"Result\.output_dims: 'segment_force' has 2 labels"),
    (dict(output_dims={"metabolic_power": ["muscle", "node"]}), r"Result\.output_dims: 'metabolic_power'.*'node'"),
    (dict(output_dims={"loop_drift_foot": ["node", "x z"]}), r"Result\.output_dims: 'loop_drift_foot'"),
    (dict(output_labels={"metabolic_power": ["soleus", "vasti"]}),
     r"Result\.output_labels: 'metabolic_power' has 2 labels for a last axis of length 3"),
    (dict(output_labels={"crank_angle": ["t"] * 9}), r"Result\.output_labels: 'crank_angle' has only the node"),
    (dict(output_labels={"pedal_force": ["x"]}), r"Result\.output_labels: .*\['pedal_force'\] not in outputs"),
    (dict(output_descriptions={"pedal_force": "?"}), r"Result\.output_descriptions: .*\['pedal_force'\]"),
    (dict(parameter_units={"seat_height": None}), r"Result\.parameter_units: .*missing \['seat_height'\]"),
    (dict(parameter_free={"saddle": True}), r"Result\.parameter_free: .*extra \['saddle'\]"),
])
def test_validate_declared_outputs_and_parameters(changes, message):
    with pytest.raises(ValueError, match=message):
        make_result(**changed_declared(**changes)).validate()


def test_declared_fields_are_normalized():
    r = make_result(outputs={"crank_angle": [0, 1, 2]}, output_units={"crank_angle": "rad"},
                    output_dims={"crank_angle": ("node",)}, output_labels={}, output_descriptions={},
                    parameters={"crank_length": 1}, parameter_units={"crank_length": "m"},
                    parameter_free={"crank_length": np.int8(1)}, parameter_descriptions={},
                    reports=("jump",), n=3, n_intervals=2)
    r.validate()
    assert r.outputs.values["crank_angle"].dtype == np.float64
    assert r.outputs.dims == {"crank_angle": ["node"]} and r.provenance.reports == ["jump"]
    assert r.parameters.values == {"crank_length": 1.0} and type(r.parameters.values["crank_length"]) is float
    assert r.parameters.free["crank_length"] is True
    assert r.outputs.descriptions == {"crank_angle": ""} and r.parameters.descriptions == {"crank_length": ""}


def test_results_without_declared_fields_still_valid():
    r = make_result(outputs={}, output_units={}, output_dims={}, output_labels={}, output_descriptions={},
                    parameters={}, parameter_units={}, parameter_free={}, parameter_descriptions={}, reports=[])
    assert r.validate() is r and r.outputs.values == {} and r.provenance.reports == []


def test_units_from_model_per_joint_type():
    pin = pytest.importorskip("pinocchio")
    model = pin.Model()
    for joint in (pin.JointModelPX(), pin.JointModelPZ(), pin.JointModelRY()):
        model.addJoint(0, joint, pin.SE3.Identity(), joint.shortname())
    assert units_from_model(model) == (["m", "m", "rad"], None)
    model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "ff")
    v_units, q_units = units_from_model(model)
    assert v_units == ["m", "m", "rad", "m", "m", "m", "rad", "rad", "rad"]
    assert q_units == ["m", "m", "rad", "m", "m", "m", "1", "1", "1", "1"]


# ---------------------------------------------------------------------------- round trip
def test_round_trip_every_field_equal(tmp_path):
    r = make_result()
    path = tmp_path / "run.h5"
    assert write_result(path, r) == path
    back = read_result(path)
    assert_results_equal(r, back)
    assert np.isnan(back.forces.contacts.cop[-1]).all() and np.isfinite(back.forces.contacts.cop[0]).all()
    assert listing(tmp_path) == ["run.h5"]


def test_round_trip_large_compressed_and_q_units(tmp_path):
    n = 400  # moment arms: 400 x 3 x 5 = 6000 values -> gzip
    r = make_result(n=n, seed=3, q=np.random.default_rng(1).normal(size=(n, 6)),
                    q_units=["m", "m", "1", "1", "rad", "rad"], objective_terms={}, summary={},
                    summary_units={}, constraint_violations={}, subject={}, converged=False, status="Maximum_Iter")
    write_result(tmp_path / "big.h5", r)
    with h5py.File(tmp_path / "big.h5") as f:
        assert f["/muscles/moment_arm"].compression == "gzip"
        assert list(f["/joints/q"].attrs["column_units"]) == ["m", "m", "1", "1", "rad", "rad"]
        assert f.attrs["converged"] == 0
    assert_results_equal(r, read_result(tmp_path / "big.h5"))


def test_rnea_recheck_from_file(tmp_path):
    """The docs/hdf5_schema.md recipe: rnea(q, v, a) from the file equals /generalized_forces/total."""
    pin = pytest.importorskip("pinocchio")
    urdf = tmp_path / "hopper.urdf"
    urdf.write_text(HOPPER_URDF)
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    names = [model.names[i] for i in range(1, model.njoints)]
    assert names == JOINTS
    base = make_result(seed=5)
    rnea = np.array([pin.rnea(model, data, q, v, a) for q, v, a in zip(base.motion.q, base.motion.v, base.motion.a)])
    r = replace_flat(base, tau_reserve=rnea - base.forces.tau_muscle - base.forces.tau_contact,
                     model_path=str(urdf), model_sha256=file_sha256(urdf), gravity=model.gravity.linear.copy(),
                     subject={})
    path = tmp_path / "hopper.h5"
    write_result(path, r)

    # --- the recipe, reading only the file
    with h5py.File(path, "r") as f:
        urdf_path = f["/model/urdf_path"].asstr()[()]
        sha = f["/model/urdf_sha256"].asstr()[()]
        file_joints = list(f["/joints/names"].asstr()[()])
        q, v, a = (f["/joints/" + k][()] for k in "qva")
        tau = f["/generalized_forces/total"][()]
        tau_m = f["/generalized_forces/muscles"][()]
        arm, force = f["/muscles/moment_arm"][()], f["/muscles/force"][()]
        g = f["/model/gravity"][()]
    assert hashlib.sha256(open(urdf_path, "rb").read()).hexdigest() == sha
    model2 = pin.buildModelFromUrdf(urdf_path)
    model2.gravity.linear = g
    data2 = model2.createData()
    cols = [file_joints.index(model2.names[i]) for i in range(1, model2.njoints)]
    worst = max(np.abs(pin.rnea(model2, data2, q[k][cols], v[k][cols], a[k][cols]) - tau[k][cols]).max()
                for k in range(len(q)))
    assert worst < 1e-9
    # and the muscle part is the moment-arm-weighted sum of muscle forces
    np.testing.assert_allclose(np.einsum("nmj,nm->nj", arm, force), tau_m, rtol=1e-12, atol=1e-9)
    # a wrong model (other gravity) is detected by the same check
    model2.gravity.linear = np.array([0.0, 0.0, -1.62])
    assert max(np.abs(pin.rnea(model2, data2, q[k], v[k], a[k]) - tau[k]).max() for k in range(len(q))) > 1e-3


def test_round_trip_declared_outputs_parameters_reports(tmp_path):
    r = make_result()
    path = tmp_path / "declared.h5"
    write_result(path, r)
    back = read_result(path)
    assert_results_equal(r, back)
    assert back.outputs.values["segment_force"].shape == (9, 2, 3) and back.outputs.values["activation"].shape == (9, 0)
    assert np.isnan(back.outputs.values["loop_drift_foot"][0]).all()
    assert back.outputs.labels["metabolic_power"] == MUSCLES and "crank_angle" not in back.outputs.labels
    assert back.outputs.descriptions["loop_drift_foot"] == ""
    assert back.parameters.free == {"crank_length": False, "seat_height": True}
    assert back.provenance.reports == ["jump", "pedaling"]
    with h5py.File(path, "r") as f:  # the layout seen without iid_pin
        power = f["/outputs/metabolic_power"]
        assert power.shape == (9, 3) and power.attrs["unit"] == "W"
        assert power.attrs["dims"] == "node x muscle" and list(power.attrs["labels"]) == MUSCLES
        assert f["/outputs/segment_force"].attrs["dims"] == "node x segment x xyz"
        assert "labels" not in f["/outputs/crank_angle"].attrs
        assert f["/outputs/loop_drift_foot"].attrs["description"] == "(no description given)"
        seat = f["/parameters/seat_height"]
        assert seat.shape == () and seat[()] == 0.71 and seat.attrs["unit"] == "m"
        assert seat.attrs["free"] == 1 and f["/parameters/crank_length"].attrs["free"] == 0
        assert list(f["/problem/reports"].asstr()[()]) == ["jump", "pedaling"]


#: labels HDF5 cannot take as dataset names as they are (issue 26: a pedaling goal's "T cadence / 60 - 1")
AWKWARD_KEYS = ["T cadence / 60 - 1", ".", "..", "", "a%2Fb", "100 %", "/lead", "trail/", "x//y", " "]


def with_awkward_keys() -> Result:
    """make_result with every dict-keyed group holding the awkward keys (and its usual ones)."""
    keys = AWKWARD_KEYS
    values = {k: 0.1 * (i + 1) for i, k in enumerate(keys)}
    terms = {"jump_height": -0.5, **values}
    n = 9
    outputs = {k: np.full(n, float(i)) for i, k in enumerate(keys)}
    return make_result(
        objective=math.fsum(terms.values()), objective_terms=terms,
        summary=dict(values), summary_units={k: "m" for k in keys},
        constraint_violations={"dynamics": 1e-3, **values},
        outputs=outputs, output_units={k: "N" for k in keys}, output_dims={k: ["node"] for k in keys},
        output_labels={}, output_descriptions={k: f"output {k!r}" for k in keys},
        parameters=dict(values), parameter_units={k: "1" for k in keys}, parameter_free={k: False for k in keys},
        parameter_descriptions={k: "" for k in keys}, converged=False, status="Maximum_Iterations_Exceeded")


def test_any_label_is_stored_and_read_back(tmp_path):
    """Labels with '/', '.', '%' or empty are data: every dict-keyed group reads back the same dict, in order,
    and a plain HDF5 reader finds the verbatim label in the dataset's `key` attribute."""
    r = with_awkward_keys()
    path = tmp_path / "labels.h5"
    write_result(path, r)
    back = read_result(path)
    assert_results_equal(r, back)
    assert list(back.solve.constraint_violations) == list(r.solve.constraint_violations)
    with h5py.File(path, "r") as f:
        g = f["/solver/constraint_violations"]
        found = {hdf5.key_of(name, ds): ds[()] for name, ds in g.items()}
        assert found == r.solve.constraint_violations
        assert all(("/" not in name and name != ".") for name in g)
        assert "key" not in g["dynamics"].attrs       # plain labels are written as before
        assert g[hdf5.dataset_name("T cadence / 60 - 1")].attrs["key"] == "T cadence / 60 - 1"


def test_dataset_names_are_a_reversible_escape():
    for key in AWKWARD_KEYS + ["plain", "jump_height", "%", "%%2F"]:
        name = hdf5.dataset_name(key)
        assert name and name not in (".", "..") and "/" not in name
        assert hdf5.unescape(name) == key
    assert hdf5.dataset_name("plain") == "plain"
    assert len({hdf5.dataset_name(k) for k in AWKWARD_KEYS}) == len(AWKWARD_KEYS)


def test_round_trip_large_declared_output_is_compressed(tmp_path):
    n = 1500  # 1500 x 3 = 4500 values -> gzip
    r = make_result(n=n, seed=2)
    write_result(tmp_path / "big.h5", r)
    with h5py.File(tmp_path / "big.h5") as f:
        assert f["/outputs/metabolic_power"].compression == "gzip"
    assert_results_equal(r, read_result(tmp_path / "big.h5"))


def as_version_1_0(path):
    """Turn a file written now into what schema 1.0 wrote: no outputs, parameters or reports."""
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = "1.0"
        for key in ("/outputs", "/parameters", "/problem/reports"):
            del f[key]


def test_read_version_1_0_file(tmp_path):
    path = tmp_path / "old.h5"
    r = make_result()
    write_result(path, r)
    as_version_1_0(path)
    back = read_result(path)
    assert back.outputs.values == {} and back.parameters.values == {} and back.provenance.reports == []
    empty = {name: {} for name in declared_fields(9, np.random.default_rng(0))} | {"reports": []}
    assert_results_equal(replace_flat(r, **empty), back)


@pytest.mark.parametrize("key", ["/outputs", "/parameters", "/problem/reports"])
def test_version_1_1_file_needs_the_new_groups(tmp_path, key):
    path = tmp_path / "cut.h5"
    write_result(path, make_result())
    with h5py.File(path, "a") as f:
        del f[key]
    with pytest.raises(UserError, match=key) as info:
        read_result(path)
    assert info.value.key == key


# ---------------------------------------------------------------------------- atomicity
def failing_create_dataset(monkeypatch, after, exc=RuntimeError):
    real = h5py.Group.create_dataset
    calls = {"n": 0}

    def create_dataset(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > after:
            raise exc("disk on fire")
        return real(self, *args, **kwargs)

    monkeypatch.setattr(h5py.Group, "create_dataset", create_dataset)
    return calls


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_failed_write_leaves_nothing(tmp_path, monkeypatch, exc):
    calls = failing_create_dataset(monkeypatch, after=12, exc=exc)
    with pytest.raises(exc, match="disk on fire"):
        write_result(tmp_path / "out.h5", make_result())
    assert calls["n"] == 13  # it really failed halfway, not before opening the file
    assert listing(tmp_path) == []


def test_failed_write_keeps_previous_file(tmp_path, monkeypatch):
    path = tmp_path / "out.h5"
    old = make_result(seed=1)
    write_result(path, old)
    before = path.read_bytes()
    failing_create_dataset(monkeypatch, after=20)
    with pytest.raises(RuntimeError):
        write_result(path, make_result(seed=2))
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert_results_equal(old, read_result(path))
    assert listing(tmp_path) == ["out.h5"]


def test_invalid_result_is_not_written(tmp_path):
    with pytest.raises(ValueError, match="Result.a"):
        write_result(tmp_path / "out.h5", make_result(a=np.zeros((3, 5))))
    assert listing(tmp_path) == []


def test_atomic_path_generic_writer(tmp_path):
    target = tmp_path / "plot.png"
    with atomic_path(target) as temp:
        assert temp.parent == tmp_path and temp.suffix == ".png" and temp != target
        temp.write_text("new")
        assert not target.exists()  # nothing visible until the block succeeds
    assert target.read_text() == "new"
    with pytest.raises(ZeroDivisionError):
        with atomic_path(target) as temp:
            temp.write_text("half")
            1 / 0
    assert target.read_text() == "new" and not temp_path_for(target).exists()
    assert listing(tmp_path) == ["plot.png"]
    with pytest.raises(UserError, match="does not exist") as info:
        with atomic_path(tmp_path / "missing_dir" / "x.csv"):
            pass
    assert info.value.file.endswith("x.csv")


def test_unwritable_target_is_user_error(tmp_path):
    (tmp_path / "out.h5").mkdir()
    with pytest.raises(UserError, match="directory"):
        write_result(tmp_path / "out.h5", make_result())


# ---------------------------------------------------------------------------- read errors
def test_read_missing_file(tmp_path):
    path = tmp_path / "nope.h5"
    with pytest.raises(UserError, match="not found") as info:
        read_result(path)
    assert info.value.file == str(path) and "nope.h5" in str(info.value)


def test_read_text_file(tmp_path):
    path = tmp_path / "notes.h5"
    path.write_text("time,q\n0,1\n")
    with pytest.raises(UserError, match="not an HDF5") as info:
        read_result(path)
    assert "notes.h5" in str(info.value)


@pytest.mark.parametrize("schema", ["other.tool", None])
def test_read_wrong_schema(tmp_path, schema):
    path = tmp_path / "foreign.h5"
    write_result(path, make_result())
    with h5py.File(path, "a") as f:
        if schema is None:
            del f.attrs["schema"]
        else:
            f.attrs["schema"] = schema
    with pytest.raises(UserError, match="not an iid_pin result") as info:
        read_result(path)
    assert info.value.key == "schema" and "foreign.h5" in str(info.value)


def test_read_schema_versions(tmp_path):
    path = tmp_path / "v.h5"
    r = make_result()
    write_result(path, r)
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = "1.7"  # newer minor: additive only, still readable
        f.create_dataset("/joints/jerk", data=np.zeros((9, 5)))
    assert_results_equal(r, read_result(path))
    for future in ("2.0", "2"):
        with h5py.File(path, "a") as f:
            f.attrs["schema_version"] = future
        with pytest.raises(UserError, match="newer") as info:
            read_result(path)
        assert info.value.key == "schema_version" and "v.h5" in str(info.value)


@pytest.mark.parametrize("dataset", ["/joints/v", "/contact/cop", "/solver/iterations", "/problem/text"])
def test_read_missing_dataset(tmp_path, dataset):
    path = tmp_path / "cut.h5"
    write_result(path, make_result())
    with h5py.File(path, "a") as f:
        del f[dataset]
    with pytest.raises(UserError, match=dataset) as info:
        read_result(path)
    assert info.value.key == dataset and "cut.h5" in str(info.value)


def test_read_inconsistent_shapes(tmp_path):
    path = tmp_path / "bad.h5"
    write_result(path, make_result())
    with h5py.File(path, "a") as f:
        del f["/joints/a"]
        f.create_dataset("/joints/a", data=np.zeros((9, 4)))
    with pytest.raises(UserError, match="Result.a") as info:
        read_result(path)
    assert "bad.h5" in str(info.value)


# ---------------------------------------------------------------------------- units and layout
def test_every_dataset_has_unit_and_description(tmp_path):
    path = tmp_path / "u.h5"
    write_result(path, make_result())
    seen = []
    with h5py.File(path, "r") as f:
        def check(name, obj):
            if isinstance(obj, h5py.Dataset):
                seen.append(name)
                assert "unit" in obj.attrs and "description" in obj.attrs, name
                assert obj.attrs["description"], name
        f.visititems(check)
        assert f.attrs["schema"] == "iid_pin.result" and f.attrs["schema_version"] == hdf5.SCHEMA_VERSION
        assert f.attrs["converged"] == 1 and f.attrs["status"] == "Solve_Succeeded"
        assert datetime.datetime.fromisoformat(f.attrs["created"]).tzinfo is not None
        assert f.attrs["iid_pin_version"]
        unit = {name: f[name].attrs["unit"] for name in seen}
        cols = {name: list(f[name].attrs["column_units"]) for name in seen if "column_units" in f[name].attrs}
        assert unit["time/t"] == "s" and unit["muscles/force"] == "N" and unit["contact/moment"] == "N m"
        assert unit["contact/cop"] == "m" and unit["com/velocity"] == "m/s" and unit["model/gravity"] == "m/s^2"
        assert unit["summary/jump_height"] == "m" and unit["summary/push_off_time"] == "s"
        assert unit["model/subject/height"] == "m" and unit["model/subject/mass"] == "kg"
        assert unit["solver/wall_time"] == "s"
        assert cols["joints/q"] == UNITS
        assert cols["joints/v"] == ["m/s", "m/s", "rad/s", "rad/s", "rad/s"]
        assert cols["generalized_forces/total"] == ["N", "N", "N m", "N m", "N m"]
        assert cols["muscles/moment_arm"] == ["1", "1", "m", "m", "m"]
        for name in ("joints/names", "muscles/names", "problem/text"):
            info = h5py.check_string_dtype(f[name].dtype)
            assert info is not None and info.encoding == "utf-8" and info.length is None, name
        tau = f["generalized_forces"]
        np.testing.assert_allclose(tau["total"][()], tau["muscles"][()] + tau["contact"][()] + tau["reserve"][()])


HOPPER_URDF = """<?xml version="1.0"?>
<robot name="hopper">
  <link name="ground"/>
  <link name="root_x_link"/>
  <link name="root_z_link"/>
  <link name="foot">
    <inertial><origin xyz="0.05 0 0.04"/><mass value="2.2"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="shank">
    <inertial><origin xyz="0 0 0.25"/><mass value="7.0"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="thigh">
    <inertial><origin xyz="0 0 0.2"/><mass value="17.0"/>
      <inertia ixx="0.3" ixy="0" ixz="0" iyy="0.3" iyz="0" izz="0.05"/></inertial>
  </link>
  <joint name="root_x" type="prismatic"><parent link="ground"/><child link="root_x_link"/>
    <axis xyz="1 0 0"/><limit lower="-5" upper="5" effort="1e6" velocity="100"/></joint>
  <joint name="root_z" type="prismatic"><parent link="root_x_link"/><child link="root_z_link"/>
    <axis xyz="0 0 1"/><limit lower="-5" upper="5" effort="1e6" velocity="100"/></joint>
  <joint name="root_pitch" type="revolute"><parent link="root_z_link"/><child link="foot"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1e6" velocity="100"/></joint>
  <joint name="ankle_angle" type="revolute"><parent link="foot"/><child link="shank"/>
    <origin xyz="0.05 0 0.08"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1e6" velocity="100"/></joint>
  <joint name="knee_angle" type="revolute"><parent link="shank"/><child link="thigh"/>
    <origin xyz="0 0 0.45"/><axis xyz="0 -1 0"/><limit lower="-3" upper="3" effort="1e6" velocity="100"/></joint>
</robot>
"""


def test_labels_of_files_before_1_4_are_their_names(tmp_path):
    """A 1.3 file has no `key` attributes; a name with '%' is the label as is (no unescaping)."""
    path = tmp_path / "old.h5"
    r = make_result(summary={"grade_%": 4.8}, summary_units={"grade_%": "1"})
    write_result(path, r)
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = "1.3"
        g = f["/summary"]
        assert g["grade_%25"].attrs["key"] == "grade_%"
        g.move("grade_%25", "grade_%")
        del g["grade_%"].attrs["key"]
    assert read_result(path).summary.values == {"grade_%": 4.8}

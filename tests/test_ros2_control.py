"""`synth export --format ros2`: the ros2_control layout (``joints``, per-joint ``gains`` and
``verification`` maps) parsed and checked against the generate_parameter_library schema of
``--format ros2-schema``; the flat layout stays as ``ros2-flat`` with the same numbers."""

import copy
import json
import math

import pytest
import yaml

from synth.cli import main
from synth.outputs.export import render, table_from_result

HEADLINE = ("K1=57901.93161500674,B1=236.64813205372292,K2=-36653.03538768733,"
            "B2=-172.64301900392195")
NODE = "sea_joint_controller"


def _type_ok(kind: str, value) -> bool:
    return {"double": lambda v: isinstance(v, float),
            "bool": lambda v: isinstance(v, bool),
            "string": lambda v: isinstance(v, str),
            "int": lambda v: isinstance(v, int) and not isinstance(v, bool),
            "double_array": lambda v: isinstance(v, list) and all(isinstance(x, float)
                                                                   for x in v),
            "string_array": lambda v: isinstance(v, list) and all(isinstance(x, str)
                                                                   for x in v)}[kind](value)


def _validated(rule: str, argument, value) -> bool:
    if rule == "gt_eq<>":
        return value >= argument[0]
    if rule == "bounds<>":
        return argument[0] <= value <= argument[1]
    if rule == "one_of<>":
        return value in argument[0]
    if rule == "unique<>":
        return len(set(value)) == len(value)
    if rule == "lower_element_bounds<>":
        return all(x >= argument[0] for x in value)
    if rule == "not_empty<>":
        return len(value) > 0
    raise AssertionError(f"validator {rule} not known to this test")


def schema_errors(schema: dict, params: dict, joints=None) -> list[str]:
    """What a generate_parameter_library-generated loader would refuse (types, required
    parameters without default, validators, ``__map_joints`` maps)."""
    errors = []
    for name, spec in schema.items():
        if name.startswith("__map_"):
            for joint in joints:
                if joint not in params:
                    errors.append(f"missing map entry {joint}")
                    continue
                errors += schema_errors(spec, params[joint], joints)
            continue
        if "type" not in spec:  # a group
            errors += schema_errors(spec, params.get(name, {}), params.get("joints", joints))
            continue
        if name not in params:
            if "default_value" not in spec:
                errors.append(f"{name}: required, missing")
            continue
        value = params[name]
        if not _type_ok(spec["type"], value):
            errors.append(f"{name}: {value!r} is not {spec['type']}")
            continue
        for rule, argument in (spec.get("validation") or {}).items():
            if not _validated(rule, argument, value):
                errors.append(f"{name}: {value!r} fails {rule} {argument!r}")
    unknown = set(params) - set(schema) - set(joints or ())
    errors += [f"{name}: not in the schema" for name in sorted(unknown)]
    return errors


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ros2")
    paths = {}
    for name, argv in (("continuous", ["--delay", "1ms"]),
                       ("digital", ["--delay", "0", "--sample-rate", "4kHz"])):
        from contextlib import redirect_stdout
        from io import StringIO

        buffer = StringIO()
        with redirect_stdout(buffer):
            assert main(["verify", "--gains", HEADLINE, *argv, "--json"]) == 0
        paths[name] = folder / f"{name}.json"
        paths[name].write_text(buffer.getvalue())
    return paths


def _export(path, fmt, tmp_path, *extra):
    out = tmp_path / f"out-{fmt}.yaml"
    assert main(["export", str(path), "--format", fmt, "--out", str(out), "--force",
                 *extra]) == 0
    return yaml.safe_load(out.read_text())


@pytest.mark.parametrize("which", ["continuous", "digital"])
def test_nested_layout_loads_and_matches_the_schema(results, tmp_path, which):
    data = json.loads(results[which].read_text())
    nested = _export(results[which], "ros2", tmp_path)
    schema = _export(results[which], "ros2-schema", tmp_path)[NODE]
    flat = _export(results[which], "ros2-flat", tmp_path)[NODE]["ros__parameters"]
    params = nested[NODE]["ros__parameters"]
    assert params["joints"] == ["sea_joint"]
    assert schema_errors(schema, params) == []
    gains = params["gains"]["sea_joint"]
    for ours, theirs in (("k1", "K1"), ("b1", "B1"), ("k2", "K2"), ("b2", "B2")):
        assert gains[ours] == data["gains"][theirs]  # full precision, no rounding
    assert flat["K1_nm_per_rad"] == [gains["k1"]] and flat["B2_nm_s_per_rad"] == [gains["b2"]]
    check = params["verification"]["sea_joint"]
    assert check["verified"] is True
    assert check["l1_disk"] == pytest.approx(data["margins"]["L1"]["disk"], rel=1e-15)
    if which == "digital":
        assert gains["sample_rate_hz"] == 4000.0 and gains["velocity_estimator"] == "backward"
        assert gains["estimator_b0"] == flat["digital_estimator_b0"][0] == 4000.0
        assert check["digitally_verified"] is True
    else:
        assert gains["sample_rate_hz"] == 0.0 and gains["velocity_estimator"] == ""
        assert check["digitally_verified"] is False
        assert math.isnan(gains["filter_cutoff_rad_s"])  # no filter: .nan, as ros2-flat
        assert check["readiness_grade"] in ("robust", "marginal", "fragile")


def test_schema_validation_can_fail(results, tmp_path):
    """The checker refuses what a generated loader would: a missing gain, a wrong type, a
    psi outside [0, pi/2], an unknown estimator, a joint without its map."""
    params = _export(results["digital"], "ros2", tmp_path)[NODE]["ros__parameters"]
    schema = _export(results["digital"], "ros2-schema", tmp_path)[NODE]
    cases = []
    broken = copy.deepcopy(params)
    del broken["gains"]["sea_joint"]["k1"]
    cases.append((broken, "k1: required"))
    broken = copy.deepcopy(params)
    broken["gains"]["sea_joint"]["b1"] = "236"
    cases.append((broken, "b1: '236' is not double"))
    broken = copy.deepcopy(params)
    broken["verification"]["sea_joint"]["psi_rad"] = 3.0
    cases.append((broken, "psi_rad: 3.0 fails bounds"))
    broken = copy.deepcopy(params)
    broken["gains"]["sea_joint"]["velocity_estimator"] = "euler"
    cases.append((broken, "one_of"))
    broken = copy.deepcopy(params)
    broken["joints"] = ["sea_joint", "other"]
    cases.append((broken, "missing map entry other"))
    for tree, expected in cases:
        assert any(expected in e for e in schema_errors(schema, tree)), (expected, tree)


def test_schema_entries_have_type_description_and_units(results, tmp_path):
    schema = _export(results["continuous"], "ros2-schema", tmp_path)[NODE]
    entries = {**schema["gains"]["__map_joints"], **schema["verification"]["__map_joints"]}
    for name, spec in entries.items():
        assert spec["type"] in ("double", "bool", "string") and spec["description"], name
        assert spec["read_only"] is True
        if spec["type"] == "double" and "ratio" not in name and "disk" not in name:
            assert "[" in spec["description"], name  # a unit
    assert all("default_value" not in entries[g] for g in ("k1", "b1", "k2", "b2"))
    assert math.isnan(entries["l3_disk"]["default_value"])


def test_several_designs_get_one_joint_each(results):
    data = json.loads(results["continuous"].read_text())
    second = copy.deepcopy(data)
    second["gains"]["K1"] = 50000.0  # gains that do not verify: the file must say so (export
    second["verified"] = False       # re-verifies them and refuses a stale "verified": true)
    metadata, rows = table_from_result({"points": [data, second]}, "sweep.json")
    params = yaml.safe_load(render("ros2", metadata, rows))[NODE]["ros__parameters"]
    assert params["joints"] == ["sea_joint_0", "sea_joint_1"]
    assert params["gains"]["sea_joint_1"]["k1"] == 50000.0
    named = yaml.safe_load(render("ros2", metadata, rows, joints=["left_knee", "right_knee"]))
    assert list(named[NODE]["ros__parameters"]["gains"]) == ["left_knee", "right_knee"]
    schema = yaml.safe_load(render("ros2-schema", metadata, rows))[NODE]
    assert schema_errors(schema, named[NODE]["ros__parameters"]) == []


@pytest.mark.parametrize("joint, message", [("a,b", "2 name(s) for 1 design"),
                                            ("1x", "a ROS parameter name"),
                                            ("knee", None)])
def test_joint_names_from_the_command_line(results, tmp_path, capsys, joint, message):
    out = tmp_path / "j.yaml"
    code = main(["export", str(results["continuous"]), "--format", "ros2", "--out", str(out),
                 "--joint", joint, "--force"])
    err = capsys.readouterr().err
    if message is None:
        assert code == 0
        assert yaml.safe_load(out.read_text())[NODE]["ros__parameters"]["joints"] == ["knee"]
    else:
        assert code == 2 and message in err and err.count("\n") == 1

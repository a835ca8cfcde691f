"""Bad input raises gaincert.InputError naming the file, field, line and column; never a crash."""

import json
import shutil

import numpy as np
import pytest

import gaincert

UMN = "specs/umn/study.json"


def test_missing_study_file_names_the_file(tmp_path):
    path = tmp_path / "absent.json"
    with pytest.raises(gaincert.InputError) as e:
        gaincert.Study.load(path)
    assert e.value.file == str(path)
    assert isinstance(e.value, ValueError)


def test_unknown_key_names_the_field_line_and_column(tmp_path):
    shutil.copytree("specs/umn", tmp_path / "umn")
    path = tmp_path / "umn" / "study.json"
    doc = json.loads(path.read_text())
    doc["compensator"]["tau_h"] = 0.05
    path.write_text(json.dumps(doc, indent=2))
    with pytest.raises(gaincert.InputError) as e:
        gaincert.Study.load(path)
    err = e.value
    assert err.file == str(path)
    assert err.field is not None and err.field.startswith("compensator")
    line = next(i for i, text in enumerate(path.read_text().splitlines(), 1) if '"tau_h":' in text)
    assert err.line == line and err.column is not None
    assert "tau_h" in err.message


def test_bad_override_names_its_field():
    with pytest.raises(gaincert.InputError) as e:
        gaincert.Study.load(UMN, set={"environment.stiffness_n_per_m": -5})
    assert e.value.field == "environment.stiffness_n_per_m"


def test_malformed_robot_json_gives_line_and_column(tmp_path):
    path = tmp_path / "robot.json"
    path.write_text('{\n  "name": "arm",\n  "joints": [ oops ]\n}\n')
    with pytest.raises(gaincert.InputError) as e:
        gaincert.Robot.from_json(path)
    assert e.value.file == str(path)
    assert e.value.line == 3 and e.value.column is not None


def test_bad_arrays_and_gains_name_the_argument():
    robot = gaincert.Study.load(UMN).robot
    q = np.zeros((4, 2))
    with pytest.raises(gaincert.InputError) as e:
        gaincert.sensitivity(robot, [300.0, -1.0], q)
    assert e.value.file == "kp" and "joint3" in e.value.field
    with pytest.raises(gaincert.InputError) as e:
        gaincert.sensitivity(robot, [300.0, 100.0, 5.0], q)
    assert e.value.file == "kp"
    q[2, 1] = np.nan
    with pytest.raises(gaincert.InputError) as e:
        gaincert.sensitivity(robot, [300.0, 100.0], q)
    assert e.value.file == "q" and e.value.field == "q[2, 1]"
    with pytest.raises(gaincert.InputError) as e:
        robot.fk(np.zeros((4, 3)))
    assert e.value.file == "q"
    with pytest.raises(gaincert.InputError) as e:
        robot.jacobian(np.zeros(2), task="full")
    assert e.value.file == "characteristic_length_m"


def test_bad_options_name_the_option(tmp_path):
    study = gaincert.Study.load(UMN)
    with pytest.raises(gaincert.InputError) as e:
        study.certify(criterion="nope")
    assert e.value.file == "criterion"
    with pytest.raises(gaincert.InputError) as e:
        study.check("specs/umn/gains.json", margin=-1)
    assert e.value.file == "--margin"
    with pytest.raises(gaincert.InputError) as e:
        study.check("specs/umn/gains.json", no_such_option=1)
    assert e.value.file == "--no-such-option"
    with pytest.raises(gaincert.InputError) as e:
        study.check(tmp_path / "absent.json")
    assert e.value.file == str(tmp_path / "absent.json")
    with pytest.raises(gaincert.InputError) as e:
        study.simulate(0.0, start="sideways")
    assert e.value.file == "start"
    for bad in (-1e-4, float("nan"), float("inf")):
        with pytest.raises(gaincert.InputError) as e:
            study.simulate(bad)
        assert e.value.file == "h0"
        with pytest.raises(gaincert.InputError) as e:
            study.certify(h0=[0.0003, bad])
        assert e.value.file == "--h0" and "value 2" in e.value.message


def test_a_refused_optimisation_request_is_bad_input():
    study = gaincert.Study.load(UMN)
    with pytest.raises(gaincert.InputError) as e:
        study.optimize(certify_h0=2e-4, kp_min=900, kp_max=100, no_validate=True)
    assert e.value.file == "optimize" and "crossed" in e.value.message
    assert "invalid optimisation request" in e.value.context
    with pytest.raises(gaincert.InputError) as e:
        study.optimize(certify_h0=-1, kp_min=50, kp_max=100)
    assert e.value.file == "--certify-h0" and e.value.context is None

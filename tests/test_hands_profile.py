"""Hand profile schema: shipped profiles, inline profiles, and precise validation errors."""

from __future__ import annotations

import copy

import pytest
import yaml

from multigrasp.errors import ProfileError, UnknownHandError
from multigrasp.hands.profile import PROFILE_DIR, HandProfile, load_profile, shipped_profiles


@pytest.fixture(scope="module")
def inspire_dict() -> dict:
    return yaml.safe_load((PROFILE_DIR / "inspire.yaml").read_text())


def test_shipped_profiles_load():
    assert {"inspire", "parallel_jaw"} <= set(shipped_profiles())
    for name in shipped_profiles():
        assert load_profile(name).name == name


def test_load_by_path_dict_and_model(inspire_dict):
    by_path = load_profile(PROFILE_DIR / "inspire.yaml")
    by_str_path = load_profile(str(PROFILE_DIR / "inspire.yaml"))
    by_dict = load_profile(inspire_dict)
    assert by_path == by_dict == by_str_path
    assert load_profile(by_dict) is by_dict
    assert isinstance(by_dict, HandProfile)


def test_unknown_name_lists_available():
    with pytest.raises(UnknownHandError) as e:
        load_profile("shadow")
    assert "inspire" in e.value.detail and "parallel_jaw" in e.value.detail


def test_inspire_facts():
    p = load_profile("inspire")
    assert [a.name for a in p.actuators] == [
        "little", "ring", "middle", "index", "thumb_bend", "thumb_rotate",
    ]  # fmt: skip
    assert [a.joint for a in p.actuators][-2:] == ["thumb_pitch_joint", "thumb_yaw_joint"]
    j = {x.name: x for x in p.joints}
    assert j["thumb_yaw_joint"].limits == (0, 1.308)
    assert j["thumb_pitch_joint"].limits == (0, 0.6)
    assert j["index_proximal_joint"].limits == (0, 1.47)
    assert j["thumb_intermediate_joint"].mimic.multiplier == 1.334
    assert j["thumb_distal_joint"].mimic.multiplier == 0.667
    assert len(p.grasp_types) == 16
    assert p.width_range[1] == pytest.approx(0.10)


def _bad(d: dict, path: str, fragment: str) -> None:
    with pytest.raises(ProfileError) as e:
        load_profile(d)
    assert path in e.value.detail, e.value.detail
    assert fragment in e.value.detail, e.value.detail


def test_field_errors_name_the_path(inspire_dict):
    d = copy.deepcopy(inspire_dict)
    d["links"][3]["capsules"][0]["radius"] = -0.01
    _bad(d, "links.3.capsules.0.radius", "greater than 0")

    d = copy.deepcopy(inspire_dict)
    d["joints"][0]["velocity"] = 3.0
    _bad(d, "joints.0.velocity", "Extra inputs are not permitted")

    d = copy.deepcopy(inspire_dict)
    del d["mass"]
    _bad(d, "mass", "Field required")


def test_semantic_errors_name_the_path(inspire_dict):
    cases = []
    d = copy.deepcopy(inspire_dict)
    d["joints"][1]["limits"] = [0.6, 0.0]
    cases.append((d, "joints.1.limits", "below"))
    d = copy.deepcopy(inspire_dict)
    d["joints"][2]["mimic"]["joint"] = "nope"
    cases.append((d, "joints.2.mimic.joint", "unknown joint"))
    d = copy.deepcopy(inspire_dict)
    d["joints"][3]["mimic"]["joint"] = "thumb_intermediate_joint"
    cases.append((d, "joints.3.mimic.joint", "actuated"))
    d = copy.deepcopy(inspire_dict)
    d["actuators"][0]["joint"] = "index_intermediate_joint"
    cases.append((d, "actuators.0.joint", "coupled"))
    d = copy.deepcopy(inspire_dict)
    d["actuators"] = d["actuators"][:-1]
    cases.append((d, "actuators", "thumb_yaw_joint"))
    d = copy.deepcopy(inspire_dict)
    d["grasp_types"][5]["fingers"] = ["thumb", "pinky"]
    cases.append((d, "grasp_types.5.fingers.1", "unknown finger"))
    d = copy.deepcopy(inspire_dict)
    d["grasp_types"][2]["wrap"] = 7
    cases.append((d, "grasp_types.2.wrap", "wrap levels"))
    d = copy.deepcopy(inspire_dict)
    d["grasp_types"][1]["name"] = d["grasp_types"][0]["name"]
    cases.append((d, "grasp_types.1.name", "duplicate"))
    d = copy.deepcopy(inspire_dict)
    d["width_range"] = [0.1, 0.05]
    cases.append((d, "width_range", "below"))
    d = copy.deepcopy(inspire_dict)
    d["joints"][0]["parent"] = "forearm"
    cases.append((d, "joints.0.parent", "unknown link"))
    d = copy.deepcopy(inspire_dict)
    d["actuators"][0]["open_value"] = 500
    cases.append((d, "actuators.0.open_value", "one end"))
    for d, path, fragment in cases:
        _bad(d, path, fragment)


def test_not_a_mapping():
    with pytest.raises(ProfileError):
        load_profile({"name": "x"})
    with pytest.raises(ProfileError):
        load_profile({})

"""bag.qos_overrides_path (ros2 bag record --qos-profile-overrides-path): the file's policies,
its refusals (one line naming file, topic and key) and the profile the recorder then uses."""

from __future__ import annotations

import pytest
from pdsr_bag.recorder_config import QosOverride, load_qos_overrides, parse_qos_overrides

SOURCE = "qos.yaml"


def test_a_rosbag2_override_file_is_read_policy_by_policy(tmp_path) -> None:
    path = tmp_path / SOURCE
    path.write_text("/plant_state:\n  history: keep_last\n  depth: 50\n"
                    "  reliability: BEST_EFFORT\n/rosout:\n  durability: transient_local\n")
    assert load_qos_overrides(str(path)) == {
        "/plant_state": QosOverride(history="keep_last", depth=50, reliability="best_effort"),
        "/rosout": QosOverride(durability="transient_local")}
    assert load_qos_overrides("") == {}
    assert parse_qos_overrides(None, SOURCE) == {}


@pytest.mark.parametrize(("data", "words"), [
    ({"/a": {"reliability": "fast"}}, "/a: reliability 'fast' is none of reliable"),
    ({"/a": {"depth": 0}}, "/a: depth must be an integer 1..1000000, got 0"),
    ({"/a": {"depth": True}}, "depth must be an integer"),
    ({"/a": {"deadline": {"sec": 1, "nsec": 0}}}, "'deadline' is not supported"),
    ({"/a": {"colour": "red"}}, "/a: unknown QoS policy 'colour'"),
    ({"a": {"depth": 1}}, "topic 'a' is not an absolute topic name"),
    ({"/a": "reliable"}, "/a: expected a mapping of QoS policies"),
    (["/a"], "expected a mapping of topic names"),
])
def test_a_bad_override_is_one_line_naming_it(data, words) -> None:
    with pytest.raises(ValueError) as error:
        parse_qos_overrides(data, SOURCE)
    assert str(error.value).startswith(SOURCE) and words in str(error.value)
    assert "\n" not in str(error.value)


def test_an_unreadable_file_names_the_parameter(tmp_path) -> None:
    with pytest.raises(ValueError, match=r"bag\.qos_overrides_path.*cannot read"):
        load_qos_overrides(str(tmp_path / "none.yaml"))
    bad = tmp_path / "bad.yaml"
    bad.write_text("/a: [unclosed\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_qos_overrides(str(bad))


def test_the_override_replaces_only_the_policies_it_names() -> None:
    qos_module = pytest.importorskip("rclpy.qos")
    from pdsr_bag.bag_recorder import describe_qos, overridden_qos

    chosen = qos_module.QoSProfile(
        history=qos_module.HistoryPolicy.KEEP_LAST, depth=10000,
        reliability=qos_module.ReliabilityPolicy.RELIABLE,
        durability=qos_module.DurabilityPolicy.TRANSIENT_LOCAL)
    qos = overridden_qos(chosen, QosOverride(reliability="best_effort", depth=50))
    assert qos.reliability == qos_module.ReliabilityPolicy.BEST_EFFORT
    assert qos.depth == 50
    assert qos.durability == qos_module.DurabilityPolicy.TRANSIENT_LOCAL  # kept
    assert describe_qos(qos) == "best_effort, transient_local, keep_last 50"
    assert overridden_qos(chosen, QosOverride()) == chosen

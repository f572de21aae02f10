"""Recording every topic while a controller runs: its action's feedback topic included.

* the bag core: ``ptos_msgs/action/MoveTo_FeedbackMessage`` written with its definition from
  the ``.action`` file, read back by rosbags (from the bag's own schema) and by our reader
  with either decoder (mcap_ros2 0.6 decodes no action type: its name check refuses "_"); an action's service parts have no
  definition on a topic (UnknownTypeError, which the recorder turns into one warning);
* in process (:mod:`loop_harness`): a RecorderNode with no topic list beside a controller and
  a simulator in lockstep and a MoveTo goal sent by the probe: the bag holds the loop's topics
  and the goal's feedback, and a topic whose type cannot be recorded is skipped with one
  warning while the others go on.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from loop_harness import NodeThread
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from ptos_servo.bag import schema
from ptos_servo.bag.decode import MessageDecoder, message_class
from ptos_servo.bag.reader import BagReader
from ptos_servo.bag.writer import BagWriter
from ptos_servo.errors import UnknownTypeError

FEEDBACK_TYPE = "ptos_msgs/action/MoveTo_FeedbackMessage"
FEEDBACK_TOPIC = "/controller/move_to/_action/feedback"
WAIT = 60.0  # s: bound of each wait on the loop


def feedback_messages(count: int) -> list:
    from ptos_msgs.action import MoveTo

    cls = MoveTo.Impl.FeedbackMessage
    messages = []
    for i in range(count):
        message = cls()
        message.goal_id.uuid = [i] * 16
        message.feedback.position = 0.25 * i
        message.feedback.velocity_estimate = -1.5 * i
        message.feedback.error = 6.0 - 0.25 * i
        message.feedback.mode = i % 4
        message.feedback.elapsed = 0.02 * i
        messages.append(message)
    return messages


def test_action_feedback_is_written_and_read_back_by_ros_tools(tmp_path: Path) -> None:
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    assert message_class(FEEDBACK_TYPE).__name__ == "MoveTo_FeedbackMessage"
    definition = schema.full_definition(FEEDBACK_TYPE)
    assert definition.startswith("unique_identifier_msgs/UUID goal_id\nMoveTo_Feedback feedback\n")
    assert f"{schema.SEPARATOR}\nMSG: ptos_msgs/action/MoveTo_Feedback\n" in definition
    assert f"{schema.SEPARATOR}\nMSG: unique_identifier_msgs/UUID\n" in definition
    assert schema.type_hash(FEEDBACK_TYPE).startswith("RIHS01_")

    messages = feedback_messages(5)
    writer = BagWriter(tmp_path / "bag")
    writer.add_topic(FEEDBACK_TOPIC, FEEDBACK_TYPE)
    for i, message in enumerate(messages):
        writer.write(FEEDBACK_TOPIC, serialize_message(message), 1_000_000_000 + i * 20_000_000)
    writer.close()

    def check(decoded: list) -> None:
        assert len(decoded) == len(messages)
        for ours, theirs in zip(messages, decoded):
            assert list(theirs.goal_id.uuid) == list(ours.goal_id.uuid)
            for field in ("position", "velocity_estimate", "error", "mode", "elapsed"):
                assert getattr(theirs.feedback, field) == getattr(ours.feedback, field), field

    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(tmp_path / "bag") as reader:
        types: dict = {}
        for connection in reader.connections:
            assert connection.msgtype == FEEDBACK_TYPE
            for name, text in schema.split_definition(connection.msgdef.data).items():
                types.update(get_types_from_msg(text, name or connection.msgtype))
        store.register(types)
        check([store.deserialize_cdr(raw, c.msgtype) for c, _, raw in reader.messages()])

    # mcap_ros2 0.6 parses type names with its vendored rosidl_adapter, which allows no
    # "_" in a message name: it decodes no action message (neither of a rosbag2 bag), and
    # says so; the bag's other topics it reads as before
    (path,) = sorted((tmp_path / "bag").glob("*.mcap"))
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        with pytest.raises(Exception, match="invalid message name"):
            next(iter(reader.iter_decoded_messages()))

    ours = BagReader(tmp_path / "bag")
    for prefer_schema in (False, True):
        decoder = MessageDecoder(ours, prefer_schema=prefer_schema)
        check([decoder(m) for m in ours.messages()])


@pytest.mark.parametrize("type_name", ["ptos_msgs/action/MoveTo_SendGoal_Request",
                                       "ptos_msgs/action/MoveTo_GetResult_Response",
                                       "ptos_msgs/action/NoSuchAction_Goal",
                                       "ptos_msgs/srv/Anything"])
def test_types_with_no_definition_on_a_topic_are_refused(type_name: str) -> None:
    with pytest.raises(UnknownTypeError):
        schema.full_definition(type_name)


def test_the_action_sections_are_its_goal_result_and_feedback() -> None:
    goal = schema.msg_text("ptos_msgs/action/MoveTo_Goal")
    result = schema.msg_text("ptos_msgs/action/MoveTo_Result")
    feedback = schema.msg_text("ptos_msgs/action/MoveTo_Feedback")
    assert "float64 target" in goal and "bool success" not in goal
    assert "bool success" in result and "int8 ERROR_FAULT=3" in result and "float64 target" not in result
    assert "float64 elapsed" in feedback and "success" not in feedback


@pytest.mark.ros
def test_record_all_topics_beside_a_running_controller(loop, tmp_path: Path, capfd) -> None:
    from ros_probe import Probe
    from std_msgs.msg import String
    from test_move_action import LOCKSTEP_DI, Mover

    from ptos_servo.nodes.recorder import RecorderNode

    loop.controller("use_sim_time:=true")
    loop.simulator(*LOCKSTEP_DI)
    probe = Probe(loop.context, topics=("controller_state",))
    recorder = RecorderNode(BagWriter(tmp_path / "bag"), None, context=loop.context,
                            node_name="record_all")
    # a topic of a type the recorder cannot record (as a type not installed here would be)
    odd = probe.node.create_publisher(String, "odd_topic", 10)
    known = recorder._writer.add_topic

    def refuse_odd(name: str, *args: object, **kwargs: object) -> None:
        if name == "/odd_topic":
            raise UnknownTypeError("no definition of the odd type")
        known(name, *args, **kwargs)

    recorder._writer.add_topic = refuse_odd  # type: ignore[method-assign]
    spun = NodeThread(recorder)
    try:
        mover = Mover(probe)
        probe.spin_until(lambda: FEEDBACK_TOPIC in recorder._topic_subscriptions, WAIT,
                         "the recorder subscribed to the feedback topic")
        handle = mover.send(3.0)
        outcome = mover.result(handle)
        assert outcome.result.success, outcome.result
        fed = len(mover.fed(handle))
        assert fed >= 3
        odd.publish(String(data="x"))
        probe.spin_until(lambda: recorder.counts.get(FEEDBACK_TOPIC, 0) >= fed, WAIT,
                         "the feedback in the bag")
        assert spun._thread.is_alive()  # the recorder's executor never stopped
    finally:
        spun._halt()
        metadata = recorder.close()
        spun.close()
        probe.close()
    names = {t.name for t in metadata.topics}
    assert {FEEDBACK_TOPIC, "/controller_state", "/encoder", "/iq_command", "/setpoint",
            "/controller/move_to/_action/status"} <= names, names
    assert "/odd_topic" not in names
    warnings = [line for line in capfd.readouterr().err.splitlines() if "not recording" in line]
    assert len(warnings) == 1 and "/odd_topic" in warnings[0] and "odd type" in warnings[0]
    decoder = MessageDecoder(BagReader(tmp_path / "bag"), prefer_schema=True)
    fed_back = [decoder(m) for m in BagReader(tmp_path / "bag").messages(
        topics=[FEEDBACK_TOPIC])]
    assert len(fed_back) >= fed
    assert all(math.isfinite(f.feedback.position) for f in fed_back)
    assert bytes(fed_back[-1].goal_id.uuid) == bytes(handle.goal_id.uuid)

"""The node's executor callbacks outlive an exception they did not foresee (Frontend._guarded):
rclpy re-raises a callback's exception out of ``spin``, which would end the node. Here over a
real rclpy context and DDS, in this process."""
import random

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import String
from std_srvs.srv import Trigger

from epigraph_vo.ros.frontend import Frontend


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=random.randint(1, 200))
    yield ctx
    ctx.try_shutdown()


def test_a_failing_subscription_callback_is_logged_and_the_spin_goes_on(context, capfd):
    node = rclpy.create_node("guard_test", context=context)
    frontend = Frontend(node)
    seen = []

    def on_message(msg):
        seen.append(msg.data)
        raise ValueError(f"unforeseen {msg.data}")

    node.create_subscription(String, "chatter", frontend._guarded(on_message), 10)
    pub = node.create_publisher(String, "chatter", 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    for i in range(3):
        pub.publish(String(data=str(i)))
        executor.spin_once(timeout_sec=2.0)  # raised ValueError out of the spin before
    assert seen == ["0", "1", "2"]
    err = capfd.readouterr().err
    assert "on_message failed, the node goes on: ValueError: unforeseen 0" in err
    assert "unforeseen 1" not in err  # throttled: one line per period
    executor.shutdown()
    node.destroy_node()


def test_once_the_context_is_down_the_exception_ends_the_spin(context):
    node = rclpy.create_node("guard_test_down", context=context)
    frontend = Frontend(node)

    def publish_after_shutdown():
        raise RuntimeError("publisher's context is invalid")

    guarded = frontend._guarded(publish_after_shutdown)
    assert guarded() is None
    context.shutdown()
    with pytest.raises(RuntimeError):
        guarded()  # run() takes it as the stop request it is
    node.destroy_node()


def test_a_failing_reset_answers_the_caller_instead_of_ending_the_node(context):
    node = rclpy.create_node("guard_test_reset", context=context)
    frontend = Frontend(node)  # never configured: no core to reset
    response = frontend._on_reset(Trigger.Request(), Trigger.Response())
    assert response.success is False and response.message.startswith("reset failed: AttributeError")
    node.destroy_node()

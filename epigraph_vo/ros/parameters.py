"""The node's ROS parameters: one per config leaf, named by its dotted path (``graph.k``), and the
QoS profiles that parameters choose."""
from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from epigraph_vo import config as config_mod
from epigraph_vo.errors import EpigraphError

RELIABILITY = {"best_effort": ReliabilityPolicy.BEST_EFFORT, "reliable": ReliabilityPolicy.RELIABLE}


def declare_config(node) -> None:
    """Declare every config leaf with its default and its comment as the description (an override
    from the command line or a parameter file of the wrong type raises rclpy's
    InvalidParameterTypeException here)."""
    docs = config_mod.docs()
    for name, value in config_mod.flatten(config_mod.Config()).items():
        node.declare_parameter(name, _ros_default(value), ParameterDescriptor(description=docs.get(name, "")))


def read_config(node, pending: dict | None = None) -> config_mod.Config:
    """The config from the node's current parameter values (with ``pending``'s in their place:
    a change not made yet), checked whole by config.py (ConfigError names the key and what it
    allows)."""
    defaults = config_mod.flatten(config_mod.Config())
    pending = pending or {}
    values = {}
    for name in defaults:
        value = pending[name] if name in pending else node.get_parameter(name).value
        if value is not None:
            values[name] = list(value) if isinstance(defaults[name], list) else value
    return config_mod.from_dict(values)


def guard_config(node, configured) -> None:
    """Refuse a change to a config parameter that would do nothing, or that does not fit.

    The config is read once, when the node is configured (``vo_node``: at start), so a
    ``ros2 param set`` afterwards would succeed and change nothing; it is refused with the
    reason instead, as a read-only parameter is. While ``configured()`` is false (a lifecycle
    node before configure, or after cleanup) a change is taken if the whole config, with it,
    passes config.py's checks, and refused with its one line where it does not. Other
    parameters (``use_sim_time``) are rclpy's and pass. Call after :func:`declare_config`.
    """
    defaults = config_mod.flatten(config_mod.Config())

    def on_set(params) -> SetParametersResult:
        mine = [p for p in params if p.name in defaults]
        if not mine:
            return SetParametersResult(successful=True)
        names = ", ".join(p.name for p in mine)
        if configured():
            return SetParametersResult(successful=False, reason=(
                f"{names}: read once, when the node is configured; restart vo_node with the new value "
                "(vo_lifecycle_node: set it while unconfigured)"))
        try:
            read_config(node, {p.name: p.value for p in mine})
        except EpigraphError as exc:  # ConfigError, or a bad extrinsic
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)


def image_qos(ros) -> QoSProfile:
    """The image and camera_info subscriptions' QoS (``ros.image_qos_*``; default: sensor data)."""
    return QoSProfile(depth=ros.image_qos_depth, reliability=RELIABILITY[ros.image_qos_reliability],
                      history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)


def reliable_qos(depth: int = 10) -> QoSProfile:
    """The outputs' QoS (CONVENTIONS.md: outputs are reliable)."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


def _ros_default(value):
    """A ROS parameter default for a config leaf; an empty list is declared as a typed array."""
    if isinstance(value, list):
        if not value:
            return Parameter.Type.DOUBLE_ARRAY
        if all(isinstance(v, str) for v in value):
            return list(value)
        return [float(v) for v in value]
    return value

"""What every node of the package shares: typed parameter declaration and the Jazzy main.

Parameters are declared one by one with a description (never automatically from
overrides, so a typo in a params file is an error, not a silent new parameter), and frozen
by the node into a dataclass that the core receives.
"""
from __future__ import annotations

from typing import Callable, Iterable, Optional, Tuple

#: A parameter: (name, default value (its type is the parameter's type), description).
Parameter = Tuple[str, object, str]


def declare(node, parameters: Iterable[Parameter]) -> dict:
    """Declare typed parameters with descriptions on ``node``; their values by name."""
    from rcl_interfaces.msg import ParameterDescriptor
    values = {}
    for name, default, description in parameters:
        node.declare_parameter(name, default, ParameterDescriptor(description=description))
        values[name] = node.get_parameter(name).value
    return values


def run_node(factory: Callable, args=None, spin: Optional[Callable] = None,
             errors: Tuple[type, ...] = ()) -> int:
    """``main()`` of a node, after ros2/demos@jazzy: init, spin, clean shutdown.

    Args:
        factory: Builds the node (after ``rclpy.init``).
        spin: Spins it (default ``rclpy.spin``).
        errors: Exceptions that mean bad configuration: printed as one ``error:`` line,
            exit status 2.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    rclpy.init(args=args)
    node = None
    try:
        node = factory()
        (spin or rclpy.spin)(node)
        return 0
    except errors as exc:
        print(f'error: {exc}', flush=True)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def publishers(node, topics) -> dict:
    """A publisher per interface topic (its type and QoS from :mod:`ftc_ros.interfaces`),
    by topic name."""
    from ftc_ros import interfaces as itf
    return {t.name: node.create_publisher(itf.message_class(t), t.name, itf.qos_profile(t))
            for t in topics}


def subscribe(node, handlers, *, depth: Optional[int] = None, raw: bool = False) -> None:
    """Subscribe ``node`` to each (topic, callback) with the topic's type and QoS."""
    from ftc_ros import interfaces as itf
    for topic, callback in handlers:
        node.create_subscription(itf.message_class(topic), topic.name, callback,
                                 itf.qos_profile(topic, depth), raw=raw)


def decoded(node, topic, msg, convert: Callable = lambda rows: rows):
    """``convert`` of the message's rows, or None (logged) when it does not match the
    topic's layout or the conversion rejects it."""
    from ftc_ros.interfaces import InterfaceError
    try:
        return convert(topic.layout.decode(msg, topic.name))
    except InterfaceError as exc:
        node.get_logger().error(f'ignored: {exc}')
        return None

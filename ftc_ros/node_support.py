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

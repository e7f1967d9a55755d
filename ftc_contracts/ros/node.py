"""What every node of the package shares: typed parameter declaration and the Jazzy main.

Parameters are declared one by one with a description (never automatically from
overrides, so a typo in a params file is an error, not a silent new parameter), and frozen
by the node into a dataclass that the core receives.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
import time

from ftc_contracts.console import error
from ftc_contracts.ros import interfaces as itf
from ftc_contracts.ros.interfaces import InterfaceError

#: A parameter: (name, default value (its type is the parameter's type), description).
Parameter = tuple[str, object, str]


class ParameterError(ValueError):
    """A node's parameters, as given on the command line or in a params file, are wrong: an
    unknown name or a value of the wrong type. The message names the parameter."""


def declare(node, parameters: Iterable[Parameter]) -> dict:
    """Declare typed parameters with descriptions on ``node``; their values by name.

    Raises:
        ParameterError: An override (``-p NAME:=VALUE`` or a params file) has the wrong type
            for its parameter, or names a parameter the node does not declare.
    """
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import ParameterException
    values = {}
    for name, default, description in parameters:
        try:
            # read-only: the nodes read them once, at start; a `ros2 param set` later would
            # be taken and do nothing, so it is refused (restart the node to change one)
            node.declare_parameter(name, default, ParameterDescriptor(description=description,
                                                                      read_only=True))
        except ParameterException as exc:
            raise ParameterError(f'parameter {name!r}: {exc}') from None
        values[name] = node.get_parameter(name).value
    # rclpy keeps the node's overrides without declaring them; one the node never declares
    # would be ignored in silence. QoS overrides are rclpy's own, read per publisher.
    unknown = sorted(n for n in getattr(node, '_parameter_overrides', {})
                     if not node.has_parameter(n) and not n.startswith('qos_overrides.'))
    if unknown:
        raise ParameterError(
            f'unknown parameter(s) {", ".join(map(repr, unknown))} for node '
            f'{node.get_name()!r}; expected some of: {", ".join(sorted(values))}')
    return values


def default_sim_time(node) -> None:
    """``use_sim_time`` true unless it was given (a params file, ``-p``, the overrides): the
    node's clock is then the simulator's /clock, as the interfaces have it."""
    from rclpy.parameter import Parameter as RosParameter
    if 'use_sim_time' not in getattr(node, '_parameter_overrides', {}):
        node.set_parameters([RosParameter('use_sim_time', value=True)])


def stray_arguments(args: Sequence[str] | None) -> list[str]:
    """The command line's arguments outside ``--ros-args ... [--]``: a node takes its
    settings as ROS parameters only, so any other is a mistake (``--scenario x`` would be
    ignored, and the node run on its defaults)."""
    import sys
    stray, in_ros = [], False
    for a in list(sys.argv[1:] if args is None else args):
        if a == '--ros-args':
            in_ros = True
        elif in_ros and a == '--':
            in_ros = False
        elif not in_ros:
            stray.append(a)
    return stray


def wants_help(args: Sequence[str] | None) -> bool:
    """True when the command line asks for help (``-h`` or ``--help`` before ``--ros-args``)."""
    import sys
    argv = list(sys.argv[1:] if args is None else args)
    if '--ros-args' in argv:
        argv = argv[:argv.index('--ros-args')]
    return '-h' in argv or '--help' in argv


def usage(executable: str, doc: str, parameters: Iterable[Parameter]) -> str:
    """A node's ``--help``: what it is, how to run it, its parameters and its topics (those
    of ``executable`` in :data:`ftc_contracts.ros.interfaces.NODES`)."""
    topics = itf.NODES[executable]
    lines = [doc.strip(), '',
             f'usage: {executable} [--ros-args [-p NAME:=VALUE ...] [--params-file FILE]]',
             '', 'parameters:']
    for name, default, description in parameters:
        lines.append(f'  {name} ({type(default).__name__}, default {default!r}): '
                     f'{description}')
    lines += ['', 'publishes:'] + [f'  {t.name} [{t.msg_type}]' for t in topics.publishes]
    lines += ['', 'subscribes:'] + [f'  {t.name} [{t.msg_type}]' for t in topics.subscribes]
    return '\n'.join(lines)


def run_node(factory: Callable, args=None, spin: Callable | None = None,
             errors: tuple[type, ...] = (), help_text: str | None = None, *,
             prog: str) -> int:
    """``main()`` of a node, after ros2/demos@jazzy: init, spin, clean shutdown.

    With ``-h`` or ``--help`` (before any ``--ros-args``) it prints ``help_text`` and returns
    0 without starting anything; any other argument outside ``--ros-args`` is refused
    (exit status 2) before anything starts.

    SIGINT and SIGTERM only ask the node to stop (rclpy's own handlers are off): the spin
    loop ends after the callback in progress, and ``destroy_node`` runs in full, so the
    recorder closes its bag and a learning agent saves its table, never cut mid-write.

    Args:
        factory: Builds the node (after ``rclpy.init``).
        spin: ``spin(node, stop)`` spins until it is done or ``stop`` (a
            ``threading.Event``) is set; default :func:`spin_until_stopped`.
        errors: Exceptions that mean bad configuration: printed as one ``<prog>: error:`` line
            on stderr, exit status 2, as are :class:`ParameterError` and ROS arguments that
            rcl refuses (a params file it cannot read or parse).
        prog: The node's executable (``agent``), which begins each such line.
    """
    if help_text is not None and wants_help(args):
        print(help_text)
        return 0
    stray = stray_arguments(args)
    if stray:
        error(prog,
              f'unexpected argument(s) {" ".join(map(repr, stray))}: a node takes '
              'its settings as ROS parameters (--ros-args -p NAME:=VALUE, --params-file '
              'FILE; -h for them)')
        return 2
    import signal
    import threading

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.exceptions import InvalidParameterTypeException
    stop = threading.Event()
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:
        error(prog, f'the ROS arguments: {exc}')
        return 2
    previous = {sig: signal.signal(sig, lambda *_: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        node = factory()
        (spin or spin_until_stopped)(node, stop)
        return 0
    except (ParameterError, InvalidParameterTypeException, *errors) as exc:
        error(prog, str(exc))   # rclpy's: use_sim_time:=1
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def spin_until_stopped(node, stop, done: Callable[[], bool] = lambda: False) -> None:
    """Spin ``node`` until ``stop`` is set or ``done()`` is true."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while rclpy.ok(context=node.context) and not stop.is_set() and not done():
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.remove_node(node)


def publishers(node, topics) -> dict:
    """A publisher per interface topic (its type and QoS from :mod:`ftc_contracts.ros.interfaces`),
    by topic name."""
    return {t.name: node.create_publisher(itf.message_class(t), t.name, itf.qos_profile(t))
            for t in topics}


class SubscriberGate:
    """Holds a node's first publications until its publishers are matched.

    A message published before a subscriber's DDS endpoint has matched is lost to it (a
    TRANSIENT_LOCAL topic of depth 1 keeps only the latest), so a recorder that started
    first can still miss the first cycles of a plan or command topic.  The gate opens, and
    stays open, once every publisher has at least ``count`` matched subscriptions, or once
    ``timeout_s`` (wall) has passed since it was made; ``count`` 0 opens it at once.  In
    lockstep a closed gate costs nothing but time: the simulator re-sends the state, and
    the node answers once the gate opens.
    """

    def __init__(self, node, pubs: Sequence, count: int, timeout_s: float):
        self._node, self._pubs, self._count = node, list(pubs), count
        self._deadline = time.monotonic() + timeout_s
        self._open = count <= 0

    def is_open(self) -> bool:
        """True once the publishers are matched or the timeout has passed."""
        if not self._open:
            matched = min(p.get_subscription_count() for p in self._pubs)
            if matched >= self._count:
                self._open = True
            elif time.monotonic() > self._deadline:
                self._open = True
                self._node.get_logger().warn(
                    f'publishing with {matched} of {self._count} expected subscribers '
                    '(timeout)')
        return self._open


def subscribe(node, handlers, *, depth: int | None = None, raw: bool = False) -> None:
    """Subscribe ``node`` to each (topic, callback) with the topic's type and QoS."""
    for topic, callback in handlers:
        node.create_subscription(itf.message_class(topic), topic.name, callback,
                                 itf.qos_profile(topic, depth), raw=raw)


def decoded(node, topic, msg, convert: Callable = lambda rows: rows):
    """``convert`` of the message's rows, or None (logged) when it does not match the
    topic's layout or the conversion rejects it."""
    try:
        return convert(topic.layout.decode(msg, topic.name))
    except InterfaceError as exc:
        node.get_logger().error(f'ignored: {exc}')
        return None

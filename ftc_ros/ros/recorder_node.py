"""ROS 2 recorder node: every interface topic into a rosbag2 bag, through ``rosbags``.

    recorder --ros-args -p bag_path:=runs/moderate_s1 -p storage:=mcap

There is no ``ros2 bag`` here (no rosbag2 wheels), so this node records: it subscribes to
every topic of :data:`ftc_contracts.ros.interfaces.TOPICS` as serialized CDR (``raw=True``,
with each topic's own QoS) and writes the bytes unchanged, with the message definitions
embedded, to a rosbag2 bag (MCAP by default, or sqlite3), version 9: ``ros2 bag info``,
Foxglove and PlotJuggler open it.  Timestamps are the node clock (the simulator's
``/clock`` under ``use_sim_time``), ns.  Each topic's connection carries the QoS its
publishers offer (``offered_qos_profiles``), so a replay offers the latched topics latched.
The bag is closed (and so complete) when the node shuts down; until then, every
``flush_period_s`` of wall time the messages held in memory go to the file (MCAP: the
chunk is closed and the file flushed; sqlite3: a commit), so a recorder killed with SIGKILL
loses at most that long of messages (``recover_bag`` makes an MCAP bag of the rest).
"""
from __future__ import annotations

import math
from pathlib import Path
import time

from rclpy.node import Node

from ftc_contracts.config import ConfigError
from ftc_contracts.ros import interfaces as itf
from ftc_contracts.ros.node import declare, default_sim_time, run_node, subscribe, usage

STORAGES = ('mcap', 'sqlite3')

PARAMETERS = (
    ('bag_path', '', 'Bag folder to create (must not exist); empty: '
                     'ftc_bag_<date>_<time> in the working directory.'),
    ('storage', 'mcap', "Storage plugin: 'mcap' or 'sqlite3'."),
    ('flush_period_s', 1.0, 'Wall time between writes of the messages held in memory to the '
                            'bag file, s (what a killed recorder loses at most); 0: only '
                            'when the bag is closed.'),
)


def offered_qos(topic: itf.Topic) -> list:
    """The topic's QoS (:func:`itf.qos_profile`, the publishers') as rosbags writes it."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    profile = itf.qos_profile(topic)
    unset = QosTime(0, 0)          # rmw's "unspecified": the middleware's default
    return [Qos(QosHistory(int(profile.history)), int(profile.depth),
                QosReliability(int(profile.reliability)), QosDurability(int(profile.durability)),
                unset, unset, QosLiveliness(int(profile.liveliness)), unset, False)]


def flush(writer) -> None:
    """Write what the open rosbags ``writer`` holds in memory to its file: the MCAP
    writer's pending chunk (closed early; a chunk of any size is valid MCAP), the sqlite3
    writer's open transaction."""
    storage = writer.storage
    if hasattr(storage, 'close_chunk'):
        if storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()
    elif hasattr(storage, 'conn'):
        storage.conn.commit()


def open_writer(path: Path, storage: str):
    """An open rosbags ``Writer`` for ``path`` and the Jazzy typestore."""
    from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
    if storage not in STORAGES:
        raise ConfigError(f"parameter 'storage': {storage!r} is not one of {STORAGES}")
    exists = ConfigError(f"parameter 'bag_path': {path} exists; a bag is never overwritten")
    if path.exists():
        raise exists
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    try:   # rosbags makes the folder, refusing one that exists (another recorder's, since)
        writer = Writer(path, version=9, storage_plugin=plugin)
        writer.open()
    except WriterError:
        raise exists from None
    except OSError as exc:
        raise ConfigError(f"parameter 'bag_path': {path} cannot be made ({exc})") from None
    return writer


def typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


class RecorderNode(Node):
    """The recorder node (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('ftc_recorder', **kwargs)
        values = declare(self, PARAMETERS)
        default_sim_time(self)          # the bag's stamps are simulation time
        self.path = Path(values['bag_path'] or time.strftime('ftc_bag_%Y%m%d_%H%M%S'))
        period = values['flush_period_s']
        if not (math.isfinite(period) and period >= 0):   # before the bag folder is made
            raise ConfigError(f"parameter 'flush_period_s': {period} is not a number of "
                              'seconds >= 0')
        self.writer = open_writer(self.path, values['storage'])
        store = typestore()
        self.counts = {}
        self._connections = {}
        for topic in itf.TOPICS:   # recorded under the names the node resolves them to
            self._connections[topic.name] = self.writer.add_connection(
                self.resolve_topic_name(topic.name), topic.msg_type, typestore=store,
                offered_qos_profiles=offered_qos(topic))
            self.counts[topic.name] = 0
        if period > 0:
            from rclpy.clock import Clock, ClockType
            flush(self.writer)         # the file's header and connections, at once
            self.create_timer(period, lambda: self.writer and flush(self.writer),
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        subscribe(self, [(t, self._callback(t.name)) for t in itf.TOPICS],
                  depth=itf.RECORDER_DEPTH, raw=True)
        self.get_logger().info(f'recording {len(itf.TOPICS)} topics to {self.path} '
                               f'({values["storage"]})')

    def _callback(self, name: str):
        def write(data: bytes) -> None:
            stamp = self.get_clock().now().nanoseconds
            self.writer.write(self._connections[name], stamp, data)
            self.counts[name] += 1
        return write

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
            self.get_logger().info(f'bag {self.path} closed: {sum(self.counts.values())} '
                                   'messages')

    def destroy_node(self):
        self.close()
        return super().destroy_node()


def main(args=None) -> int:
    return run_node(RecorderNode, args, errors=(ConfigError,),
                    help_text=usage('recorder', __doc__, PARAMETERS), prog='recorder')


if __name__ == '__main__':
    import sys
    sys.exit(main())

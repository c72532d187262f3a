"""
Record live topics into a bag over DDS, as ``ros2 bag record -s mcap TOPIC...`` does.

The PyPI ROS wheels have no ``ros2 bag``; :class:`TopicRecorder` subscribes to the given
topics in a context of its own (a background thread spins it), takes each message as the
serialized CDR bytes the middleware delivers (``raw=True``, no decoding) and appends it
with its receive time as ``log_time`` to a :class:`~rotor_monitor.bag.writer.BagWriter`.
As rosbag2's recorder, it subscribes once a publisher of the topic is discovered, with
the publishers' reliability (best effort if any publisher is best effort) and stores the
QoS they offer.
"""

from __future__ import annotations

import importlib
import threading
import time
from typing import Any, Dict, List, Mapping, Optional, Sequence

from rotor_monitor.bag.reader import qualified
from rotor_monitor.bag.schemas import OfferedQos
from rotor_monitor.bag.writer import BagWriter


def message_class(type_name: str) -> type:
    """Return the rclpy message class of a type name such as ``sensor_msgs/msg/JointState``."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


class TopicRecorder:
    """
    A background recorder of topics into a new bag directory.

    Parameters
    ----------
    path : str
        Bag directory to create (must not exist).
    topics : sequence of str
        Topics to record.
    domain_id : int
        DDS domain.
    depth : int
        History depth of the subscriptions.
    types : mapping, optional
        Topic -> type name of topics to subscribe to at once, reliably, instead of after
        discovering a publisher (which loses what a new publisher sends before it is
        discovered, as ``ros2 bag record`` does).

    """

    def __init__(self, path: str, topics: Sequence[str], domain_id: int,
                 depth: int = 1000, types: Optional[Mapping[str, str]] = None) -> None:
        """Create the bag and the node; start spinning."""
        from rotor_monitor.ros.background import BackgroundNode

        self.bag = BagWriter(path)
        self.topics = [qualified(t) for t in topics]
        self.depth = depth
        self.counts: Dict[str, int] = dict.fromkeys(self.topics, 0)
        self._lock = threading.Lock()
        self._bg = BackgroundNode('rotor_monitor_recorder', domain_id, period_s=0.02,
                                  each_pass=self._subscribe_new)
        self._node = self._bg.node
        self._subscribed: List[str] = []
        self._pending: Dict[str, str] = {qualified(t): n for t, n in (types or {}).items()}
        for topic, type_name in self._pending.items():
            self._subscribe(topic, type_name, True)
        self._stop = self._bg.stopping
        self._bg.start()

    def _subscribe_new(self) -> None:
        from rclpy.qos import ReliabilityPolicy

        for topic in self.topics:
            if topic in self._subscribed:
                continue
            infos = self._node.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            self._subscribe(topic, infos[0].topic_type, all(
                i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos))

    def _offered(self, topic: str) -> List[OfferedQos]:
        from rclpy.qos import ReliabilityPolicy
        return [OfferedQos(reliable=i.qos_profile.reliability == ReliabilityPolicy.RELIABLE)
                for i in self._node.get_publishers_info_by_topic(topic)] or [OfferedQos()]

    def _subscribe(self, topic: str, type_name: str, reliable: bool) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        qos = QoSProfile(depth=self.depth, reliability=ReliabilityPolicy.RELIABLE
                         if reliable else ReliabilityPolicy.BEST_EFFORT)
        self._node.create_subscription(message_class(type_name), topic,
                                       self._callback(topic, type_name), qos, raw=True)
        self._subscribed.append(topic)

    def _callback(self, topic: str, type_name: str) -> Any:
        def store(data: bytes) -> None:
            t = time.time_ns()
            with self._lock:
                if self._stop.is_set():
                    return
                if topic in self._pending or self.counts[topic] == 0:
                    # The channel is created with the first message, when the offering
                    # publishers are known.
                    self._pending.pop(topic, None)
                    self.bag.add_topic(topic, type_name, self._offered(topic))
                self.bag.write_serialized(topic, data, t)
                self.counts[topic] += 1
        return store

    def subscribed(self) -> List[str]:
        """Return the topics subscribed so far."""
        return list(self._subscribed)

    def close(self, timeout: Optional[float] = 5.0) -> BagWriter:
        """Stop, close the bag (complete afterwards) and the node; return the writer."""
        self._bg.stop(timeout)
        with self._lock:
            self.bag.close()
        self._bg.close(timeout)
        return self.bag

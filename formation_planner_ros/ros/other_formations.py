"""
Other formations in the same ROS graph: their paths as moving obstacles, and who yields.

Several formations share one ROS graph, each with its own ``replanner`` in a
namespace of its own (``/alpha``, ``/bravo``). A replanner reads the paths
the others publish (parameter ``other_paths``: topics
``<namespace>/<drone>/planned_path``, each pose stamped with the time the
drone should be there) and, when it *yields* to their formation, plans so
that every one of its drones keeps ``d_min`` from each of those drones: a
received path becomes a
:class:`~formation_planner_ros.core.stamped_polyline.StampedPolyline` on the
node clock, straight between its stamps (as the drone following it flies),
held at its ends.

Who yields: every replanner publishes its ``priority`` (lower number =
higher priority) latched on ``formation_priority`` (``std_msgs/Int32``) in
its namespace, and reads ``<namespace>/formation_priority`` of each other
formation (the namespace of a path topic is the topic without its last two
tokens). A formation yields to another whose priority is higher, or equal
with a namespace that sorts first (a strict order, so of two formations
exactly one yields and they never chase each other), or not known and
without a priority publisher (a publisher of paths that does not
deconflict itself is always avoided). While the other's priority publisher
exists but its latched message has not arrived yet (discovery), the other
is not yielded to: the message is on its way and decides. The formation
that does not yield ignores the other's paths. A path of a
formation this one yields to, or a priority that changes who yields, asks
for a replan. An empty path removes that drone's obstacle. No planning here.
"""

from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from formation_planner_ros.core.curves import Curve, Shifted
from formation_planner_ros.core.model import MAX_FLIGHT_S
from formation_planner_ros.core.stamped_polyline import StampedPolyline
from formation_planner_ros.ros.conversions import (
    EmptyPathError, MessageError, path_bytes_to_arrays)
from formation_planner_ros.ros.path_wire import NS_PER_S
from formation_planner_ros.ros.qos import PATH_QOS, PRIORITY_QOS
from formation_planner_ros.ros.qos_watch import publisher_events, subscription_events
from nav_msgs.msg import Path
import numpy as np
from std_msgs.msg import Int32

#: Topic of a formation's priority, relative to its namespace.
PRIORITY_TOPIC = 'formation_priority'
#: Suffix of a drone's path topic; an other formation's drone is named without it.
PATH_SUFFIX = '/planned_path'


def formation_of(topic: str) -> str:
    """Return the namespace of the formation of a path topic (``/bravo/uav1/x`` -> ``/bravo``)."""
    tokens = topic.strip('/').split('/')
    return '/' + '/'.join(tokens[:-2]) if len(tokens) > 2 else '/'


def priority_topic(namespace: str) -> str:
    """Return the priority topic of the formation in ``namespace``."""
    return namespace.rstrip('/') + '/' + PRIORITY_TOPIC


def yields_to(own_namespace: str, own_priority: int, other_namespace: str,
              other_priority: Optional[int]) -> bool:
    """
    Return True when the own formation yields to (plans around) the other one.

    Lower number = higher priority; equal priorities: the namespace that
    sorts first wins; an unknown other priority (``None``): yield.
    """
    if other_priority is None:
        return True
    return (other_priority, other_namespace) < (own_priority, own_namespace)


@dataclass(frozen=True)
class OtherPath:
    """A drone path of another formation: stamps [s] on the node clock, positions [m]."""

    formation: str
    t_s: np.ndarray
    xy: np.ndarray
    start_s: float
    curve: StampedPolyline


class OtherFormations:
    """The subscriptions to other formations' paths and priorities; see the module docstring."""

    def __init__(self, node, topics: Sequence[str], priority: int, frame_id: str, lock,
                 on_change: Callable[[], None], on_reject: Callable[[List[str]], None],
                 callback_group=None) -> None:
        """
        Subscribe ``node`` to the path ``topics`` and their formations' priorities.

        ``priority`` is the own formation's; paths not in ``frame_id`` are
        rejected (``on_reject(reasons)``); ``on_change()`` is called, with
        ``lock`` held, whenever the obstacles this formation yields to
        change. Paths of the own namespace are ignored (with a warning).
        """
        self._node = node
        self._own = node.get_namespace()
        self._priority = int(priority)
        self._frame_id = frame_id
        self._lock = lock
        self._on_change = on_change
        self._on_reject = on_reject
        self._paths: Dict[str, OtherPath] = {}
        self._priorities: Dict[str, int] = {}
        self.received = 0
        self._entities: List[object] = []
        resolved = []
        for topic in topics:
            name = node.resolve_topic_name(topic)
            if formation_of(name) == self._own:
                node.get_logger().warning(f'other_paths: {name} is a path of this formation '
                                          f'({self._own}): ignored')
            elif name not in resolved:
                resolved.append(name)
        self.topics: Tuple[str, ...] = tuple(resolved)
        for name in self.topics:
            self._entities.append(node.create_subscription(
                Path, name, lambda data, t=name: self._on_path(t, data), PATH_QOS,
                callback_group=callback_group, raw=True, event_callbacks=subscription_events()))
        for formation in sorted({formation_of(t) for t in self.topics}):
            self._entities.append(node.create_subscription(
                Int32, priority_topic(formation),
                lambda msg, f=formation: self._on_priority(f, msg), PRIORITY_QOS,
                callback_group=callback_group, event_callbacks=subscription_events()))
        self._publisher = node.create_lifecycle_publisher(Int32, PRIORITY_TOPIC, PRIORITY_QOS,
                                                          event_callbacks=publisher_events())

    # ------------------------------------------------------------------ reading

    def formations(self) -> List[str]:
        """Return the namespaces of the other formations."""
        return sorted({formation_of(t) for t in self.topics})

    def yielding_to(self) -> List[str]:
        """Return the formations this one yields to now."""
        with self._lock:
            return [f for f in self.formations() if self._yields(f)]

    def obstacles(self, handover_s: float) -> Tuple[List[Tuple[str, Curve]],
                                                    Dict[str, Tuple[np.ndarray, np.ndarray]]]:
        """
        Return the drones this formation yields to, from the handover ``handover_s`` [s] on.

        As ``(curves, samples)``: named curves on the handover's clock (its
        time 0 = ``handover_s`` on the node clock) for the planner, and the
        stamps [s] (same clock) and positions [m] they come from for the
        safety gate; each drone is named by its path topic without
        ``/planned_path``.
        """
        with self._lock:
            paths = {t: p for t, p in self._paths.items() if self._yields(p.formation)}
        curves: List[Tuple[str, Curve]] = []
        samples = {}
        for topic in sorted(paths):
            path = paths[topic]
            name = topic[:-len(PATH_SUFFIX)] if topic.endswith(PATH_SUFFIX) else topic
            curves.append((name, Shifted(path.curve, handover_s - path.start_s)))
            samples[name] = (path.t_s - handover_s, path.xy)
        return curves, samples

    # ------------------------------------------------------------------ changes

    def publish_priority(self) -> None:
        """Publish the own priority (latched; dropped while the node is not active)."""
        self._publisher.publish(Int32(data=self._priority))

    def set_priority(self, priority: int) -> None:
        """Change the own priority: publish it, replan when it changes who yields."""
        with self._lock:
            before = self.yielding_to()
            self._priority = int(priority)
            if self.yielding_to() != before and self._paths:
                self._on_change()
        self.publish_priority()

    def destroy(self) -> None:
        """Destroy the subscriptions and the priority publisher."""
        for entity in self._entities:
            self._node.destroy_subscription(entity)
        self._node.destroy_lifecycle_publisher(self._publisher)
        self._entities = []

    # ---------------------------------------------------------------- callbacks

    def _yields(self, formation: str) -> bool:
        known = self._priorities.get(formation)
        if known is None and self._node.count_publishers(priority_topic(formation)) > 0:
            return False   # its priority is on its way (latched): it decides
        return yields_to(self._own, self._priority, formation, known)

    def _on_path(self, topic: str, data: bytes) -> None:
        try:
            frame_id, start_ns, t, xy, _ = path_bytes_to_arrays(data, yaw=False)
            if frame_id != self._frame_id:
                raise MessageError(f'frame {frame_id!r} is not the planning frame '
                                   f'{self._frame_id!r}')
            t_s = start_ns / NS_PER_S + t
            offset_s = start_ns / NS_PER_S - self._node.get_clock().now().nanoseconds / NS_PER_S
            if abs(offset_s) > MAX_FLIGHT_S:
                raise MessageError(f"its stamps start {offset_s:+.3g} s from this node's clock "
                                   '(another clock? use_sim_time on one side only?)')
            start_s, curve = StampedPolyline.from_stamps(t_s, xy)
            path: Optional[OtherPath] = OtherPath(formation_of(topic), t_s, xy, start_s, curve)
        except EmptyPathError:
            path = None                   # the other drone has no plan (any more)
        except ValueError as err:
            self._on_reject([f'{topic}: {err}'])
            return
        with self._lock:
            self.received += 1
            old = self._paths.pop(topic, None)
            if path is not None:
                self._paths[topic] = path
            if (path is not None or old is not None) and self._yields(formation_of(topic)):
                self._on_change()

    def _on_priority(self, formation: str, msg: Int32) -> None:
        with self._lock:
            before = self._yields(formation)
            self._priorities[formation] = int(msg.data)
            after = self._yields(formation)
            if before != after and any(p.formation == formation for p in self._paths.values()):
                self._on_change()
        if before != after:
            self._node.get_logger().info(
                f'{formation} has priority {msg.data} (this formation {self._priority}): '
                + ('yielding to it' if after else 'not yielding to it'))

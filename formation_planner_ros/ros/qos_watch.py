"""
Endpoints that cannot talk to a node's topics, told once each: the QoS and type checks.

rclpy gives every publisher and subscription two event handlers by default
(incompatible QoS, incompatible type) that log when a peer cannot be
matched. Each is a waitable that the executor adds to its wait set, tests
and takes apart in Python at every wake-up: the replanner's 16 endpoints
brought 32 of them, 0.46 of the 0.79 ms an idle ``spin_once`` took on
this project's 2-core test machine. A replanner that receives four drones'
poses and ``/clock`` at 50 Hz wakes about 250 times a second, and that time
is taken from its planning thread (both need the interpreter).

The replanner and the mock formation (the nodes of a closed loop, woken at
the rate of the poses) therefore create their publishers and subscriptions
without those handlers (:func:`publisher_events`,
:func:`subscription_events`) and check their peers from the ROS graph
instead, once a :data:`WATCH_PERIOD_S` (:class:`QosWatch`); the other nodes,
woken seldom, keep rclpy's. A peer whose QoS cannot match
(``rclpy.qos.qos_check_compatible`` says ERROR, on the QoS both endpoints
have in the graph) or whose message type differs is logged once as a WARN
that names the topic, the peer node and what is wrong; a peer that goes
away and comes back is told again.
"""

from typing import Callable, Dict, List, Optional, Set, Tuple

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import qos_check_compatible, QoSCompatibility

#: Each topic's peers are checked this often [s] (steady time) ...
WATCH_PERIOD_S = 1.0
#: ... a slice of the topics at a time: the timer ticks this many times a period.
WATCH_SLICES = 10
#: The node name the graph gives an endpoint whose node is not discovered yet.
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


def publisher_events() -> PublisherEventCallbacks:
    """Return the event callbacks of a publisher of this package: none (see the module doc)."""
    return PublisherEventCallbacks(use_default_callbacks=False)


def subscription_events() -> SubscriptionEventCallbacks:
    """Return the event callbacks of a subscription of this package: none (module doc)."""
    return SubscriptionEventCallbacks(use_default_callbacks=False)


def _node_name(info) -> str:
    """Return the fully qualified name of the node of a graph endpoint."""
    return f'{info.node_namespace.rstrip("/")}/{info.node_name}'


def mismatch(own_is_publisher: bool, own, peer) -> Optional[str]:
    """
    Return what keeps the endpoint ``peer`` from this node's endpoint ``own``, or None.

    Both are ``TopicEndpointInfo`` of the ROS graph (their QoS as the
    middleware reports them: compared in the same terms); ``peer`` is on
    the other side, a subscription of this node's publisher or a publisher
    of its subscription.
    """
    role = 'subscription' if own_is_publisher else 'publisher'
    if peer.topic_type != own.topic_type:
        return (f'{role} of {_node_name(peer)} uses type {peer.topic_type}, this node '
                f'{"publishes" if own_is_publisher else "subscribes"} {own.topic_type}: no '
                'message passes')
    offered, requested = (own, peer) if own_is_publisher else (peer, own)
    compatibility, reason = qos_check_compatible(offered.qos_profile, requested.qos_profile)
    if compatibility != QoSCompatibility.ERROR:
        return None
    why = '; '.join(part.strip().removeprefix('ERROR:').strip().lower()
                    for part in reason.split(';') if part.strip())
    return f'{role} of {_node_name(peer)} has a QoS that cannot match ({why}): no message passes'


class QosWatch:
    """
    Tells, once each, the peers of a node's topics that cannot match (module doc).

    It watches the node's publishers and subscriptions that have no event
    handlers of their own (those made with :func:`publisher_events` and
    :func:`subscription_events`; rclpy's own, such as ``/parameter_events``,
    keep its default ones) on a timer of steady time: each topic once a
    :data:`WATCH_PERIOD_S`, one in :data:`WATCH_SLICES` of them a tick, so
    that a formation of 64 drones (about 200 topics, 0.15 ms each) does not
    hold the executor for 30 ms at once. While ``busy()`` (the replanner:
    a plan is running) a tick does nothing, for at most a period: the graph
    queries need the interpreter, which the plan needs more (the executor
    thread of a replanner of 64 drones was in them in about 16 % of py-spy's
    samples, its planning thread waiting for the interpreter meanwhile).
    """

    def __init__(self, node: Node, callback_group=None,
                 guard: Callable[[Callable], Callable] = lambda check: check,
                 busy: Callable[[], bool] = lambda: False) -> None:
        """Watch the peers of ``node``'s endpoints from now on (``guard`` wraps each check)."""
        self._node = node
        self._told: Dict[Tuple[str, bool], Set[bytes]] = {}    # pairs told, per endpoint
        self._tick = 0
        self._busy = busy
        self._waited = 0        # ticks in a row that waited for the node
        self.timer = node.create_timer(WATCH_PERIOD_S / WATCH_SLICES, guard(self.check),
                                       callback_group=callback_group,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _topics(self) -> List[Tuple[bool, str]]:
        """Return ``(is publisher, topic)`` of every watched endpoint, sorted."""
        return sorted({(isinstance(e, Publisher), e.topic_name)
                       for e in [*self._node.publishers, *self._node.subscriptions]
                       if not e.event_handlers})

    def check(self) -> List[str]:
        """Log (WARN) and return the mismatches of this tick's topics not told before."""
        if self._waited < WATCH_SLICES and self._busy():
            self._waited += 1
            return []
        self._waited = 0
        node = self._node
        name, namespace = node.get_name(), node.get_namespace()
        topics = self._topics()[self._tick % WATCH_SLICES::WATCH_SLICES]
        self._tick += 1
        out = []
        for is_publisher, topic in topics:
            publishers = node.get_publishers_info_by_topic(topic)
            subscriptions = node.get_subscriptions_info_by_topic(topic)
            mine, peers = (publishers, subscriptions) if is_publisher else \
                (subscriptions, publishers)
            told = self._told.get((topic, is_publisher), set())
            seen = set()
            for own in mine:
                if (own.node_name, own.node_namespace) != (name, namespace):
                    continue
                for peer in peers:
                    key = bytes(own.endpoint_gid) + bytes(peer.endpoint_gid)
                    seen.add(key)
                    if peer.node_name == UNKNOWN_NODE:
                        continue        # discovered before its node: told once it is known
                    why = None if key in told else mismatch(is_publisher, own, peer)
                    if why is not None:
                        told.add(key)
                        out.append(f'{topic}: {why}')
            self._told[(topic, is_publisher)] = told & seen   # gone and back: told again
        for text in out:
            node.get_logger().warning(text)
        return out

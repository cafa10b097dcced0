"""An rclpy node that no executor spins: its subscriptions are read by polling (the live view's, apps/foxglove_bridge).

:class:`PolledReader` owns its own rclpy context on a DDS domain and one node without parameter services. Its
subscriptions have no callback to run and no QoS event handlers (nothing would ever check them); :meth:`take_newest`
takes what a reader holds with the call rclpy's executor makes (``Executor._take_subscription``), without the wait set
it builds first: a poll takes from every reader in turn, and a reader with nothing yet simply gives None. Raw
subscriptions hand over the serialised CDR, nothing deserialised.
"""

from __future__ import annotations

import importlib


class PolledReader:
    """The node ``name`` in its own rclpy context on ``domain_id`` (see the module docstring)."""

    def __init__(self, name: str, domain_id: int) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions

        self.context = Context()
        # the runner handles SIGINT itself (it stops the nodes first), so rclpy installs no handler
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        try:
            # no executor spins this node, and it has no parameters: no parameter services
            self.node = rclpy.create_node(name, context=self.context, start_parameter_services=False)
        except BaseException:
            rclpy.try_shutdown(context=self.context)
            raise

    def subscribe(self, msgtype: str, topic: str, depth: int, reliable: bool, transient_local: bool, raw: bool):
        """A subscription to ``topic`` of ``msgtype`` (``'pkg/msg/Name'``) with that QoS, for :meth:`take_newest`."""
        from rclpy.event_handler import SubscriptionEventCallbacks
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        qos = QoSProfile(
            depth=depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE,
        )
        return self.node.create_subscription(
            message_class(msgtype),
            topic,
            _never_called,
            qos,
            raw=raw,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
        )

    def unsubscribe(self, subscription) -> None:
        """Destroy ``subscription``."""
        self.node.destroy_subscription(subscription)

    @staticmethod
    def take_newest(subscription):
        """The message waiting in ``subscription``'s reader (the oldest of those it keeps), or None: the bytes of a
        raw subscription, nothing deserialised.
        """
        with subscription.handle:
            taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        return None if taken is None else taken[0]

    def close(self) -> None:
        """Destroy the node and shut its context down."""
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def message_class(msgtype: str):
    """``'pkg/msg/Name'`` -> the rclpy message class (every contract type is installed in the venv)."""
    package, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def _never_called(_msg) -> None:
    """The callback rclpy requires of a subscription (no executor ever runs it)."""

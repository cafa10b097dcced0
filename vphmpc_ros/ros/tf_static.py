"""``/tf_static`` for vph_node and mpc_node: the static transform tree of :mod:`vphmpc_ros.core.laser_pose`.

With ``tf2_ros`` installed (a ROS 2 install), its ``Buffer`` and a static-only ``TransformListener`` on the node
read it, as every ROS tool does. Without it (the standalone venv has no tf2_ros wheel), :class:`TfStaticReader`
is the minimal reader: one subscription to ``/tf_static`` (reliable, transient local, as static broadcasters
publish; depth 100, so that the latched messages of several broadcasters all arrive), each message's transforms
into a :class:`~vphmpc_ros.core.laser_pose.StaticTree`. Either way the subscription is on the node, served by its
executor with its other messages in the order they arrive (the simulator latches its transform before any scan), so a
lock-step run stays deterministic.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from tf2_msgs.msg import TFMessage

from vphmpc_ros.core.laser_pose import BASE_FRAME, StaticTransform, StaticTree
from vphmpc_ros.ros.events import subscribe

TF_STATIC_TOPIC = '/tf_static'
TF_STATIC_QOS = QoSProfile(
    depth=100,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def tf_message_transforms(msg) -> list[StaticTransform]:
    """``tf2_msgs/TFMessage`` -> (parent, child, translation [m], rotation (x, y, z, w)) per transform."""
    out = []
    for t in msg.transforms:
        tr, q = t.transform.translation, t.transform.rotation
        out.append(
            (t.header.frame_id.lstrip('/'), t.child_frame_id.lstrip('/'), (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w))
        )
    return out


class TfStaticReader:
    """The minimal ``/tf_static`` reader (module docstring). ``tree``: what arrived; ``refused``: messages of the
    transforms it could not take, for the node to log.
    """

    def __init__(self, node) -> None:
        self.tree = StaticTree()
        self._logger = node.get_logger()
        subscribe(node, TFMessage, TF_STATIC_TOPIC, self._on_tf_static, TF_STATIC_QOS)

    def _on_tf_static(self, msg) -> None:
        for problem in self.tree.add(tf_message_transforms(msg)):
            self._logger.warning(problem)

    def static_tree(self, frame_id: str = '') -> StaticTree:
        """The tree (the same object, updated as messages arrive; ``frame_id``: unused here, see
        :meth:`Tf2StaticReader.static_tree`).
        """
        return self.tree


class Tf2StaticReader:  # pragma: no cover - needs tf2_ros, which the standalone venv lacks
    """``/tf_static`` through tf2_ros: :meth:`static_tree` gives a tree with the scan frames' transforms to
    base_link that tf2 can look up (the frames asked for so far).
    """

    def __init__(self, node, tf2_ros) -> None:
        self._tf2 = tf2_ros
        self._buffer = tf2_ros.Buffer()
        try:
            self._listener = tf2_ros.TransformListener(self._buffer, node, static_only=True)
        except TypeError:  # a tf2_ros without static_only: /tf too, only the static part is asked for here
            self._listener = tf2_ros.TransformListener(self._buffer, node)
        self.tree = StaticTree()
        self.frames: set[str] = set()

    def static_tree(self, frame_id: str = '') -> StaticTree:
        """The tree, with ``frame_id``'s transform to base_link looked up now (time 0: the static one)."""
        from rclpy.time import Time

        if frame_id and frame_id != BASE_FRAME:
            try:
                t = self._buffer.lookup_transform(BASE_FRAME, frame_id, Time())
            except self._tf2.TransformException:
                return self.tree
            tr, q = t.transform.translation, t.transform.rotation
            self.tree.add([(BASE_FRAME, frame_id, (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w))])
        return self.tree


def static_transform_reader(node):
    """The node's ``/tf_static`` reader: tf2_ros's where it is installed, else :class:`TfStaticReader`."""
    try:
        import tf2_ros
    except ImportError:
        return TfStaticReader(node)
    return Tf2StaticReader(node, tf2_ros)  # pragma: no cover

"""Where the laser sits on ``base_link``: from the static transform tree (``/tf_static``) when it holds the scan's
frame, else from the vehicle file (beyond the paper, which has one fixed laser; REP 105 frames).

Pure: :class:`StaticTree` holds the static transforms (parent, child, translation [m], unit quaternion (x, y, z, w))
that a ROS reader (:mod:`vphmpc_ros.ros.tf_static`) gives it; :class:`LaserPoses` decides, per scan frame, which pose
to use and what to say about it:

1. the tree links ``base_link`` to the scan's frame: that pose (source ``tf_static``). When it differs from the
   vehicle file's (``laser_x`` ahead of base_link on the centre line, facing forward) by more than
   :data:`POSITION_TOLERANCE` / :data:`ANGLE_TOLERANCE`, /tf_static wins (it describes the vehicle as mounted) and
   one warning says so;
2. else, a scan in the vehicle file's laser frame (the ``laser_frame`` parameter, ``laser`` by default) or with no
   frame: the vehicle file (source ``vehicle file``);
3. else the frame is unknown: no pose, the scan is not used (vph_node: status ``unknown_frame``).

VPH+ and the controllers model a laser on the centre line facing forward at ``x`` [m] ahead of base_link: of a pose
from /tf_static they use ``x``; a lateral offset, a yaw or a tilt beyond the tolerances is reported (one warning)
and otherwise ignored.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

BASE_FRAME = 'base_link'
POSITION_TOLERANCE = 1e-3  # [m] /tf_static and the vehicle file agree within this
ANGLE_TOLERANCE = math.radians(0.5)  # [rad] the laser counts as facing forward and level within this
SOURCE_TF_STATIC = 'tf_static'
SOURCE_VEHICLE = 'vehicle file'

#: one static transform: (parent frame, child frame, translation (x, y, z) [m], rotation (x, y, z, w))
StaticTransform = tuple[str, str, tuple[float, float, float], tuple[float, float, float, float]]


def quaternion_matrix(q: tuple[float, float, float, float]) -> np.ndarray:
    """Unit quaternion (x, y, z, w) -> rotation matrix (3, 3); a non-unit one is normalised, a zero one raises
    ``ValueError``.
    """
    x, y, z, w = q
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not (math.isfinite(norm) and norm > 1e-9):
        raise ValueError(f'rotation {q} is not a quaternion')
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass(frozen=True)
class Pose3:
    """A frame's pose in another: ``rotation`` (3, 3) and ``translation`` (3,) [m] (p_parent = R p_child + t)."""

    rotation: np.ndarray
    translation: np.ndarray

    @staticmethod
    def identity() -> Pose3:
        """The pose of a frame in itself."""
        return Pose3(np.eye(3), np.zeros(3))

    def then(self, child: Pose3) -> Pose3:
        """The pose of ``child`` (given in this pose's frame) in this pose's parent frame."""
        return Pose3(self.rotation @ child.rotation, self.rotation @ child.translation + self.translation)

    def inverse(self) -> Pose3:
        """The pose of the parent frame in this one."""
        return Pose3(self.rotation.T, -self.rotation.T @ self.translation)


class StaticTree:
    """The static transforms received so far, the newest per child frame (as tf2 keeps them); ``version`` counts
    the changes, so that a user can cache what it derived.
    """

    def __init__(self) -> None:
        self._parent: dict[str, tuple[str, Pose3]] = {}  # child -> (parent, pose of child in parent)
        self.version = 0

    def __len__(self) -> int:
        return len(self._parent)

    def add(self, transforms: Iterable[StaticTransform]) -> list[str]:
        """Store ``transforms``; returns a message for each one refused (a non-finite value, no quaternion, a frame
        its own parent, a loop), the others are kept.
        """
        refused = []
        for parent, child, translation, rotation in transforms:
            try:
                if not parent or not child or parent == child:
                    raise ValueError('needs two different frame names')
                if not all(math.isfinite(v) for v in (*translation, *rotation)):
                    raise ValueError('has a non-finite value')
                pose = Pose3(quaternion_matrix(rotation), np.array(translation, dtype=float))
                if child in self._ancestors(parent):
                    raise ValueError('would close a loop')
            except ValueError as exc:
                refused.append(f'static transform {parent!r} -> {child!r} {exc}: ignored')
                continue
            if child not in self._parent or not _same(self._parent[child], (parent, pose)):
                self._parent[child] = (parent, pose)
                self.version += 1
        return refused

    def _ancestors(self, frame: str) -> list[str]:
        """``frame`` and its parents up to the root of its tree."""
        chain = [frame]
        while chain[-1] in self._parent and len(chain) <= len(self._parent):
            chain.append(self._parent[chain[-1]][0])
        return chain

    def _in_root(self, frame: str) -> tuple[str, Pose3]:
        """(root of ``frame``'s tree, pose of ``frame`` in it)."""
        pose = Pose3.identity()
        while frame in self._parent:
            frame, step = self._parent[frame]
            pose = step.then(pose)
        return frame, pose

    def lookup(self, target: str, source: str) -> Pose3 | None:
        """The pose of frame ``source`` in frame ``target``, or None when no chain of static transforms links them."""
        if target == source:
            return Pose3.identity()
        target_root, target_pose = self._in_root(target)
        source_root, source_pose = self._in_root(source)
        if target_root != source_root:
            return None
        return target_pose.inverse().then(source_pose)


def _same(a: tuple[str, Pose3], b: tuple[str, Pose3]) -> bool:
    return (
        a[0] == b[0]
        and np.array_equal(a[1].rotation, b[1].rotation)
        and np.array_equal(a[1].translation, b[1].translation)
    )


@dataclass(frozen=True)
class LaserPose:
    """The laser's pose on base_link as used for one scan frame: ``x`` [m] ahead (what VPH+ and the controllers use),
    and what else /tf_static said of it: ``y`` [m] to the left, ``yaw`` [rad], ``tilt`` [rad] off level.
    """

    frame_id: str
    source: str  # SOURCE_TF_STATIC or SOURCE_VEHICLE
    x: float  # [m]
    y: float = 0.0  # [m]
    yaw: float = 0.0  # [rad]
    tilt: float = 0.0  # [rad]


def planar_laser_pose(frame_id: str, pose: Pose3) -> LaserPose:
    """The laser pose of frame ``frame_id`` at ``pose`` on base_link (source ``tf_static``)."""
    r = pose.rotation
    tilt = math.acos(max(-1.0, min(1.0, float(r[2, 2]))))  # angle between the laser's z axis and base_link's
    yaw = math.atan2(float(r[1, 0]), float(r[0, 0]))
    x, y = float(pose.translation[0]), float(pose.translation[1])
    return LaserPose(frame_id, SOURCE_TF_STATIC, x, y, yaw, tilt)


class LaserPoses:
    """Which laser pose each scan frame gets (module docstring): ``vehicle_laser_x`` [m] from the vehicle file,
    ``laser_frame`` the frame it describes. :meth:`pose_for` gives the pose and, once per new pose, the warnings.
    """

    def __init__(self, vehicle_laser_x: float, laser_frame: str) -> None:
        self.vehicle_laser_x = vehicle_laser_x
        self.laser_frame = laser_frame
        self._cache: dict[str, LaserPose | None] = {}
        self._version = -1
        self._warned: set[LaserPose] = set()

    def pose_for(self, frame_id: str, tree: StaticTree) -> tuple[LaserPose | None, list[str]]:
        """(the pose for a scan in ``frame_id``, or None for an unknown frame; warnings not said before)."""
        if tree.version != self._version:
            self._cache.clear()
            self._version = tree.version
        if frame_id not in self._cache:
            self._cache[frame_id] = self._resolve(frame_id, tree)
        pose = self._cache[frame_id]
        if pose is None or pose in self._warned:
            return pose, []
        self._warned.add(pose)
        return pose, self._warnings(pose)

    def _resolve(self, frame_id: str, tree: StaticTree) -> LaserPose | None:
        found = tree.lookup(BASE_FRAME, frame_id) if frame_id else None
        if found is not None:
            return planar_laser_pose(frame_id, found)
        if frame_id in ('', self.laser_frame):
            return LaserPose(frame_id, SOURCE_VEHICLE, self.vehicle_laser_x)
        return None

    def _warnings(self, pose: LaserPose) -> list[str]:
        if pose.source != SOURCE_TF_STATIC or pose.frame_id == BASE_FRAME:
            return []  # a scan in base_link itself: the points are already relative to it
        said = []
        if abs(pose.x - self.vehicle_laser_x) > POSITION_TOLERANCE:
            said.append(
                f'/tf_static puts {pose.frame_id!r} {pose.x:.3f} m ahead of {BASE_FRAME}, the vehicle file '
                f'{self.vehicle_laser_x:.3f} m (laser_x): /tf_static wins'
            )
        if abs(pose.y) > POSITION_TOLERANCE or abs(pose.yaw) > ANGLE_TOLERANCE or pose.tilt > ANGLE_TOLERANCE:
            said.append(
                f'/tf_static puts {pose.frame_id!r} {pose.y:.3f} m left of the centre line, yaw '
                f'{math.degrees(pose.yaw):.1f} deg, tilt {math.degrees(pose.tilt):.1f} deg: VPH+ and the controllers '
                f'model a level laser on the centre line facing forward, and use only its {pose.x:.3f} m ahead'
            )
        return said


def describe(pose: LaserPose | None, frame_id: str) -> str:
    """One line for /diagnostics: where the laser pose of scans in ``frame_id`` comes from."""
    if pose is None:
        return f'unknown frame {frame_id!r}: no /tf_static transform from {BASE_FRAME}, not the vehicle file laser'
    return f'{pose.source} ({frame_id or "no frame"}: {pose.x:.3f} m ahead of {BASE_FRAME})'

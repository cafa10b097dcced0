"""The planar laser scanner: its configuration, the beam geometry, one ``rayTestBatch`` against the world's
obstacle mesh, Gaussian range noise, and the REP 117 values for misses (+inf) and too-close hits (-inf).

The scanner is ideal-planar (beyond the paper, which gives no mounting): its beams stay horizontal at the mount's
height whatever the chassis' pitch and roll, so that braking never makes it see the ground. Lengths [m], angles
[rad] in the world (``odom``) frame unless said otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet

from vphmpc_sim.geometry import Pose2D, shapes_extent
from vphmpc_sim.world import RAY_FILTER_MASK, PhysicsWorld

RAY_MARGIN = 1.0  # [m] rays reach this far past the farthest obstacle (shorter rays, same answer)
MIN_BEAM_LENGTH = 1e-3  # [m] the stub cast along a beam that never meets the obstacles' bounding box


@dataclass(frozen=True)
class LaserConfig:
    """A planar laser scanner centred on the vehicle's heading (paper §IV: 181 beams, 0..180°, 80 m)."""

    num_beams: int = 181  # [-]
    fov: float = math.pi  # [rad] from the first to the last beam
    range_min: float = 0.0  # [m] closer hits are reported as -inf (REP 117)
    range_max: float = 80.0  # [m] no hit within it: +inf (REP 117)
    rate: float = 20.0  # [Hz]
    noise_std: float = 0.01  # [m] standard deviation of the Gaussian range noise

    def __post_init__(self) -> None:
        if self.num_beams < 1 or not 0.0 < self.fov <= 2.0 * math.pi:
            raise ValueError('laser: need num_beams >= 1 and 0 < fov <= 2 pi')
        if not 0.0 <= self.range_min < self.range_max or not self.rate > 0.0 or not self.noise_std >= 0.0:
            raise ValueError('laser: need 0 <= range_min < range_max, rate > 0 and noise_std >= 0')

    @property
    def angle_increment(self) -> float:
        """Angle between neighbouring beams [rad]."""
        return self.fov / (self.num_beams - 1) if self.num_beams > 1 else 0.0

    def angles(self) -> np.ndarray:
        """Beam angles relative to the heading, shape (num_beams,), from -fov/2 (right) to +fov/2 [rad]."""
        return -0.5 * self.fov + self.angle_increment * np.arange(self.num_beams)


def laser_origin(base: Pose2D, mount_x: float) -> Pose2D:
    """The laser's planar pose for ``base_link`` at ``base``, the laser ``mount_x`` [m] ahead of it on the
    centre line (both facing the same way) [m, m, rad].
    """
    return Pose2D(base.x + mount_x * math.cos(base.yaw), base.y + mount_x * math.sin(base.yaw), base.yaw)


def beam_lengths(
    origin: Pose2D,
    cos: np.ndarray,
    sin: np.ndarray,
    extent: tuple[float, float, float, float] | None,
    range_max: float,
    margin: float,
) -> np.ndarray:
    """How far to cast each beam [m], shape (N,) like ``cos`` and ``sin`` (the beams' world directions).

    A beam ends where it leaves the obstacles' bounding box ``extent`` (x_min, y_min, x_max, y_max) [m] grown by
    ``margin`` [m], when that is nearer than ``range_max``: by the slab method, the nearest far-side crossing of
    the x and y slabs, past which no point of the box lies along the beam. Bullet walks a ray's whole length
    through the mesh, so shorter rays are cheaper and hit the same. A beam whose far-side crossing lies behind its
    start (it points away from the box) gets a stub of ``MIN_BEAM_LENGTH``; without obstacles (``extent`` None)
    every beam is ``range_max`` long.
    """
    if extent is None:
        return np.full(len(cos), range_max)
    x0, y0, x1, y1 = extent
    with np.errstate(divide='ignore', invalid='ignore'):
        tx = np.where(
            cos > 0,
            (x1 + margin - origin.x) / cos,
            np.where(cos < 0, (x0 - margin - origin.x) / cos, np.inf),
        )
        ty = np.where(
            sin > 0,
            (y1 + margin - origin.y) / sin,
            np.where(sin < 0, (y0 - margin - origin.y) / sin, np.inf),
        )
    return np.clip(np.minimum(tx, ty), MIN_BEAM_LENGTH, range_max)


def beam_segments(
    origin: Pose2D, cos: np.ndarray, sin: np.ndarray, lengths: np.ndarray, z: float
) -> tuple[np.ndarray, np.ndarray]:
    """Start and end points of horizontal beams at height ``z`` [m] -> two arrays (N, 3) [m]."""
    starts = np.empty((len(cos), 3))
    starts[:] = (origin.x, origin.y, z)
    ends = np.column_stack([origin.x + lengths * cos, origin.y + lengths * sin, np.full(len(cos), z)])
    return starts, ends


def rep117_ranges(true_ranges: np.ndarray, noise: np.ndarray | float, range_min: float, range_max: float) -> np.ndarray:
    """Noisy ranges as a scanner reports them (REP 117), shape (N,) [m].

    ``true_ranges`` (N,) [m] are the exact distances to the hits, +inf for no hit along the cast beam; ``noise``
    (N,) or a scalar [m] is added and the sum clipped to [range_min, range_max]. Then no hit is +inf and a true
    range below ``range_min`` is -inf, whatever the noise.
    """
    ranges = np.clip(true_ranges + noise, range_min, range_max)
    ranges[~np.isfinite(true_ranges)] = math.inf
    ranges[true_ranges < range_min] = -math.inf
    return ranges


class Laser:
    """The scanner on one vehicle in one :class:`~vphmpc_sim.world.PhysicsWorld`: casts every beam in one
    ``rayTestBatch`` against the obstacles only (never the ground or the vehicle's own body).
    """

    def __init__(
        self,
        config: LaserConfig,
        world: PhysicsWorld,
        mount_x: float,
        mount_z: float,
        rng: np.random.Generator,
        ray_threads: int = 1,
    ) -> None:
        self.config = config
        self.world = world
        self.mount_x = mount_x  # [m] ahead of base_link
        self.mount_z = mount_z  # [m] above the ground
        self.rng = rng  # draws the range noise, one normal per beam and scan
        self.ray_threads = ray_threads  # [-] rayTestBatch threads
        self._angles = config.angles()  # [rad] (num_beams,) relative to the heading
        self._extent = shapes_extent(world.boxes, world.cylinders)  # [m] obstacles' bounds, None without

    def origin(self, base: Pose2D) -> Pose2D:
        """The laser's planar pose in the world for ``base_link`` at ``base`` [m, m, rad]."""
        return laser_origin(base, self.mount_x)

    def true_ranges(self, origin: Pose2D) -> np.ndarray:
        """Exact distances [m] from ``origin`` along each beam to the first obstacle, +inf for none within the
        cast length (see :func:`beam_lengths`), shape (num_beams,).
        """
        a = origin.yaw + self._angles
        cos, sin = np.cos(a), np.sin(a)
        lengths = beam_lengths(origin, cos, sin, self._extent, self.config.range_max, RAY_MARGIN)
        starts, ends = beam_segments(origin, cos, sin, lengths, self.mount_z)
        hits = pybullet.rayTestBatch(
            starts,
            ends,
            numThreads=self.ray_threads,
            collisionFilterMask=RAY_FILTER_MASK,
            physicsClientId=self.world.client,
        )
        # each hit: (object id, link, hit fraction of the cast length, position, normal); id -1 for no hit
        return np.array([h[2] if h[0] >= 0 else math.inf for h in hits]) * lengths

    def scan(self, base: Pose2D) -> np.ndarray:
        """One scan with ``base_link`` at ``base``: ranges (num_beams,) [m] at :meth:`LaserConfig.angles`, with
        Gaussian noise; +inf for no hit within range_max, -inf for a hit closer than range_min (REP 117).
        """
        laser = self.config
        true = self.true_ranges(self.origin(base))
        noise = self.rng.normal(0.0, laser.noise_std, len(true)) if laser.noise_std > 0.0 else 0.0
        return rep117_ranges(true, noise, laser.range_min, laser.range_max)

# Our reconstruction of the paper's Fig. 6 (Liu, Gong, Chen, section IV; the figure is lost in the text we have, the
# obstacle positions are ours): the manta starts at the origin and must reach a goal about 40 m ahead through
# obstacles it has never seen: boxes, cylinders and a short wall across the direct line.
name: paper_like
description: obstacles between the start and a goal 40 m ahead (our reconstruction of the paper's Fig. 6)
time_limit: 90.0                     # [s] sim time (40 m at ~1 m/s, with room for detours)
vehicle: manta
start: {x: 0.0, y: 0.0, yaw: 0.0}    # [m, m, rad]
goal: {x: 40.0, y: 0.0, tolerance: 1.0}
world:
  obstacles:
    - {type: box, x: 8.0, y: 0.3, yaw: 0.0, size_x: 1.5, size_y: 3.0}
    - {type: cylinder, x: 13.0, y: -2.5, radius: 0.8}
    - {type: cylinder, x: 16.0, y: 1.5, radius: 1.0}
    - {type: box, x: 21.0, y: -1.0, yaw: 0.4, size_x: 2.0, size_y: 1.2}
    - {type: wall, x1: 26.0, y1: -2.0, x2: 26.0, y2: 2.5, thickness: 0.3}
    - {type: cylinder, x: 31.0, y: 3.0, radius: 0.6}
    - {type: cylinder, x: 33.0, y: -1.5, radius: 0.7}
    - {type: box, x: 36.0, y: 1.0, yaw: -0.3, size_x: 1.0, size_y: 1.0}

# A wall across the way with one gap 1.5 times the manta's body width (1.5 x 0.45 m = 0.675 m), straight between
# the start and the goal (issue 15). The paper's strip (2R = 1.01 m, R the circumscribed radius) closes it by
# construction; vphmpc's strip (half the body width + 0.05 m, vph_node's body_strip) fits with 6 cm to spare.
# The walls reach 25 m to either side, so that going round them takes longer than the time limit.
# Walls are lengthened by thickness/2 at each end, so the gap between the two wall boxes spans |y| <= 0.3375 m.
name: narrow_gap
description: a wall across the way with one 0.675 m gap (1.5 x the manta's width) straight ahead, goal behind it
time_limit: 30.0                     # [s] sim time: 12 m at ~1 m/s; round a wall end (51 m) does not fit
vehicle: manta
start: {x: 0.0, y: 0.0, yaw: 0.0}    # [m, m, rad]
goal: {x: 12.0, y: 0.0, tolerance: 1.0}
world:
  obstacles:
    - {type: wall, x1: 6.0, y1: -25.0, x2: 6.0, y2: -0.4375, thickness: 0.2}
    - {type: wall, x1: 6.0, y1: 0.4375, x2: 6.0, y2: 25.0, thickness: 0.2}

# A dead end the car must back out of: a corridor narrower than the manta's turning circle (2.08 m), closed at its
# far end, straight between the start and the goal. VPH+ sees the corridor open (its end beyond L = 5 m) and leads
# the UGV in; only reversing along the way it came, and then going round, reaches the goal (issue 15).
name: dead_end
description: a 1.6 m wide corridor, 5 m long, closed at its far end, straight between the start and the goal
time_limit: 120.0
vehicle: manta
start: {x: -3.0, y: 0.0, yaw: 0.0}
goal: {x: 10.0, y: 0.0, tolerance: 1.0}
world:
  obstacles:
    - {type: wall, x1: 0.0, y1: 0.95, x2: 5.0, y2: 0.95, thickness: 0.3}
    - {type: wall, x1: 0.0, y1: -0.95, x2: 5.0, y2: -0.95, thickness: 0.3}
    - {type: wall, x1: 5.0, y1: -1.1, x2: 5.0, y2: 1.1, thickness: 0.3}

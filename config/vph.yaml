# vph_node: VPH+ (paper §III.A-E). Every parameter, its unit and range: `ros2 param describe /vph_node <name>`.
# use_sim_time is the launcher's business (sim.launch.py, vphmpc-run), not this file's.
vph_node:
  ros__parameters:
    vehicle: manta               # config/vehicles/<name>.yaml: laser_x, and the defaults of the two lines below
    laser_frame: laser           # the scan frame that laser_x describes; /tf_static's pose of the scan frame wins
    # robot_radius: 0.503        # [m]   R; default: radius of the circle around the body, sqrt(l^2 + w^2)/2
    # brake_deceleration: 2.0    # [m/s^2] a_brake; default: the vehicle file's max_deceleration
    # origin_offset: 0.45        # [m]   P_r this far behind the laser; default: the body centre (0.45 m on the manta)
    variant: ours                # ours | paper (§B-§E as printed); vphmpc-run and sim.launch.py set it from the controller
    puffed_distance: 0.3         # [m]   Δd; R_Thr = R + 2Δd = 1.103 m for the manta (> 2R: a gap must fit the strip)
    window_radius: 5.0           # [m]   L, rolling-window radius; also caps D in the cost
    reaction_time: 0.2           # [s]   t_react in D_safe = v^2/(2 a_brake) + v t_react + margin
    safety_margin: 0.2           # [m]   margin in D_safe
    k1: 1.0                      # [1/rad] weight of the angle to the goal (k1 > k2)
    k2: 0.5                      # [1/rad] weight of the angle to the current heading
    k3: 0.5                      # [1]   constant of S = k1 hg + k2 ho + k3
    k_previous: 0.0              # [1/rad] beyond the paper: deviation from the previous direction in S (hysteresis)
    max_direction_angle: 1.5707963267948966  # [rad] 90 deg: never choose a direction farther from the heading
    goal_tolerance: 0.25         # [m]   goal within this distance of P_r (VPH+'s origin): goal_reached
    scan_timeout: 0.5            # [s]   no scan (or a scan older than this): scan_stale
    odom_timeout: 0.5            # [s]   odometry older than this relative to the scan: no_odom
    odom_wait: 0.05              # [s]   wall time a scan waits for the odometry of its stamp (lock-step determinism)
    clock_ahead_tolerance: 0.5   # [s]   scan or odometry stamped further ahead of the clock: rejected (clock_ahead)
    diagnostic_period: 1.0       # [s]   /diagnostics period
    publish_visualization: true  # vph/histogram and vph/markers
    guards: true                 # beyond the paper: the guards below (vphmpc-run sets false but for vphmpc)
    turning_mask: true           # beyond the paper (vphmpc): only directions the car can turn to (VFH+'s mask)
    turning_clearance: 0.05      # [m]   added to every side of the body in the turning mask
    concave_fallback: true       # beyond the paper (vphmpc): all directions concave -> choose among them, not blocked
    body_strip: true             # beyond the paper (vphmpc): R = strip_half_width, the body's straight sweep
    # strip_half_width: 0.275    # [m]   default: half the body width + 0.05 m (robot_radius stays the paper's R)
    turning_memory: true         # the turning mask also uses earlier scans' points still near the UGV
    turning_beside: true         # beyond the paper (vphmpc): a point beside the body blocks turns that way (mask rule 5)
    stuck_obstacles: true        # beyond the paper (vphmpc): a virtual obstacle where the UGV began to reverse
    stuck_obstacle_radius: 0.3   # [m]   its radius
    stuck_attempts: 4            # recoveries begun near one place before the status is stuck (UGV stops); 0 = never
    stuck_futile: 6              # recoveries begun anywhere without the goal 1 m nearer (stuck_progress) -> stuck; 0 = never
    stuck_progress: 1.0          # [m]
    stuck_timeout: 20.0          # [s]   stuck too once the UGV has stayed within stuck_radius of one place this long
    stuck_radius: 0.5            # [m]   recoveries begun this near each other are at one place
    local_planner: true          # beyond the paper (vphmpc): VPH+ leads nowhere -> a sub-goal planned on the seen map
    planner_in_sight: true       # beyond the paper (vphmpc): the sub-goal no farther than the path's last point in sight
    planner_on_reversing: true   # beyond the paper (vphmpc): the planner engages when the UGV reverses (a recovery)
    planner_on_hidden: true      # beyond the paper (vphmpc): and when a seen obstacle hides a goal within window_radius
    planner_clearance: 0.05      # [m]   the planned path keeps the body's half width + this from what was seen
    planner_lookahead: 0.0       # [m]   the sub-goal lies this far along the path; 0 = 3 r_min (2.2 m F1TENTH)
    planner_kinematic: true      # beyond the paper (vphmpc): while engaged, follow a forward path the car can drive
    kinematic_lookahead: 1.0     # [m]   the direction given is to the kinematic path's point this far along
    kinematic_reach: 3.0         # [m]   the kinematic path ends at the planner's path this far along
    kinematic_margin: 0.05       # [m]   the kinematic path keeps the body this far from what was seen
    gap_approach: true           # beyond the paper (vphmpc): a tight passage met at an angle is entered along its axis
    gap_margin: 0.2              # [m]   tight: narrower than 2 (strip_half_width + this), 0.95 m on the manta
    gap_align_angle: 0.2         # [rad] the heading more than this off the passage's axis: line up first

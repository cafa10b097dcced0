# mpc_node: the MPC steering controller of Liu, Gong and Chen (paper §III.F, eq. 16). Units in brackets.
# Vehicle limits (wheelbase, steering angle and rate, speed, acceleration) come from config/vehicles/<vehicle>.yaml.
mpc_node:
  ros__parameters:
    vehicle: manta                 # name in config/vehicles/, or a path to a vehicle YAML (read-only)
    laser_frame: laser             # the scan frame the vehicle file's laser_x describes (/tf_static wins) (read-only)
    controller: vphmpc             # vphmpc (ours: MPC + guards) | paper (the paper's MPC as printed, with vph_node
                                   # variant: paper) | vph_only (VPH+ alone, our law: heading error clipped, no rate limit)
                                   # | ftg | dwa (benchmark baselines on /scan and /goal_pose; see vphmpc_ros/baselines.py)
    sample_time: 0.05              # [s] T: the scan period (laser at 20 Hz)
    prediction_horizon: 30         # [steps] N_p (1.5 s at T = 0.05 s)
    control_horizon: 10            # [steps] N_c <= N_p; the steering is held after it
    q_along: 0.1                   # [1/m^2] Q: along-track error to the reference points
    q_cross: 0.1                   # [1/m^2] Q: cross-track error to the reference points
    q_heading: 1.0                 # [1/rad^2] Q: heading error to the desired direction
    r_steering_rate: 8.0           # [1/rad^2] R: each change of the steering angle (the first from the angle applied now); 8 by the suites (docs/benchmarks)
    s_steering: 0.05               # [1/rad^2] S: steering angle (U_ref = 0)
    terminal_weight: 0.0           # [-] Q_f = terminal_weight * Q on the last state; 0 by measurement (tools/mpc_option_study.py)
    relinearize: true              # linearise about the previous solution; true by measurement (tools/mpc_option_study.py)
    reference_speed: 1.0           # [m/s] v_r, reduced to stop within the free distance and near the goal
    stop_margin: 0.3               # [m] kept free when stopping along the chosen direction
    goal_deceleration: 0.5         # [m/s^2] v <= sqrt(2 * goal_deceleration * goal_distance)
    min_turning_speed: 0.3         # [m/s] v <= max(this, v_r cos(m - theta)): slow while turning (beyond the paper)
    path_check: true               # check the predicted path (at v_r) against /scan, stop before contact (beyond the paper)
    path_deceleration: 0.5         # [m/s^2] planned stop before a predicted contact: v <= sqrt(2 a s)
    path_clearance: 0.05           # [m] added to every side of the body rectangle in the path check
    path_receding: true            # a point already within the clearance stops the UGV only where the path nears it
    memory_radius: 0.0             # [m] obstacle points kept while this near the UGV; 0 = from the kinematics
    recovery_delay: 1.0            # [s] at rest with no way forward (blocked, or contact now) before retracing
    recovery_speed: 0.3            # [m/s] reversing speed of the recovery
    recovery_distance: 0.5         # [m] retraced by the first recovery at a place, k times by the k-th; 0 = none
    recovery_max_distance: 2.0     # [m] the most one recovery retraces
    recovery_behind_distance: 8.0  # [m] retrace on, up to this, while the local planner's sub-goal lies behind
    stuck_radius: 0.5              # [m] recoveries starting this near each other are at one place
    recovery_turn_round: true      # way behind: a k-point turn planned on the memory before retracing (beyond the paper)
    turn_round_segments: 7         # [-] the most full-lock segments of one turn-round
    turn_round_tolerance: 0.35     # [rad] the turn-round ends with the sub-goal this near straight ahead
    turn_round_away: 0.5           # [m] straight on with the way behind and the goal this much farther: turn round
    subgoal_steering_rate: 1.0     # [-] of max_steering_rate, while steering to the local planner's sub-goal; 0.5: smoother, fewer MRPB tests reached (docs/benchmarks)
    follow_reference_path: true    # the status's kinematic path (vph_node) as the reference points (beyond the paper)
    fallback_speed_factor: 0.5     # [-] speed factor while the QP does not solve
    max_iterations: 4000           # [-] OSQP iterations per step
    solver_tolerance: 1.0e-4       # [-] OSQP eps_abs = eps_rel
    watchdog_timeout: 0.25         # [s] brake when no VPH+ status/heading or no odometry for longer
    odom_wait: 0.05                # [s] wall time a heading waits for the odometry of its stamp (lock-step determinism)
    clock_ahead_tolerance: 0.5     # [s] odometry, heading, scan or status stamped further ahead of the clock: dropped

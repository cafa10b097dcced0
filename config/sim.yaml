# sim_node parameters (vphmpc_sim/sim_node.py declares each with its description, unit and range).
sim_node:
  ros__parameters:
    scenario: paper_like        # config/scenarios name or YAML path; set at run time: loaded, its first episode begins
    vehicle: ""                 # empty: the scenario's vehicle (config/vehicles/<name>.yaml)
    seed: 0                     # laser-noise generator, reseeded at every episode (a change acts from the next)
    real_time_factor: 0.0       # [-] 0 = lock-step with the controller, as fast as it answers
    physics_dt: 0.01            # [s] fixed physics step
    laser_rate: 20.0            # [Hz] (the laser period must be whole physics steps)
    laser_beams: 181            # paper section IV: 181 directions over 0..180 deg
    laser_fov: 3.141592653589793    # [rad]
    laser_range_min: 0.0        # [m]
    laser_range_max: 80.0       # [m] paper section IV
    laser_noise_std: 0.01       # [m]
    lockstep_timeout: 1.0       # [s] wall time to wait for /drive before advancing (a missed deadline)
    min_scan_subscribers: 1     # lock-step: /scan subscribers to wait for (vphmpc-run: vph_node, mpc_node, recorder)
    min_goal_subscribers: 0     # lock-step: /goal_pose subscribers to wait for (vphmpc-run: vph_node, baselines, recorder)
    min_episode_subscribers: 0  # /sim/episode subscribers to wait for (vphmpc-run: vph_node, mpc_node, itself, recorder)
    startup_timeout: 10.0       # [s] wall time to wait for the controller before the first scan
    actuation_delay: 0.0        # [s] sim time from command to action
    result_path: ""             # JSON result at the episode's end and at exit; empty = none
    shutdown_on_done: false     # exit once the episode has ended
    gui: false                  # PyBullet GUI (needs a display)

env:
  num_envs: 512
  physics_dt: 0.005
  decimation: 4
  episode_s: 20.0
  history: 5
  action_scale: 0.25
  action_clip: 5.0
  action_lowpass: 0.8
  leg_kp: 50.0
  leg_kd: 2.0
  leg_contact_timeconst: 0.02
  nominal_height: 0.35
  max_tilt_rad: 1.0
  min_height: 0.14
  gait:
    step_frequency: 1.4
    duty_factor: 0.6
    phase_offsets:
    - 0.0
    - 0.5
    - 0.5
    - 0.0
    swing_height: 0.05
    stand_threshold: 0.05
  commands:
    vx:
    - -0.5
    - 0.5
    vy:
    - -0.25
    - 0.25
    wz:
    - -0.5
    - 0.5
    height:
    - -0.15
    - 0.05
    pitch:
    - -0.3
    - 0.3
    standing_fraction: 0.2
    turn_fraction: 0.15
    pose_zero_fraction: 0.3
    cruise_fraction: 0.0
    cruise_vx:
    - 0.25
    - 0.45
    resample_s:
    - 2.0
    - 6.0
  randomization:
    friction:
    - 0.2
    - 1.25
    payload_kg:
    - 0.0
    - 1.0
    base_mass_kg:
    - -1.0
    - 2.0
    link_mass_scale:
    - 0.9
    - 1.1
    joint_friction_scale:
    - 0.2
    - 2.0
    kp_delta: 5.0
    kd_delta: 0.5
    push_interval_s:
    - 10.0
    - 15.0
    push_velocity: 0.5
    push_speed:
    - 0.0
    - 0.0
    obs_noise: 1.0
    action_noise: 0.05
    num_model_variants: 32
    arm_rest_fraction: 0.25
    arm_reach_fraction: 0.0
    arm_clear_of_robot: true
    arm_reach_min_m: 0.35
  terrain:
    enabled: true
    tile_size: 4.0
    rows: 2
    cols: 6
    max_bump: 0.05
    max_slope: 0.3
    max_step: 0.05
    promote_distance: 0.5
    tile_types:
    - bumps
    - slope
    - steps
    - mixed
  rewards:
    base_linear_velocity: 2.0
    base_linear_velocity_precise: 4.0
    yaw_rate_tracking: 1.0
    yaw_rate_precise: 3.0
    base_angular_velocity: 0.25
    vertical_velocity: 2.0
    base_orientation: 5.0
    base_height: 2.0
    base_height_precise: 4.0
    base_pitch_precise: 6.0
    joint_torques: 2.5e-06
    joint_acceleration: 2.5e-07
    joint_energy: 0.0001
    undesired_contact: 1.0
    action_rate: 0.01
    action_smoothness: 0.001
    feet_contact_suggestion: 0.25
    feet_height_clearance: 0.25
    feet_to_hips: 1.5
    feet_height_clearance_precise: 1.0
    feet_height_clearance_backward: 0.0
    base_pitch_tracking: 0.0
    termination: 0.0
  contact_cone: elliptic
  impratio: 10.0
  solver_iterations: 20
  nthread: 2
  seed: 0
ppo:
  num_steps_per_env: 24
  save_interval: 25
  obs_groups:
    actor:
    - policy
    critic:
    - critic
  actor:
    class_name: binwalker.locomotion.symmetric_model:SymmetricMLPModel
    hidden_dims: &id001
    - 128
    - 128
    - 128
    activation: elu
    obs_normalization: true
    distribution_cfg:
      class_name: GaussianDistribution
      init_std: 1.0
      std_type: scalar
  critic:
    class_name: MLPModel
    hidden_dims: *id001
    activation: elu
    obs_normalization: true
  algorithm:
    class_name: PPO
    num_learning_epochs: 5
    num_mini_batches: 4
    clip_param: 0.2
    gamma: 0.99
    lam: 0.95
    value_loss_coef: 1.0
    entropy_coef: 0.001
    learning_rate: 0.001
    max_grad_norm: 1.0
    schedule: adaptive
    desired_kl: 0.01
  logger: tensorboard
  check_for_nan: true
deployment:
  walking_hip_rise: 0.05

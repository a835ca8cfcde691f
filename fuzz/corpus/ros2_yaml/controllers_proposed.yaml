# A proposed change to specs/umn/controllers.yaml: a stiffer shoulder (joint1 Kp 315 -> 380 N m/rad,
# Kv scaled by sqrt(380/315) to keep its damping ratio). It loses the certificate: along the arc
# inf sigma_min(S), S = J Kp^-1 J^T, drops from 3.2e-4 to 2.85e-4 m/N, below the proposed
# compensator gain H0 = 0.0003 m/N (eq. 19), so the check fails (exit 1).
#
#   gaincert check --study specs/umn/study.json --gains specs/umn/controllers_proposed.yaml
controller_manager:
  ros__parameters:
    update_rate: 147  # Hz
    umn_controller:
      type: joint_trajectory_controller/JointTrajectoryController
    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster

umn_controller:
  ros__parameters:
    joints: [joint1, joint3]
    command_interfaces: [effort]
    state_interfaces: [position, velocity]
    gains:
      joint1: {p: 380.0, d: 38.4, i: 0.0, i_clamp: 0.0}
      joint3: {p: 111.0, d: 13.1, i: 0.0, i_clamp_max: 0.0, i_clamp_min: 0.0}

# ros2_control controllers for the UMN direct-drive arm (Kazerouni & Kim, Part II), joints 1 and 3
# in the horizontal plane (joint 2 locked). Effort command interface: p is the joint stiffness Kp
# (N m/rad) and d the damping Kv (N m s/rad) of the PD law the certificate analyses.
#
#   gaincert check --study specs/umn/study.json --gains specs/umn/controllers.yaml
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
      joint1: {p: 315.0, d: 35.0, i: 0.0, i_clamp: 0.0}
      joint3: {p: 111.0, d: 13.1, i: 0.0, i_clamp_max: 0.0, i_clamp_min: 0.0}

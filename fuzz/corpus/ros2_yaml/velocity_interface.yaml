# Bad ros2_control file for tests/check.rs: the error must point at the line marked with the trailing comment.
controller_manager:
  ros__parameters:
    update_rate: 147
    umn_controller:
      type: joint_trajectory_controller/JointTrajectoryController
umn_controller:
  ros__parameters:
    joints: [joint1, joint3]
    command_interfaces: [velocity]  # <- error
    gains:
      joint1: {p: 315.0, d: 35.0}
      joint3: {p: 111.0, d: 13.1}

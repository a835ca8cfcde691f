# Two controllers with gains: `--controller` chooses (tests/check.rs).
controller_manager:
  ros__parameters:
    update_rate: 147
    umn_controller:
      type: joint_trajectory_controller/JointTrajectoryController
    umn_stiff_controller:
      type: joint_trajectory_controller/JointTrajectoryController
umn_controller:
  ros__parameters:
    joints: [joint1, joint3]
    command_interfaces: [effort]
    gains:
      joint1: {p: 315.0, d: 35.0}
      joint3: {p: 111.0, d: 13.1}
/umn_stiff_controller:
  ros__parameters:
    joints: [joint1, joint3]
    command_interfaces: [effort]
    gains:
      joint1: {p: 380.0, d: 38.4}
      joint3: {p: 111.0, d: 13.1}

# As printed by `ros2 topic echo`; header and effort are ignored.
header:
  stamp:
    sec: 0
    nanosec: 0
  frame_id: ''
joint_names:
- joint3
- joint1
points:
- positions: [-1.0, 0.5]
  velocities: []
  accelerations: []
  effort: []
  time_from_start:
    sec: 0
    nanosec: 500000000
- positions: [-1.2, 0.7]
  velocities: []
  accelerations: []
  effort: []
  time_from_start:
    sec: 1
    nanosec: 500000000
- positions: [-1.1, 0.9]
  time_from_start: {sec: 2, nanosec: 0}

joint_names: [joint1, joint3]
points:
- positions: [0.5, -1.0]
  time_from_start: {sec: 0, nanosec: 0}
- positions: [0.7]
  time_from_start: {sec: 1, nanosec: 0}

joint_names: [joint1, joint3]
points:
- positions: [0.5, -1.0]
  velocities: [0.0, 0.1]
  time_from_start: {sec: 0, nanosec: 0}
- positions: [0.7, -1.2]
  velocities: [0.3, -0.2]
  time_from_start: {sec: 1, nanosec: 0}
- positions: [0.9, -1.1]
  velocities: [0.0, 0.0]
  time_from_start: {sec: 2, nanosec: 250000000}

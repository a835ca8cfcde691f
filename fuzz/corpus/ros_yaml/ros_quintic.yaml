header: {stamp: {sec: 12, nanosec: 5}, frame_id: world}
joint_names: [joint3, joint1]
points:
- positions: [-1.0, 0.5]
  velocities: [0.1, 0.0]
  accelerations: [0.0, 0.2]
  effort: [1.0, 2.0]
  time_from_start: {sec: 0, nanosec: 0}
- positions: [-1.2, 0.7]
  velocities: [-0.2, 0.3]
  accelerations: [0.5, -0.4]
  time_from_start: {sec: 1, nanosec: 100000000}
- positions: [-1.1, 0.9]
  velocities: [0.0, 0.0]
  accelerations: [0.0, 0.0]
  time_from_start: {sec: 2, nanosec: 0}

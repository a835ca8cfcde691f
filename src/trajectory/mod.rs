//! Commanded trajectories.
//!
//! Every commanded trajectory is a [`JointTrajectory`][jt]: per joint a piecewise polynomial
//! of degree ≤ 5 in time. Sources:
//! - Cartesian primitives (arc, line) of a study's `trajectory` object, through inverse
//!   kinematics and a clamped cubic spline ([`build`][b], [`TrajectoryDto`][ts]);
//! - joint-space CSV files, interpolated by a natural cubic spline ([`parse_csv`][csv]);
//! - ROS `trajectory_msgs/JointTrajectory` messages in YAML or JSON, interpolated as
//!   ros2_control's joint_trajectory_controller does: linear, cubic or quintic Hermite by the
//!   fields present ([`from_ros`][ros]).
//!
//! [jt]: crate::trajectory::JointTrajectory
//! [b]: crate::trajectory::build
//! [ts]: crate::trajectory::TrajectoryDto
//! [csv]: crate::trajectory::parse_csv
//! [ros]: crate::trajectory::from_ros

mod cartesian;
mod files;
mod path;
mod poly;

pub use crate::kinematics::ik::Elbow;
pub use cartesian::{
    BuiltTrajectory, CartesianInfo, MAX_KNOTS, MAX_TIP_DEVIATION_M, TrajectoryDto, build, build_for_study,
};
pub use files::{
    RosDurationDto, RosPointDto, RosTrajectoryDto, from_ros, load_file, parse_csv, parse_ros_json, parse_ros_yaml,
    parse_yaml,
};
pub use path::{BoundedPath, CommandedPath};
pub use poly::{JointTrajectory, TrajectoryError};

//! Inverse kinematics (placeholder).

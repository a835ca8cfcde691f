//! Commanded trajectories (being written).

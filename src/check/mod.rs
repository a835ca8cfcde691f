//! The CI gate on proposed gain files (being written).

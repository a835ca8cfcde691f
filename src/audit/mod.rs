//! Batch trajectory audits (being written).

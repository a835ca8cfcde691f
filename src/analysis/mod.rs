//! Sensitivity analysis (eqs. 14, 17–19 of Part II), guaranteed certificates over trajectories
//! and configuration sets.

pub mod bounds;
pub mod certify;
pub mod metrics;

pub mod samples;
pub mod scan;
pub mod scan_files;

pub use certify::{CertifySettings, PathCertificate, certify_path};
pub use metrics::{PointMetrics, SensitivityProblem};

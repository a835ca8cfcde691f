//! Sensitivity analysis (eqs. 14, 17–19 of Part II), guaranteed certificates over trajectories
//! and configuration sets.

pub mod bounds;
pub mod certify;
pub mod eig;
pub mod metrics;
pub mod scan;

pub use certify::{CertifySettings, PathCertificate, certify_path};
pub use metrics::{PointMetrics, SensitivityProblem};

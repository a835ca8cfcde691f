//! Outputs: the human summary of a certificate, and the certificate report.

pub mod summary;

pub mod document;
pub mod generate;
pub mod html;
pub mod markdown;
pub mod plots;
pub mod workspace;

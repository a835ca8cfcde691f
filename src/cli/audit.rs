//! `gaincert audit` and `gaincert merge` (being written).

use super::Outcome;

/// `gaincert audit` arguments.
#[derive(Debug, clap::Args)]
pub struct AuditArgs {}

/// `gaincert merge` arguments.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {}

pub(super) fn run(_a: AuditArgs) -> anyhow::Result<Outcome> {
    anyhow::bail!("audit is not built yet")
}

pub(super) fn merge(_a: MergeArgs) -> anyhow::Result<Outcome> {
    anyhow::bail!("merge is not built yet")
}

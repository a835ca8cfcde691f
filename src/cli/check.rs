//! `gaincert check` (being written).

use super::Outcome;

/// `gaincert check` arguments.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {}

pub(super) fn run(_a: CheckArgs) -> anyhow::Result<Outcome> {
    anyhow::bail!("check is not built yet")
}

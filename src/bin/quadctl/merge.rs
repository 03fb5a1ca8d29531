//! `quadctl merge`.

use crate::common::{Failure, errln};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The shard folders (every shard 1..N of one study, each written by
    /// `quadctl sweep --shard I/N`).
    #[arg(required = true, value_name = "DIR")]
    parts: Vec<PathBuf>,
    /// The merged study's folder.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Replace the result of another command (a run, a report, the unsharded sweep) in the
    /// output folder; a folder holding another study's journal, or one of the shards, is
    /// always refused.
    #[arg(long)]
    force: bool,
}

pub fn main(a: Args) -> Result<u8, Failure> {
    let rows =
        quadctl::study::merge_with(&a.parts, &a.out, a.force).map_err(crate::sweep::failure)?;
    errln(&format!(
        "merge: {rows} runs from {} shards -> {}",
        a.parts.len(),
        a.out.display()
    ));
    Ok(0)
}

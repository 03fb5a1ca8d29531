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
}

pub fn main(a: Args) -> Result<u8, Failure> {
    let rows = quadctl::study::merge(&a.parts, &a.out).map_err(crate::sweep::failure)?;
    errln(&format!(
        "merge: {rows} runs from {} shards -> {}",
        a.parts.len(),
        a.out.display()
    ));
    Ok(0)
}

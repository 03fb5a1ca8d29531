//! The command-line tool and its input: bad input by error class, exit codes and
//! reproducibility (`cli`), smaller defects at the command line (`defects`), data integrity and
//! bounded resources (`integrity`), random mutations of the scenario files (`mutations`).

#[path = "../common/mod.rs"]
mod common;

mod cli;
mod defects;
mod integrity;
mod mutations;

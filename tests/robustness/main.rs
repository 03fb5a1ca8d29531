//! `quadctl analyze`: stability margins of the linearized loop against closed forms and LQR's
//! guarantees (`margins`), and the sampled analyses — region of attraction and worst-case
//! gust — against known regions and single flights (`sampled`).

#[path = "../common/mod.rs"]
mod common;

mod margins;
mod sampled;

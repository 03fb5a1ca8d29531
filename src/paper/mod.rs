//! The paper's data: the values it prints (checks to report against, never inputs) and the
//! presets reconstructed for its experiments. A leaf module: it depends on nothing above it.

pub mod printed;

//! Figures: panels of time series and 3D paths rendered to PNG and SVG.

pub mod plots;

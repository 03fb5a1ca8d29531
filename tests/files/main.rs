//! What quadctl writes: tables in Parquet and CSV (`table`), studies (`study`), figures and
//! reports (`report`, `browser`: rendered in headless Chromium) and `quadctl reproduce`
//! (`reproduce`).

#[path = "../common/mod.rs"]
mod common;

mod browser;
mod report;
mod reproduce;
mod study;
mod table;

//! Comparing two controllers cell by cell (`compare = [A, B]`, the claim-4 study), with
//! failures counted (`docs/studies.md`).
//!
//! A flight that fails (lost, crashed, diverged, singularity, law failed) loses to one that
//! finishes. In a cell, with `s_A`, `s_B` the survival rates of A and B over the samples that
//! flew (invalid samples left out):
//!
//! - `s_A = s_B = 1`: **compared**, on the ratio of the medians of the metric, A / B;
//! - `s_A > s_B`: **second-failed** (B failed more often: A wins the cell);
//! - `s_A < s_B`: **first-failed** (A failed more often: A loses the cell);
//! - `s_A = s_B < 1`: **both-failed** (the ratio over the finished flights is still given);
//! - no flown sample for A or B: **no-data**.
//!
//! A claim "A at most `threshold` times B" holds in a compared cell with a ratio at most the
//! threshold, and in a second-failed cell; it does not hold in the others that flew.

use super::ControllerCell;
use serde::Serialize;

/// How a cell of `compare = [A, B]` came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// Both finished every flight: compare the ratio of the medians.
    Compared,
    /// A failed more often than B.
    FirstFailed,
    /// B failed more often than A.
    SecondFailed,
    /// Both failed, equally often.
    BothFailed,
    /// A or B flew no valid sample.
    NoData,
}

impl Verdict {
    /// The name in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Compared => "compared",
            Verdict::FirstFailed => "first-failed",
            Verdict::SecondFailed => "second-failed",
            Verdict::BothFailed => "both-failed",
            Verdict::NoData => "no-data",
        }
    }

    /// The verdict of a cell from A's and B's aggregates.
    pub fn of(a: &ControllerCell, b: &ControllerCell) -> Verdict {
        let flown = |c: &ControllerCell| c.count - c.invalid;
        let (na, nb) = (flown(a), flown(b));
        if na == 0 || nb == 0 {
            return Verdict::NoData;
        }
        // s_A vs s_B in exact integer arithmetic: ok_A / n_A against ok_B / n_B.
        let (sa, sb) = (
            u128::from(a.ok) * u128::from(nb),
            u128::from(b.ok) * u128::from(na),
        );
        match sa.cmp(&sb) {
            std::cmp::Ordering::Greater => Verdict::SecondFailed,
            std::cmp::Ordering::Less => Verdict::FirstFailed,
            std::cmp::Ordering::Equal if a.ok == na => Verdict::Compared,
            std::cmp::Ordering::Equal => Verdict::BothFailed,
        }
    }

    /// Whether "A at most `threshold` times B" holds in a cell with this verdict and ratio.
    pub fn holds(self, ratio: Option<f64>, threshold: f64) -> bool {
        match self {
            Verdict::Compared => ratio.is_some_and(|r| r <= threshold),
            Verdict::SecondFailed => true,
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn cell(count: u64, ok: u64, invalid: u64) -> ControllerCell {
        ControllerCell {
            controller: "x".into(),
            count,
            ok,
            failed: count - ok - invalid,
            invalid,
            failure_rate: None,
            status_counts: BTreeMap::new(),
            survival: None,
            metrics: BTreeMap::new(),
        }
    }

    #[test]
    fn failures_decide_before_ratios() {
        let v = |a, b| Verdict::of(&a, &b);
        assert_eq!(v(cell(4, 4, 0), cell(4, 4, 0)), Verdict::Compared);
        assert_eq!(v(cell(4, 3, 0), cell(4, 4, 0)), Verdict::FirstFailed);
        assert_eq!(v(cell(4, 4, 0), cell(4, 0, 0)), Verdict::SecondFailed);
        assert_eq!(v(cell(4, 2, 0), cell(4, 2, 0)), Verdict::BothFailed);
        assert_eq!(v(cell(1, 0, 0), cell(1, 0, 0)), Verdict::BothFailed);
        // Invalid samples do not count: 3 of 3 flown against 4 of 4.
        assert_eq!(v(cell(4, 3, 1), cell(4, 4, 0)), Verdict::Compared);
        assert_eq!(v(cell(2, 0, 2), cell(2, 2, 0)), Verdict::NoData);
        assert!(Verdict::SecondFailed.holds(None, 0.5));
        assert!(!Verdict::FirstFailed.holds(Some(0.1), 0.5));
        assert!(!Verdict::BothFailed.holds(Some(0.1), 0.5));
        assert!(Verdict::Compared.holds(Some(0.5), 0.5));
        assert!(!Verdict::Compared.holds(Some(0.51), 0.5));
    }
}

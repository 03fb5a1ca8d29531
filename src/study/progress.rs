//! What a sweep says while it runs: the run count and an estimated time before a large study
//! starts, a progress bar on a terminal, and otherwise (a log file, a cluster job) a plain line
//! at most every [`PROGRESS_EVERY_S`] seconds.

use crate::validate::g4;
use std::io::IsTerminal;
use std::time::Instant;

/// Seconds between plain progress lines when stderr is not a terminal (the default of
/// `quadctl sweep --progress-every`).
pub const PROGRESS_EVERY_S: f64 = 10.0;

/// Studies of more runs than this print their run count and an estimated time first.
pub const LARGE_STUDY_RUNS: u64 = 10_000;

/// A duration for people: `12 s`, `4.2 min`, `2.3 h`, `1.5 days`.
pub fn duration_text(s: f64) -> String {
    if !s.is_finite() {
        return "an unknown time".into();
    }
    if s < 60.0 {
        format!("{} s", g4(s.max(0.0)))
    } else if s < 3600.0 {
        format!("{} min", g4(s / 60.0))
    } else if s < 86_400.0 {
        format!("{} h", g4(s / 3600.0))
    } else {
        format!("{} days", g4(s / 86_400.0))
    }
}

/// The progress of the runs one invocation flies.
pub(crate) struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    done: u64,
    start: Instant,
    last: Instant,
    every: f64,
}

impl Progress {
    /// Progress over `total` runs: a bar when stderr is a terminal, else a line at most every
    /// `every` seconds.
    pub(crate) fn new(total: u64, every: f64) -> Progress {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::with_draw_target(
                Some(total),
                indicatif::ProgressDrawTarget::stderr(),
            );
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} runs, {per_sec}, ETA {eta}",
            ) {
                b.set_style(style);
            }
            b
        });
        let now = Instant::now();
        Progress {
            bar,
            total,
            done: 0,
            start: now,
            last: now,
            every,
        }
    }

    /// `n` more runs are done.
    pub(crate) fn inc(&mut self, n: u64) {
        self.done += n;
        match &self.bar {
            Some(b) => b.inc(n),
            None => {
                if self.last.elapsed().as_secs_f64() >= self.every && self.done < self.total {
                    self.last = Instant::now();
                    eprintln!("{}", self.line());
                }
            }
        }
    }

    /// The plain progress line.
    pub(crate) fn line(&self) -> String {
        let elapsed = self.start.elapsed().as_secs_f64();
        let rate = self.done as f64 / elapsed.max(1e-9);
        let left = (self.total - self.done.min(self.total)) as f64 / rate;
        format!(
            "sweep: {}/{} runs ({} %), {} runs/s, {} elapsed, about {} left",
            self.done,
            self.total,
            g4(100.0 * self.done as f64 / self.total.max(1) as f64),
            g4(rate),
            duration_text(elapsed),
            duration_text(left)
        )
    }

    /// Clears the bar.
    pub(crate) fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_in_their_unit() {
        assert_eq!(duration_text(12.345), "12.35 s");
        assert_eq!(duration_text(90.0), "1.5 min");
        assert_eq!(duration_text(2.25 * 3600.0), "2.25 h");
        assert_eq!(duration_text(3.0 * 86_400.0), "3 days");
        assert_eq!(duration_text(f64::INFINITY), "an unknown time");
    }
}

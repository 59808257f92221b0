//! Gain grids, a parallel map over grid points and a small terminal progress bar.

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Largest number of values one range may expand to: keeps a typo (a step of 1e-9) from
/// allocating gigabytes.
pub const MAX_RANGE_VALUES: usize = 10_000_000;

/// An inclusive range of gains `start, start + step, …, stop`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GainRange {
    /// First value.
    pub start: f64,
    /// Last value (included when it lies on the step grid, within rounding).
    pub stop: f64,
    /// Increment; 0 only for a single value (start = stop).
    pub step: f64,
}

impl GainRange {
    /// Parses `START:STOP:STEP` or a single value `X` (a one-point range).
    pub fn parse(text: &str) -> Result<GainRange, String> {
        let parts: Vec<&str> = text.split(':').map(str::trim).collect();
        let num = |s: &str| -> Result<f64, String> {
            let v: f64 = s
                .parse()
                .map_err(|_| format!("{s:?} in range {text:?} is not a number"))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(format!("{s:?} in range {text:?} is not finite"))
            }
        };
        let range = match parts.as_slice() {
            [x] => {
                let v = num(x)?;
                GainRange {
                    start: v,
                    stop: v,
                    step: 0.0,
                }
            }
            [a, b, c] => GainRange {
                start: num(a)?,
                stop: num(b)?,
                step: num(c)?,
            },
            _ => {
                return Err(format!(
                    "range {text:?} must be START:STOP:STEP or a single value"
                ));
            }
        };
        range.validate()?;
        Ok(range)
    }

    fn validate(&self) -> Result<(), String> {
        if self.start < 0.0 {
            return Err(format!("gains must be >= 0 (got {})", self.start));
        }
        if self.stop < self.start {
            return Err(format!(
                "range stop {} is below its start {}",
                self.stop, self.start
            ));
        }
        if self.stop > self.start && self.step <= 0.0 {
            return Err(format!("range step must be > 0 (got {})", self.step));
        }
        if self.count() > MAX_RANGE_VALUES {
            return Err(format!(
                "range {}:{}:{} has more than {MAX_RANGE_VALUES} values",
                self.start, self.stop, self.step
            ));
        }
        Ok(())
    }

    /// Number of values.
    pub fn count(&self) -> usize {
        if self.stop <= self.start || self.step <= 0.0 {
            return 1;
        }
        // The small tolerance keeps `0:1:0.001` at 1001 values despite binary rounding.
        let n = ((self.stop - self.start) / self.step + 1e-9).floor();
        if n.is_finite() && n < MAX_RANGE_VALUES as f64 {
            n as usize + 1
        } else {
            MAX_RANGE_VALUES + 1
        }
    }

    /// The values, computed by multiplication (no accumulated rounding) and rounded to 12
    /// decimals so they print as the user typed them.
    pub fn values(&self) -> Vec<f64> {
        (0..self.count())
            .map(|i| {
                let v = self.start + i as f64 * self.step;
                (v * 1e12).round() / 1e12
            })
            .collect()
    }
}

impl std::fmt::Display for GainRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.count() == 1 {
            write!(f, "{}", self.start)
        } else {
            write!(f, "{}:{}:{}", self.start, self.stop, self.step)
        }
    }
}

/// Maps `f` over `0..n` on `threads` threads (std scoped threads, dynamic scheduling in small
/// chunks so slow and fast grid points balance), showing a progress bar labelled `label` on
/// stderr when stderr is a terminal. Results come back in index order.
pub fn parallel_map<R, F>(n: usize, threads: usize, label: &str, f: F) -> Vec<R>
where
    R: Send,
    F: Fn(usize) -> R + Sync,
{
    let threads = threads.clamp(1, n.max(1));
    // Chunks of a few points: few enough atomic operations, small enough to balance at the end.
    let chunk = (n / (threads * 64)).clamp(1, 16);
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let mut progress = Progress::new(label, n);
    let mut parts: Vec<Vec<(usize, R)>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                let (next, done, f) = (&next, &done, &f);
                scope.spawn(move || {
                    let mut out = Vec::new();
                    loop {
                        let lo = next.fetch_add(chunk, Ordering::Relaxed);
                        if lo >= n {
                            break;
                        }
                        for i in lo..(lo + chunk).min(n) {
                            out.push((i, f(i)));
                        }
                        done.fetch_add((lo + chunk).min(n) - lo, Ordering::Relaxed);
                    }
                    out
                })
            })
            .collect();
        while !handles.iter().all(|h| h.is_finished()) {
            progress.draw(done.load(Ordering::Relaxed));
            std::thread::sleep(Duration::from_millis(100));
        }
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            })
            .collect()
    });
    progress.finish(n);
    let mut all: Vec<(usize, R)> = parts.drain(..).flatten().collect();
    all.sort_unstable_by_key(|(i, _)| *i);
    all.into_iter().map(|(_, r)| r).collect()
}

/// A one-line progress bar on stderr; silent when stderr is not a terminal (logs, CI, tests).
struct Progress {
    label: String,
    total: usize,
    started: Instant,
    enabled: bool,
    last_drawn: Option<Instant>,
}

impl Progress {
    fn new(label: &str, total: usize) -> Progress {
        Progress {
            label: label.to_string(),
            total,
            started: Instant::now(),
            enabled: std::io::stderr().is_terminal(),
            last_drawn: None,
        }
    }

    fn draw(&mut self, done: usize) {
        if !self.enabled
            || self
                .last_drawn
                .is_some_and(|t| t.elapsed() < Duration::from_millis(200))
        {
            return;
        }
        self.last_drawn = Some(Instant::now());
        let frac = if self.total == 0 {
            1.0
        } else {
            done as f64 / self.total as f64
        };
        let width = 30;
        let filled = ((frac * width as f64) as usize).min(width);
        let elapsed = self.started.elapsed().as_secs_f64();
        let eta = if done > 0 {
            elapsed * (self.total - done.min(self.total)) as f64 / done as f64
        } else {
            f64::NAN
        };
        let eta = if eta.is_finite() {
            format!("{eta:.0} s left")
        } else {
            String::from("…")
        };
        let mut err = std::io::stderr().lock();
        let _ = write!(
            err,
            "\r{} [{}{}] {:>3.0}% {}/{} {}   ",
            self.label,
            "#".repeat(filled),
            ".".repeat(width - filled),
            frac * 100.0,
            done,
            self.total,
            eta
        );
        let _ = err.flush();
    }

    fn finish(&mut self, done: usize) {
        if self.enabled {
            self.last_drawn = None;
            self.draw(done);
            let _ = writeln!(
                std::io::stderr(),
                " {:.1} s",
                self.started.elapsed().as_secs_f64()
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_expand_inclusively_without_drift() {
        let r = GainRange::parse("0:1:0.001").unwrap();
        let v = r.values();
        assert_eq!(v.len(), 1001);
        assert_eq!(v[0], 0.0);
        assert_eq!(v[106], 0.106);
        assert_eq!(*v.last().unwrap(), 1.0);
        assert_eq!(GainRange::parse("0:5:0.01").unwrap().count(), 501);
        assert_eq!(GainRange::parse("0.25").unwrap().values(), vec![0.25]);
        assert_eq!(
            GainRange::parse("0:1:0.3").unwrap().values(),
            vec![0.0, 0.3, 0.6, 0.9]
        );
    }

    #[test]
    fn bad_ranges_are_rejected_with_a_reason() {
        for bad in [
            "",
            "a:1:0.1",
            "0:1",
            "1:0:0.1",
            "0:1:0",
            "0:1:-0.1",
            "-1:1:0.1",
            "0:1:1e-12",
            "0:inf:1",
        ] {
            assert!(GainRange::parse(bad).is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn parallel_map_keeps_order_and_covers_every_index() {
        for threads in [1, 2, 5] {
            let out = parallel_map(1000, threads, "test", |i| i * i);
            assert_eq!(out.len(), 1000);
            assert!(out.iter().enumerate().all(|(i, &v)| v == i * i));
        }
        assert!(parallel_map(0, 2, "empty", |i| i).is_empty());
    }
}

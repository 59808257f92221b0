//! The step of each sample from receive times that arrive in bursts.
//!
//! The glove's frames carry no time of their own: each IMU is read once per loop of the
//! firmware, so consecutive frames of one IMU are one loop apart. Their receive times are not:
//! Bluetooth delivers notifications per connection event, and a browser that is busy (or a
//! loaded machine) hands several over at once, so the interval between two receive times is often
//! 0 and then two or three loops. Integrating the gyro over those intervals turns a 50° flexion
//! into 54° when the page takes notifications every 50 ms and into 77° every 100 ms (the rate
//! of a burst's first frame is held over the whole interval, and a zero interval used to take the
//! fallback step on top).
//!
//! So within an unbroken stream each frame is one loop period after the previous one. The period
//! is the median slope of receive time against frame number over the last
//! [`SampleClock::WINDOW`] frames, taken when those times lie close to their line; through bursts
//! and stalls the last such period is kept (the glove's loop does not change), so a receiver
//! that stalled and then hands over what it held gives each held frame its period. A stream that
//! is bursty all along is followed slowly. Before any slope the mean interval of the stream so
//! far is used. The step is always the period, never a measured interval: a single stall of a
//! tenth of a second leaves a window clean, and its intervals (three periods, then zero) taken
//! even within half a period of the expected step made a flexion read up to 7° off, where one
//! period per frame keeps it under 1° (randomly stalled deliveries of the flexion, extension and
//! ulnar scenarios, glove-wasm's `randomly_stalled_deliveries_give_the_same_maxima`).
//!
//! Lost frames are not guessed from the times (a stall looks the same): the caller says how many
//! frames of this IMU were lost before a sample (the glove alternates hand and arm frames, so two
//! of one IMU in a row show a lost frame of the other), and the step spans them, as the gyro
//! should (in fast motion one lost step is over 10° that would otherwise never come back). A gap
//! longer than [`super::MAX_DT_S`] (a dropout, or a long stall) or a clock going back starts a
//! new stream; the period measured so far is kept, since the glove's loop did not change. The
//! tracker then decides from the reading whether the frames were lost (see
//! [`super::ImuTracker`]).

use std::collections::VecDeque;

/// What [`SampleClock::step`] decided for one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// The step to integrate over, seconds, in (0, [`super::MAX_DT_S`]].
    pub dt_s: f64,
    /// The receive times could not give the step (first sample, unknown or backwards time, time
    /// standing still before a period was measured, a gap): it is the period measured so far, or
    /// the profile's fallback.
    pub fallback: bool,
    /// A gap longer than [`super::MAX_DT_S`] preceded this sample.
    pub long_gap: bool,
}

/// The loop period of one IMU's stream, from its receive times.
#[derive(Debug, Clone)]
pub struct SampleClock {
    /// The current stream's last frames, oldest first: frame number in the stream (lost frames
    /// counted) and receive time.
    recent: VecDeque<(u64, f64)>,
    /// The current stream's first receive time.
    stream_start_t_s: f64,
    /// The period measured so far (the profile's fallback before any).
    period_s: f64,
    /// How `period_s` was measured (by an earlier stream, or this one).
    measured: Measured,
    /// The device's nominal loop period (the profile's fallback step), seconds.
    nominal_s: f64,
    /// Frames since the slope was last taken.
    since_slope: usize,
    /// Reused by [`SampleClock::slope`], so a step allocates nothing.
    scratch: Vec<f64>,
}

/// How a [`SampleClock`]'s period was measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Measured {
    /// Not yet: the profile's fallback.
    Not,
    /// From windows whose receive times scatter (bursts all along).
    Rough,
    /// From a window whose receive times lie close to their line.
    Clean,
}

impl SampleClock {
    /// Frames over which the period is measured: ≈ 2.9 s at 22 Hz, long against a burst.
    pub const WINDOW: usize = 64;

    /// Frames of a stream before its slope can be taken (until then, a period measured by an
    /// earlier stream is kept: a burst right after a reconnect gives no interval worth taking).
    pub const MIN_FRAMES: usize = 16;

    /// Once a period is measured, the slope is taken again every this many frames: the loop
    /// does not change, and the median over a window is the costly part of a step (every frame,
    /// it made `bioglove tune` six times slower).
    pub const SLOPE_EVERY: usize = 16;

    /// The largest median distance of a window's receive times from their line, in periods,
    /// for its slope to be taken as the period. Bluetooth's connection events (7.5–30 ms) stay within
    /// it at 22 Hz; a receiver handing over frames in bursts of two or more periods does not.
    pub const MAX_SCATTER: f64 = 0.25;

    /// A clock whose first guess of the period is `fallback_dt_s`.
    pub fn new(fallback_dt_s: f64) -> Self {
        SampleClock {
            recent: VecDeque::with_capacity(Self::WINDOW),
            stream_start_t_s: f64::NAN,
            period_s: fallback_dt_s,
            measured: Measured::Not,
            nominal_s: fallback_dt_s,
            since_slope: 0,
            scratch: Vec::new(),
        }
    }

    /// The period measured so far (or the fallback), seconds.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// The step of a sample received at `t_s`, after `lost` frames of the same IMU that never
    /// arrived.
    pub fn step(&mut self, t_s: f64, lost: u32) -> Step {
        let fallback = |period_s, long_gap| Step {
            dt_s: period_s,
            fallback: true,
            long_gap,
        };
        if !t_s.is_finite() {
            return fallback(self.period_s, false);
        }
        let Some(&(last_index, last)) = self.recent.back() else {
            self.restart(t_s);
            return fallback(self.period_s, false);
        };
        let measured = t_s - last;
        if !(0.0..=super::MAX_DT_S).contains(&measured) {
            // Even after a backwards jump, later frames are timed against the new clock.
            self.restart(t_s);
            return fallback(self.period_s, measured > super::MAX_DT_S);
        }
        if self.recent.len() == Self::WINDOW {
            self.recent.pop_front();
        }
        self.recent
            .push_back((last_index + 1 + u64::from(lost), t_s));
        let (period, from_times) = self.period(t_s);
        let dt_s = period * (1.0 + f64::from(lost));
        Step {
            dt_s: dt_s.min(super::MAX_DT_S),
            fallback: !from_times,
            long_gap: false,
        }
    }

    /// The period for the frame just added, and whether the receive times gave it.
    fn period(&mut self, t_s: f64) -> (f64, bool) {
        self.since_slope += 1;
        if self.recent.len() >= Self::MIN_FRAMES
            && (self.measured == Measured::Not || self.since_slope >= Self::SLOPE_EVERY)
            && let Some((slope, clean)) = self.slope()
        {
            self.since_slope = 0;
            // The glove's loop does not change: a slope far from the period measured so far
            // comes from a window that is mostly one burst (what a stalled receiver held back
            // arrives in a row, even evenly spaced).
            let plausible = (0.5..=2.0).contains(&(slope / self.period_s));
            match (self.measured, clean) {
                _ if !self.is_a_loop_period(slope) => {}
                (Measured::Clean, true) if plausible => self.period_s = slope,
                // A clean window beats any estimate from bursts.
                (Measured::Not | Measured::Rough, true) => {
                    self.period_s = slope;
                    self.measured = Measured::Clean;
                }
                (Measured::Not, false) => {
                    self.period_s = slope;
                    self.measured = Measured::Rough;
                }
                // Bursts all along: the slopes scatter, so follow them slowly.
                (Measured::Rough, false) if plausible => {
                    self.period_s += (slope - self.period_s) / Self::WINDOW as f64;
                }
                _ => {}
            }
        }
        if self.measured != Measured::Not {
            return (self.period_s, true);
        }
        // Before a slope, the mean interval of the stream so far: a burst's zero intervals and
        // the long one after them cancel out.
        let (index, _) = self.recent[self.recent.len() - 1];
        let mean = (t_s - self.stream_start_t_s) / index as f64;
        if self.is_a_loop_period(mean) {
            (mean, true)
        } else {
            (self.period_s, false)
        }
    }

    /// Whether `period_s` could be the loop period of the device: within a factor of 4 of the
    /// profile's. A stream that begins with a burst (a page busy at the start, or a stall longer
    /// than a step just before) has a mean interval and a first slope near zero, which taken as
    /// the period would make every later step too short to follow the motion.
    fn is_a_loop_period(&self, period_s: f64) -> bool {
        (0.25 * self.nominal_s..=4.0 * self.nominal_s).contains(&period_s)
    }

    fn restart(&mut self, t_s: f64) {
        self.recent.clear();
        self.recent.push_back((0, t_s));
        self.stream_start_t_s = t_s;
    }

    /// Slope of receive time against frame number (Theil–Sen: the median of the slopes between
    /// every two frames of the window at least half a window apart, so that a burst's rounding
    /// of the times moves each by little), if positive and at most [`super::MAX_DT_S`], and whether
    /// the window is clean: the median distance of its times from the line through their median
    /// point is within [`SampleClock::MAX_SCATTER`] of a period. A median, not a least-squares
    /// fit: a stall delays a run of frames, and a least-squares slope through a window holding
    /// one is off by a fifth at the start of a recording (every step then too long until it is
    /// followed back), where the median slope is not moved by it.
    fn slope(&mut self) -> Option<(f64, bool)> {
        let (i0, t0) = self.recent[0];
        let point = |&(i, t): &(u64, f64)| ((i - i0) as f64, t - t0);
        let half = self.recent.len() / 2;
        // One buffer, kept between calls, for the slopes and then the distances.
        let scratch = &mut self.scratch;
        scratch.clear();
        for (a, pa) in self.recent.iter().enumerate() {
            let (ia, ta) = point(pa);
            for (ib, tb) in self.recent.iter().skip(a + half).map(point) {
                scratch.push((tb - ta) / (ib - ia));
            }
        }
        let slope = median(scratch)?;
        if !(slope.is_finite() && slope > 0.0 && slope <= super::MAX_DT_S) {
            return None;
        }
        scratch.clear();
        scratch.extend(self.recent.iter().map(point).map(|(i, t)| t - slope * i));
        let offset = median(scratch)?;
        scratch.clear();
        scratch.extend(
            self.recent
                .iter()
                .map(point)
                .map(|(i, t)| (t - offset - slope * i).abs()),
        );
        let scatter = median(scratch)?;
        Some((slope, scatter <= Self::MAX_SCATTER * slope))
    }
}

/// The median of `values` (reordered), `None` when empty or not all comparable.
fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() || values.iter().any(|v| v.is_nan()) {
        return None;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Receive times of frames sampled every `period` s but handed over every `burst` s.
    fn bursty(period: f64, burst: f64, n: usize) -> Vec<f64> {
        (1..=n)
            .map(|k| (k as f64 * period / burst).ceil() * burst)
            .collect()
    }

    #[test]
    fn bursts_keep_the_period_of_a_clean_stretch() {
        for burst in [0.02, 0.05, 0.1, 0.25, 0.45] {
            // 5 s received as sampled but for Bluetooth's few milliseconds, then 60 s in bursts.
            let mut clock = SampleClock::new(0.045);
            let clean = (0..125).map(|k| k as f64 * 0.04 + 0.003 * (k % 3) as f64);
            let times: Vec<f64> = clean
                .chain(bursty(0.04, burst, 1500).into_iter().map(|t| t + 5.0))
                .collect();
            let steps: Vec<Step> = times.iter().map(|&t| clock.step(t, 0)).collect();
            assert!(steps[1..].iter().all(|s| !s.fallback && !s.long_gap));
            // Every step is the period: the steps add up to the time that passed, within a
            // burst and the 0.5 % that a period measured across the change to bursts can be
            // off by.
            for (a, b) in [(1, 125), (125, times.len())] {
                let integrated: f64 = steps[a..b].iter().map(|s| s.dt_s).sum();
                let elapsed = times[b - 1] - times[a - 1];
                assert!(
                    (integrated - elapsed).abs() < burst.max(0.01) + 0.005 * elapsed,
                    "burst {burst}, frames {a}..{b}: {integrated} s for {elapsed} s"
                );
            }
            if burst >= 0.1 {
                for s in &steps[125 + SampleClock::WINDOW..] {
                    assert!(
                        (s.dt_s - 0.04).abs() < 0.04 * 0.01,
                        "burst {burst}: step {}",
                        s.dt_s
                    );
                }
            }
        }
    }

    #[test]
    fn bursts_from_the_start_give_the_mean_interval() {
        for burst in [0.05, 0.1, 0.25] {
            let mut clock = SampleClock::new(0.045);
            let times = bursty(0.04, burst, 1000);
            let steps: Vec<Step> = times.iter().map(|&t| clock.step(t, 0)).collect();
            for s in &steps[200..] {
                assert!(
                    (s.dt_s - 0.04).abs() < 0.04 * 0.05,
                    "burst {burst}: step {}",
                    s.dt_s
                );
            }
        }
    }

    #[test]
    fn a_step_spans_the_frames_lost_before_it() {
        let mut clock = SampleClock::new(0.045);
        for k in 0..100 {
            clock.step(k as f64 * 0.03, 0);
        }
        let after_two_lost = clock.step(102.0 * 0.03, 2);
        assert!(
            (after_two_lost.dt_s - 0.09).abs() < 1e-9,
            "{after_two_lost:?}"
        );
        assert!(!after_two_lost.fallback);
        // Never beyond the longest step integrated.
        assert_eq!(clock.step(103.0 * 0.03, 40).dt_s, crate::fusion::MAX_DT_S);
    }

    #[test]
    fn steady_times_give_their_interval() {
        let mut clock = SampleClock::new(0.045);
        for k in 0..200 {
            let s = clock.step(3.0 + k as f64 * 0.02, 0);
            if k > 0 {
                assert!((s.dt_s - 0.02).abs() < 1e-9, "{}", s.dt_s);
                assert!(!s.fallback);
            }
        }
        assert!((clock.period_s() - 0.02).abs() < 1e-9);
    }

    #[test]
    fn a_gap_or_a_clock_going_back_starts_a_stream_and_keeps_the_period() {
        let mut clock = SampleClock::new(0.045);
        for k in 0..100 {
            clock.step(k as f64 * 0.03, 0);
        }
        let gap = clock.step(99.0 * 0.03 + 2.0, 0);
        assert!(gap.long_gap && gap.fallback);
        assert!(
            (gap.dt_s - 0.03).abs() < 1e-9,
            "the measured period is kept"
        );
        // What a stalled receiver held back arrives at once, more than a window's worth and
        // evenly spaced: each frame still one period.
        for k in 0..(2 * SampleClock::MIN_FRAMES) {
            let held = clock.step(99.0 * 0.03 + 2.0 + 1e-4 * k as f64, 0);
            assert!(!held.fallback && !held.long_gap);
            assert!((held.dt_s - 0.03).abs() < 1e-9, "{}", held.dt_s);
        }
        assert!((clock.period_s() - 0.03).abs() < 1e-9);
        let back = clock.step(1.0, 0);
        assert!(back.fallback && !back.long_gap);
        let unknown = clock.step(f64::NAN, 0);
        assert!(unknown.fallback && (unknown.dt_s - 0.03).abs() < 1e-9);
        let next = clock.step(1.05, 0);
        assert!(
            !next.fallback && (next.dt_s - 0.03).abs() < 1e-9,
            "still the kept period"
        );
    }
}

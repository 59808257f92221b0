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
//! So within an unbroken stream each frame is one loop period after the previous one, the period
//! measured as the least-squares slope of receive time against frame number over the last
//! [`SampleClock::WINDOW`] frames: a burst moves a few receive times, not the slope. Until
//! [`SampleClock::MIN_FRAMES`] frames give a slope, the period of an earlier stream is used, or,
//! in the first, the mean interval so far where time has moved. The sample times this gives are
//! kept from running past the receive times (a frame cannot arrive before it was sampled), which
//! keeps the steps adding up to the elapsed time. Lost frames show as a frame much later than
//! the stream's recent ones: its step spans them, as the gyro should (in fast motion one lost
//! step is over 10° that would otherwise never come back). A gap longer than
//! [`super::MAX_DT_S`] (a dropout) or a clock going back starts a new stream; the period
//! measured so far is kept, since the glove's loop did not change.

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

/// The sample times of one IMU's stream, from its receive times.
#[derive(Debug, Clone)]
pub struct SampleClock {
    /// Receive times of the current stream's last frames, oldest first.
    recent_t_s: VecDeque<f64>,
    /// For the same frames, how much later than its sample time each was received, seconds.
    recent_lead_s: VecDeque<f64>,
    /// The last frame's sample time: at most its receive time, one period after the previous.
    sample_t_s: f64,
    /// The period measured so far (the profile's fallback before any).
    period_s: f64,
    /// Whether `period_s` was measured (by an earlier stream, or this one).
    measured_period: bool,
}

impl SampleClock {
    /// Frames over which the period is measured: ≈ 2.9 s at 22 Hz, long against a burst.
    pub const WINDOW: usize = 64;

    /// Frames of a stream before its slope is trusted (until then, a period measured by an
    /// earlier stream is kept: a burst right after a reconnect gives no interval worth taking),
    /// and before lost frames are looked for.
    pub const MIN_FRAMES: usize = 16;

    /// The shortest step, as a fraction of the period: the clock catches up with receive times
    /// gradually (after a reconnect the first frame's own delay is unknown, and the frames
    /// buffered behind it are still one period apart).
    const MIN_STEP: f64 = 0.5;

    /// A clock whose first guess of the period is `fallback_dt_s`.
    pub fn new(fallback_dt_s: f64) -> Self {
        SampleClock {
            recent_t_s: VecDeque::with_capacity(Self::WINDOW),
            recent_lead_s: VecDeque::with_capacity(Self::WINDOW),
            sample_t_s: f64::NAN,
            period_s: fallback_dt_s,
            measured_period: false,
        }
    }

    /// The period measured so far (or the fallback), seconds.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// The step of a sample received at `t_s`.
    pub fn step(&mut self, t_s: f64) -> Step {
        let fallback = |period_s, long_gap| Step {
            dt_s: period_s,
            fallback: true,
            long_gap,
        };
        if !t_s.is_finite() {
            return fallback(self.period_s, false);
        }
        let Some(&last) = self.recent_t_s.back() else {
            self.restart(t_s);
            return fallback(self.period_s, false);
        };
        let measured = t_s - last;
        if !(0.0..=super::MAX_DT_S).contains(&measured) {
            // Even after a backwards jump, later frames are timed against the new clock.
            self.restart(t_s);
            return fallback(self.period_s, measured > super::MAX_DT_S);
        }
        if self.recent_t_s.len() == Self::WINDOW {
            self.recent_t_s.pop_front();
            self.recent_lead_s.pop_front();
        }
        self.recent_t_s.push_back(t_s);
        let (period, from_times) = self.period(t_s);

        // One period after the previous frame. In a calm stream (recent frames late by less
        // than a period), a frame later than any of them by a quarter period more, and by over
        // half a period, follows lost frames: the step spans them. (A busy receiver's longest
        // stall yet looks the same; the frames it held back then get shorter steps, and the time
        // still adds up.)
        let previous = self.sample_t_s;
        let mut next = previous + period;
        let excess = t_s - next;
        let enough = self.recent_lead_s.len() >= Self::MIN_FRAMES;
        let longest_lead = self.recent_lead_s.iter().copied().fold(0.0, f64::max);
        if enough
            && longest_lead < period
            && excess > (longest_lead + 0.25 * period).max(0.5 * period)
        {
            next += (excess / period).round() * period;
        }
        // Not after the receive time: a frame received on time re-anchors the clock, by at most
        // half a period a step.
        next = next.min(t_s).max(previous + Self::MIN_STEP * period);
        // Every recent frame came over half a period late: lost frames went unnoticed in a
        // bursty stream. Catch up now.
        let shortest_lead = self
            .recent_lead_s
            .iter()
            .copied()
            .fold(t_s - next, f64::min);
        if enough && shortest_lead > 0.5 * period {
            next += shortest_lead;
            self.recent_lead_s
                .iter_mut()
                .for_each(|l| *l -= shortest_lead);
        }
        self.recent_lead_s.push_back(t_s - next);
        self.sample_t_s = next;
        Step {
            dt_s: (next - previous).min(super::MAX_DT_S),
            fallback: !from_times,
            long_gap: false,
        }
    }

    /// The period for the frame just added, and whether the receive times gave it.
    fn period(&mut self, t_s: f64) -> (f64, bool) {
        if self.recent_t_s.len() >= Self::MIN_FRAMES
            && let Some(slope) = self.slope()
        {
            self.period_s = slope;
            self.measured_period = true;
            return (slope, true);
        }
        if self.measured_period {
            return (self.period_s, true);
        }
        // The mean interval of the stream so far: a burst's zero intervals and the long one
        // after them cancel out.
        let mean = (t_s - self.recent_t_s[0]) / (self.recent_t_s.len() - 1) as f64;
        if mean > 0.0 {
            (mean, true)
        } else {
            (self.period_s, false)
        }
    }

    fn restart(&mut self, t_s: f64) {
        self.recent_t_s.clear();
        self.recent_lead_s.clear();
        self.recent_t_s.push_back(t_s);
        self.recent_lead_s.push_back(0.0);
        self.sample_t_s = t_s;
    }

    /// Least-squares slope of receive time against frame number, if positive and at most
    /// [`super::MAX_DT_S`].
    fn slope(&self) -> Option<f64> {
        let n = self.recent_t_s.len() as f64;
        // Frame numbers relative to the window, and times relative to its first, keep the sums
        // small.
        let t0 = self.recent_t_s[0];
        let mean_i = (n - 1.0) / 2.0;
        let mean_t = self.recent_t_s.iter().map(|t| t - t0).sum::<f64>() / n;
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for (i, t) in self.recent_t_s.iter().enumerate() {
            let di = i as f64 - mean_i;
            sxy += di * (t - t0 - mean_t);
            sxx += di * di;
        }
        let slope = sxy / sxx;
        (slope.is_finite() && slope > 0.0 && slope <= super::MAX_DT_S).then_some(slope)
    }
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
    fn bursts_give_the_loop_period_and_the_elapsed_time() {
        for burst in [0.02, 0.05, 0.1, 0.25, 0.45] {
            // Integrated minus elapsed time, after 500 and 2000 frames.
            let excess = |n: usize| {
                let mut clock = SampleClock::new(0.045);
                let times = bursty(0.04, burst, n);
                let steps: Vec<Step> = times.iter().map(|&t| clock.step(t)).collect();
                let late = &steps[SampleClock::WINDOW..];
                let off = late
                    .iter()
                    .filter(|s| (s.dt_s - 0.04).abs() > 0.04 * 0.1)
                    .count();
                assert!(off * 100 <= late.len(), "burst {burst}: {off} steps off");
                assert!(late.iter().all(|s| !s.fallback && !s.long_gap));
                steps[1..].iter().map(|s| s.dt_s).sum::<f64>() - (times[n - 1] - times[0])
            };
            let (short, long) = (excess(500), excess(2000));
            // What the first frames' bursts leave, and no drift after (under 0.5 % of the
            // 60 s between).
            assert!(
                short.abs() < 2.0 * burst,
                "burst {burst}: {short} s too much"
            );
            assert!(
                (long - short).abs() < 0.3,
                "burst {burst}: {short} then {long}"
            );
        }
    }

    #[test]
    fn a_step_spans_the_frames_lost_before_it() {
        // 22 Hz, received up to 15 ms late (Bluetooth's connection events), 2 % of the frames
        // lost. Integrating one period where two passed would lose a step of the motion.
        let period = 1.0 / 22.0;
        let mut seed: u64 = 7;
        let mut uniform = move || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut clock = SampleClock::new(0.045);
        let (mut lost, mut wrong, mut checked) = (0, 0, 0);
        let mut previous: Option<f64> = None;
        for k in 0..2000 {
            if k > 0 && uniform() < 0.02 {
                lost += 1;
                continue;
            }
            let sampled = k as f64 * period;
            let step = clock.step(sampled + 0.002 + 0.015 * uniform());
            if let Some(p) = previous
                && k > 2 * SampleClock::WINDOW
            {
                checked += 1;
                if (step.dt_s - (sampled - p)).abs() > 0.3 * period {
                    wrong += 1;
                }
            }
            previous = Some(sampled);
        }
        assert!(lost > 20);
        assert!(wrong * 200 <= checked, "{wrong} of {checked} steps wrong");
    }

    #[test]
    fn steady_times_give_their_interval() {
        let mut clock = SampleClock::new(0.045);
        for k in 0..200 {
            let s = clock.step(3.0 + k as f64 * 0.01);
            if k > 0 {
                assert!((s.dt_s - 0.01).abs() < 1e-9, "{}", s.dt_s);
                assert!(!s.fallback);
            }
        }
        assert!((clock.period_s() - 0.01).abs() < 1e-9);
    }

    #[test]
    fn a_gap_or_a_clock_going_back_starts_a_stream_and_keeps_the_period() {
        let mut clock = SampleClock::new(0.045);
        for k in 0..100 {
            clock.step(k as f64 * 0.03);
        }
        let gap = clock.step(99.0 * 0.03 + 2.0);
        assert!(gap.long_gap && gap.fallback);
        assert!(
            (gap.dt_s - 0.03).abs() < 1e-9,
            "the measured period is kept"
        );
        // A burst right after the gap: the frames buffered behind the first are still a period
        // apart, though the first one's own delay is unknown; no slope yet, the kept period.
        for _ in 0..3 {
            let burst = clock.step(99.0 * 0.03 + 2.0);
            assert!(!burst.fallback && !burst.long_gap);
            assert!(
                (0.015 - 1e-9..=0.03 + 1e-9).contains(&burst.dt_s),
                "{}",
                burst.dt_s
            );
        }
        let back = clock.step(1.0);
        assert!(back.fallback && !back.long_gap);
        let unknown = clock.step(f64::NAN);
        assert!(unknown.fallback && (unknown.dt_s - 0.03).abs() < 1e-9);
        let next = clock.step(1.05);
        assert!(
            !next.fallback && (next.dt_s - 0.03).abs() < 1e-9,
            "still the kept period"
        );
    }
}

//! Scenario library: motions of the forearm and the wrist over time, with ground truth.
//!
//! Every scenario starts with the limb still for a few seconds (filters converge there) and is
//! fully determined by its name and, for the random ones, the seed of the simulation.

use bioglove_core::ImuId;
use serde::{Deserialize, Serialize};

use crate::kinematics::{MagneticDisturbance, Pose};
use crate::rng::SimRng;

/// Seconds of stillness at the start of every library scenario.
pub const LEAD_IN_S: f64 = 5.0;

/// A key of a [`Track::Keys`] track.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Key {
    /// Time, seconds.
    pub t_s: f64,
    /// Value, degrees.
    pub value: f64,
}

/// One sine term of a [`Track::Sines`] track.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SineTerm {
    /// Amplitude, degrees.
    pub amplitude: f64,
    /// Frequency, Hz.
    pub freq_hz: f64,
    /// Phase, radians.
    pub phase_rad: f64,
}

/// One degree of freedom over time, in degrees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Track {
    /// Always the same value.
    Constant(f64),
    /// Piecewise minimum-jerk moves between keys (sorted by time); equal consecutive values are a
    /// hold. Before the first key and after the last the value holds.
    Keys(Vec<Key>),
    /// `offset + envelope(t) · Σ amplitude·sin(2π·f·(t − start) + phase)`, where the envelope
    /// rises smoothly from 0 at `start_s` to 1 at `start_s + ramp_s` (still before `start_s`).
    Sines {
        /// Value at rest.
        offset: f64,
        /// When the motion starts, seconds.
        start_s: f64,
        /// Duration of the smooth start, seconds.
        ramp_s: f64,
        /// The terms.
        terms: Vec<SineTerm>,
    },
    /// Repeated passive flexion from `offset` to `offset + amplitude` and back, period `period_s`,
    /// starting at `start_s`: `offset + A/2·(1 − cos φ)`. With `cogwheel_depth` c in (0, 1] the
    /// phase advances in jerks, `φ = ωτ − (ωc/ω_c)·sin(ω_c τ)` (ω_c = 2π·`cogwheel_hz`): the
    /// "cogwheel" rigidity felt in Parkinson's disease; c = 0 is a smooth movement.
    Cyclic {
        /// Value at rest.
        offset: f64,
        /// Peak-to-peak amplitude, degrees.
        amplitude: f64,
        /// Period of one flexion-extension cycle, seconds.
        period_s: f64,
        /// When the cycles start, seconds.
        start_s: f64,
        /// Cogwheel depth in [0, 1].
        cogwheel_depth: f64,
        /// Cogwheel frequency, Hz.
        cogwheel_hz: f64,
    },
    /// Random smooth motion, drawn from the simulation seed when the scenario is resolved:
    /// `terms` sines with frequencies up to `max_freq_hz`, amplitudes summing to `half_range`.
    Random {
        /// Centre of the range, degrees.
        center: f64,
        /// Largest excursion from the centre, degrees.
        half_range: f64,
        /// Highest frequency, Hz.
        max_freq_hz: f64,
        /// Number of sine terms.
        terms: u32,
        /// When the motion starts, seconds.
        start_s: f64,
        /// Label mixed into the seed, so each random track differs.
        label: String,
    },
    /// One track, then another: `first` until `switch_s`, a minimum-jerk move over `move_s`
    /// from where it ends to where `second` starts, then `second` timed from the move's end.
    Then {
        /// The track until `switch_s`.
        first: Box<Track>,
        /// When `first` ends, seconds.
        switch_s: f64,
        /// Duration of the move between the two, seconds.
        move_s: f64,
        /// The track after the move, its time 0 at `switch_s + move_s`.
        second: Box<Track>,
    },
}

fn min_jerk(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
}

impl Track {
    /// Value at `t_s`, degrees. A [`Track::Random`] that was not resolved reads its centre.
    pub fn value(&self, t_s: f64) -> f64 {
        match self {
            Track::Constant(v) => *v,
            Track::Keys(keys) => {
                let Some(first) = keys.first() else {
                    return 0.0;
                };
                if t_s <= first.t_s {
                    return first.value;
                }
                for w in keys.windows(2) {
                    let (a, b) = (w[0], w[1]);
                    if t_s <= b.t_s {
                        let span = b.t_s - a.t_s;
                        if span <= 0.0 {
                            return b.value;
                        }
                        return a.value + (b.value - a.value) * min_jerk((t_s - a.t_s) / span);
                    }
                }
                keys.last().map_or(0.0, |k| k.value)
            }
            Track::Sines {
                offset,
                start_s,
                ramp_s,
                terms,
            } => {
                let tau = t_s - start_s;
                if tau <= 0.0 {
                    return *offset;
                }
                let env = if *ramp_s > 0.0 {
                    min_jerk(tau / ramp_s)
                } else {
                    1.0
                };
                let sum: f64 = terms
                    .iter()
                    .map(|s| {
                        s.amplitude * (core::f64::consts::TAU * s.freq_hz * tau + s.phase_rad).sin()
                    })
                    .sum();
                // The envelope starts at 0 with zero slope, so leaving the rest pose is smooth.
                offset + env * sum
            }
            Track::Cyclic {
                offset,
                amplitude,
                period_s,
                start_s,
                cogwheel_depth,
                cogwheel_hz,
            } => {
                let tau = t_s - start_s;
                if tau <= 0.0 || *period_s <= 0.0 {
                    return *offset;
                }
                let w = core::f64::consts::TAU / period_s;
                let mut phi = w * tau;
                let c = cogwheel_depth.clamp(0.0, 1.0);
                if c > 0.0 && *cogwheel_hz > 0.0 {
                    let wc = core::f64::consts::TAU * cogwheel_hz;
                    phi -= w * c / wc * (wc * tau).sin();
                }
                offset + amplitude / 2.0 * (1.0 - phi.cos())
            }
            Track::Random { center, .. } => *center,
            Track::Then {
                first,
                switch_s,
                move_s,
                second,
            } => {
                if t_s < *switch_s {
                    return first.value(t_s);
                }
                let from = first.value(*switch_s);
                let to = second.value(0.0);
                let tau = t_s - switch_s;
                if tau < *move_s {
                    from + (to - from) * min_jerk(tau / move_s)
                } else {
                    second.value(tau - move_s)
                }
            }
        }
    }

    /// True when this degree of freedom is not moving at `t_s`. An unresolved
    /// [`Track::Random`] reads as still: resolve the motion first ([`Motion::resolve`]).
    pub fn is_static(&self, t_s: f64) -> bool {
        match self {
            Track::Constant(_) | Track::Random { .. } => true,
            Track::Keys(keys) => {
                let (Some(first), Some(last)) = (keys.first(), keys.last()) else {
                    return true;
                };
                if t_s <= first.t_s || t_s >= last.t_s {
                    return true;
                }
                keys.windows(2)
                    .find(|w| t_s >= w[0].t_s && t_s < w[1].t_s)
                    .is_none_or(|w| w[0].value == w[1].value)
            }
            Track::Sines { start_s, terms, .. } => {
                t_s <= *start_s || terms.iter().all(|s| s.amplitude == 0.0)
            }
            Track::Cyclic {
                start_s, amplitude, ..
            } => t_s <= *start_s || *amplitude == 0.0,
            Track::Then {
                first,
                switch_s,
                move_s,
                second,
            } => {
                let tau = t_s - switch_s;
                if tau < 0.0 {
                    first.is_static(t_s)
                } else if tau < *move_s {
                    first.value(*switch_s) == second.value(0.0)
                } else {
                    second.is_static(tau - move_s)
                }
            }
        }
    }

    /// Replaces a [`Track::Random`] by the concrete sines drawn from `seed`.
    pub fn resolve(&self, seed: u64) -> Track {
        match self {
            Track::Random {
                center,
                half_range,
                max_freq_hz,
                terms,
                start_s,
                label,
            } => {
                let mut rng = SimRng::stream(seed, label);
                let n = (*terms).max(1);
                let weights: Vec<f64> = (0..n).map(|_| rng.uniform_range(0.3, 1.0)).collect();
                let total: f64 = weights.iter().sum();
                let terms = weights
                    .iter()
                    .map(|w| SineTerm {
                        amplitude: half_range * w / total,
                        freq_hz: rng.uniform_range(0.03, max_freq_hz.max(0.031)),
                        phase_rad: rng.uniform_range(0.0, core::f64::consts::TAU),
                    })
                    .collect();
                Track::Sines {
                    offset: *center,
                    start_s: *start_s,
                    ramp_s: 4.0,
                    terms,
                }
            }
            Track::Then {
                first,
                switch_s,
                move_s,
                second,
            } => Track::Then {
                first: Box::new(first.resolve(seed)),
                switch_s: *switch_s,
                move_s: *move_s,
                second: Box::new(second.resolve(seed)),
            },
            other => other.clone(),
        }
    }
}

/// The five tracks of a motion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Motion {
    /// Forearm heading, degrees from north toward west.
    pub heading_deg: Track,
    /// Forearm elevation, degrees.
    pub elevation_deg: Track,
    /// Forearm pronation (+) / supination (−), degrees.
    pub pronation_deg: Track,
    /// Wrist flexion (+) / extension (−), degrees.
    pub flexion_deg: Track,
    /// Wrist ulnar (+) / radial (−) deviation, degrees.
    pub deviation_deg: Track,
}

impl Motion {
    /// A motionless pose.
    pub fn still(pose: Pose) -> Self {
        Motion {
            heading_deg: Track::Constant(pose.heading_deg),
            elevation_deg: Track::Constant(pose.elevation_deg),
            pronation_deg: Track::Constant(pose.pronation_deg),
            flexion_deg: Track::Constant(pose.flexion_deg),
            deviation_deg: Track::Constant(pose.deviation_deg),
        }
    }

    fn tracks(&self) -> [&Track; 5] {
        [
            &self.heading_deg,
            &self.elevation_deg,
            &self.pronation_deg,
            &self.flexion_deg,
            &self.deviation_deg,
        ]
    }

    /// The pose at `t_s`.
    pub fn pose(&self, t_s: f64) -> Pose {
        Pose {
            heading_deg: self.heading_deg.value(t_s),
            elevation_deg: self.elevation_deg.value(t_s),
            pronation_deg: self.pronation_deg.value(t_s),
            flexion_deg: self.flexion_deg.value(t_s),
            deviation_deg: self.deviation_deg.value(t_s),
        }
    }

    /// True when nothing moves at `t_s` (a static hold).
    pub fn is_static(&self, t_s: f64) -> bool {
        self.tracks().iter().all(|t| t.is_static(t_s))
    }

    /// The motion with every random track drawn from `seed`.
    pub fn resolve(&self, seed: u64) -> Motion {
        Motion {
            heading_deg: self.heading_deg.resolve(seed),
            elevation_deg: self.elevation_deg.resolve(seed),
            pronation_deg: self.pronation_deg.resolve(seed),
            flexion_deg: self.flexion_deg.resolve(seed),
            deviation_deg: self.deviation_deg.resolve(seed),
        }
    }
}

/// What a passive-flexion scenario should score on the rigidity-improvement formula of the
/// thesis (SPEC §5), computed from the true flexion rate over whole cycles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RigidityExpectation {
    /// Peak-to-peak flexion amplitude, degrees.
    pub amplitude_deg: f64,
    /// Period of one cycle, seconds.
    pub period_s: f64,
    /// Cogwheel depth (0 = smooth).
    pub cogwheel_depth: f64,
    /// Largest flexion rate, °/s.
    pub peak_flexion_rate_dps: f64,
    /// Mean flexion rate with extension counted as zero (μω), °/s.
    pub mean_flexion_rate_dps: f64,
    /// Mean of the rate peaks (μp), °/s: one peak per cycle for a smooth movement; for a
    /// cogwheel movement the local maxima of the true rate.
    pub mean_peak_rate_dps: f64,
    /// Φ = √(μω·μp).
    pub phi: f64,
    /// Improvement % from the thesis's polynomial, clamped to [0, 80], 0 below 35.
    pub improvement_pct: f64,
}

/// The thesis's rigidity-improvement polynomial (SPEC §5) from Φ.
pub fn improvement_from_phi(phi: f64) -> f64 {
    let v = (-0.4525 * phi * phi + 16.0483 * phi - 56.8166).clamp(0.0, 80.0);
    if v < 35.0 { 0.0 } else { v }
}

impl RigidityExpectation {
    /// Expectation for a [`Track::Cyclic`] flexion track, from its true rate sampled finely over
    /// one cycle.
    pub fn for_cycle(
        amplitude_deg: f64,
        period_s: f64,
        cogwheel_depth: f64,
        cogwheel_hz: f64,
    ) -> Self {
        let track = Track::Cyclic {
            offset: 0.0,
            amplitude: amplitude_deg,
            period_s,
            start_s: 0.0,
            cogwheel_depth,
            cogwheel_hz,
        };
        let n = 20_000usize;
        let dt = period_s / n as f64;
        let rate = |t: f64| (track.value(t + dt / 2.0) - track.value(t - dt / 2.0)) / dt;
        let rates: Vec<f64> = (0..n).map(|i| rate(dt * (i as f64 + 0.5))).collect();
        let mean = rates.iter().map(|r| r.max(0.0)).sum::<f64>() / n as f64;
        let peak = rates.iter().cloned().fold(0.0, f64::max);
        let mut peaks = Vec::new();
        for i in 0..n {
            let (p, c, nx) = (rates[(i + n - 1) % n], rates[i], rates[(i + 1) % n]);
            if c > 0.0 && c > p && c >= nx {
                peaks.push(c);
            }
        }
        let mean_peak = if peaks.is_empty() {
            0.0
        } else {
            peaks.iter().sum::<f64>() / peaks.len() as f64
        };
        let phi = (mean * mean_peak).sqrt();
        RigidityExpectation {
            amplitude_deg,
            period_s,
            cogwheel_depth,
            peak_flexion_rate_dps: peak,
            mean_flexion_rate_dps: mean,
            mean_peak_rate_dps: mean_peak,
            phi,
            improvement_pct: improvement_from_phi(phi),
        }
    }
}

/// Name and one-line description of a scenario.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ScenarioInfo {
    /// Name to pass to [`Scenario::by_name`].
    pub name: String,
    /// What it does.
    pub description: String,
}

/// A scenario: a motion, how long it lasts, and any disturbance that belongs to it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Duration, seconds.
    pub duration_s: f64,
    /// The motion.
    pub motion: Motion,
    /// Magnetic disturbances that are part of the scenario.
    pub disturbances: Vec<MagneticDisturbance>,
    /// Expected rigidity figures, for the passive-flexion scenarios.
    pub rigidity: Option<RigidityExpectation>,
}

/// Error for an unknown scenario name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown scenario `{0}` (`bioglove simulate --list` shows the names)")]
pub struct UnknownScenario(pub String);

/// A forearm posture in which the clinical movements are tried.
#[derive(Debug, Clone, Copy)]
struct Posture {
    name: &'static str,
    what: &'static str,
    heading_deg: f64,
    elevation_deg: f64,
    pronation_deg: f64,
}

const HEADING_DEG: f64 = 30.0;

const FLEX_POSTURES: [Posture; 4] = [
    Posture {
        name: "palm_down",
        what: "forearm horizontal, palm down",
        heading_deg: HEADING_DEG,
        elevation_deg: 0.0,
        pronation_deg: 90.0,
    },
    Posture {
        name: "thumb_up",
        what: "forearm horizontal, thumb up",
        heading_deg: HEADING_DEG,
        elevation_deg: 0.0,
        pronation_deg: 0.0,
    },
    Posture {
        name: "raised",
        what: "forearm raised 45°, palm down",
        heading_deg: HEADING_DEG,
        elevation_deg: 45.0,
        pronation_deg: 90.0,
    },
    Posture {
        name: "vertical",
        what: "forearm vertical, fingers up (the thesis's gimbal-lock case)",
        heading_deg: HEADING_DEG,
        elevation_deg: 90.0,
        pronation_deg: 0.0,
    },
];

const PRON_POSTURES: [Posture; 3] = [
    Posture {
        name: "thumb_up",
        what: "forearm horizontal, from thumb up",
        heading_deg: HEADING_DEG,
        elevation_deg: 0.0,
        pronation_deg: 0.0,
    },
    Posture {
        name: "raised",
        what: "forearm raised 45°, from thumb up",
        heading_deg: HEADING_DEG,
        elevation_deg: 45.0,
        pronation_deg: 0.0,
    },
    Posture {
        name: "vertical",
        what: "forearm vertical, fingers up (the thesis's gimbal-lock case)",
        heading_deg: HEADING_DEG,
        elevation_deg: 90.0,
        pronation_deg: 0.0,
    },
];

/// Which degree of freedom a movement drives.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Dof {
    Heading,
    Elevation,
    Pronation,
    Flexion,
    Deviation,
}

/// Clinical movements (SPEC §4): name, degree of freedom, signed target (the normal range).
const MOVEMENTS: [(&str, Dof, f64); 6] = [
    ("flexion", Dof::Flexion, 80.0),
    ("extension", Dof::Flexion, -70.0),
    ("radial", Dof::Deviation, -20.0),
    ("ulnar", Dof::Deviation, 30.0),
    ("pronation", Dof::Pronation, 85.0),
    ("supination", Dof::Pronation, -85.0),
];

/// Keys for holds at `values` (relative to `base`), each held `hold_s`, moving in `move_s`,
/// after the lead-in. Returns the track and its end time.
fn step_keys(base: f64, values: &[f64], hold_s: f64, move_s: f64, start_s: f64) -> (Track, f64) {
    let mut keys = vec![Key {
        t_s: 0.0,
        value: base + values.first().copied().unwrap_or(0.0),
    }];
    let mut t = start_s;
    for (i, v) in values.iter().enumerate() {
        if i > 0 {
            t += move_s;
        }
        keys.push(Key {
            t_s: t,
            value: base + v,
        });
        t += hold_s;
        keys.push(Key {
            t_s: t,
            value: base + v,
        });
    }
    (Track::Keys(keys), t)
}

fn motion_with(p: &Posture, dof: Dof, track: Track) -> Motion {
    let mut m = Motion::still(Pose {
        heading_deg: p.heading_deg,
        elevation_deg: p.elevation_deg,
        pronation_deg: p.pronation_deg,
        ..Pose::default()
    });
    let slot = match dof {
        Dof::Heading => &mut m.heading_deg,
        Dof::Elevation => &mut m.elevation_deg,
        Dof::Pronation => &mut m.pronation_deg,
        Dof::Flexion => &mut m.flexion_deg,
        Dof::Deviation => &mut m.deviation_deg,
    };
    *slot = track;
    m
}

fn base_of(p: &Posture, dof: Dof) -> f64 {
    match dof {
        Dof::Heading => p.heading_deg,
        Dof::Elevation => p.elevation_deg,
        Dof::Pronation => p.pronation_deg,
        Dof::Flexion | Dof::Deviation => 0.0,
    }
}

/// A clinical movement: three repetitions of move to the target (1.5 s), hold (3 s), move back
/// (1.5 s), rest (2 s), after the lead-in.
fn clinical(p: &Posture, dof: Dof, target: f64) -> (Motion, f64) {
    let base = base_of(p, dof);
    let mut keys = vec![
        Key {
            t_s: 0.0,
            value: base,
        },
        Key {
            t_s: LEAD_IN_S,
            value: base,
        },
    ];
    let mut t = LEAD_IN_S;
    for _ in 0..3 {
        for (dt, v) in [
            (1.5, base + target),
            (3.0, base + target),
            (1.5, base),
            (2.0, base),
        ] {
            t += dt;
            keys.push(Key { t_s: t, value: v });
        }
    }
    (motion_with(p, dof, Track::Keys(keys)), t)
}

fn catalog() -> Vec<Scenario> {
    let mut out = Vec::new();
    out.push(Scenario {
        name: "rest".into(),
        description: "60 s still, forearm horizontal and palm down: biases, noise, drift".into(),
        duration_s: 60.0,
        motion: Motion::still(Pose {
            heading_deg: HEADING_DEG,
            pronation_deg: 90.0,
            ..Pose::default()
        }),
        disturbances: Vec::new(),
        rigidity: None,
    });

    // The thesis's angle-gauge protocol (SPEC §3): one axis at a time, 0→30→0→60→0→90→0°,
    // each held 15 s. Forearm and hand rigid (wrist neutral), starting flat and palm down with
    // the forearm pointing west so the forearm IMU's z-y-x Tait-Bryan angles start at zero;
    // roll is then the elevation, pitch the pronation (toward thumb up) and yaw the heading.
    let gauge = Posture {
        name: "gauge",
        what: "",
        heading_deg: 90.0,
        elevation_deg: 0.0,
        pronation_deg: 90.0,
    };
    let steps = [0.0, 30.0, 0.0, 60.0, 0.0, 90.0, 0.0];
    for (axis, dof, sign, what) in [
        ("roll", Dof::Elevation, 1.0, "elevation (IMU roll)"),
        (
            "pitch",
            Dof::Pronation,
            -1.0,
            "pronation from palm down toward thumb up (IMU pitch, ±90° = gimbal lock)",
        ),
        ("yaw", Dof::Heading, 1.0, "heading (IMU yaw)"),
    ] {
        let values: Vec<f64> = steps.iter().map(|v| v * sign).collect();
        let (track, end) = step_keys(base_of(&gauge, dof), &values, 15.0, 2.0, LEAD_IN_S);
        out.push(Scenario {
            name: format!("steps_{axis}"),
            description: format!("thesis step protocol on {what}: 0→30→0→60→0→90→0°, 15 s holds"),
            duration_s: end,
            motion: motion_with(&gauge, dof, track),
            disturbances: Vec::new(),
            rigidity: None,
        });
    }
    // The same protocol on the wrist, scaled to anatomical ranges.
    let palm_down = FLEX_POSTURES[0];
    for (name, dof, values) in [
        (
            "steps_flexion",
            Dof::Flexion,
            [0.0, 30.0, 0.0, 60.0, 0.0, 80.0, 0.0],
        ),
        (
            "steps_deviation",
            Dof::Deviation,
            [0.0, 10.0, 0.0, 20.0, 0.0, -20.0, 0.0],
        ),
    ] {
        let (track, end) = step_keys(0.0, &values, 15.0, 2.0, LEAD_IN_S);
        out.push(Scenario {
            name: name.into(),
            description: format!(
                "step protocol on the wrist, palm down: {}°, 15 s holds",
                values.map(|v| format!("{v}")).join("→")
            ),
            duration_s: end,
            motion: motion_with(&palm_down, dof, track),
            disturbances: Vec::new(),
            rigidity: None,
        });
    }
    let thumb_up = PRON_POSTURES[0];
    let (track, end) = step_keys(
        0.0,
        &[0.0, 30.0, 0.0, 60.0, 0.0, 90.0, 0.0],
        15.0,
        2.0,
        LEAD_IN_S,
    );
    out.push(Scenario {
        name: "steps_pronation".into(),
        description: "step protocol on forearm pronation from thumb up: 0→30→0→60→0→90→0°, 15 s holds".into(),
        duration_s: end,
        motion: motion_with(&thumb_up, Dof::Pronation, track),
        disturbances: Vec::new(),
        rigidity: None,
    });

    // Clinical movements in several postures.
    for (movement, dof, target) in MOVEMENTS {
        let postures: &[Posture] = if dof == Dof::Pronation {
            &PRON_POSTURES
        } else {
            &FLEX_POSTURES
        };
        for p in postures {
            let (motion, end) = clinical(p, dof, target);
            out.push(Scenario {
                name: format!("{movement}_{}", p.name),
                description: format!("{movement} to {}° three times, {}", target.abs(), p.what),
                duration_s: end,
                motion,
                disturbances: Vec::new(),
                rigidity: None,
            });
        }
    }

    // Passive flexion for rigidity (SPEC §5).
    for (name, amplitude, period, depth, what) in [
        ("rigidity_smooth", 40.0, 4.0, 0.0, "smooth"),
        ("rigidity_slow", 30.0, 6.0, 0.0, "smooth and slow"),
        ("rigidity_cogwheel", 40.0, 4.0, 0.8, "cogwheel (4 Hz jerks)"),
    ] {
        let cog_hz = 4.0;
        out.push(Scenario {
            name: name.into(),
            description: format!("passive flexion 0→{amplitude}°, {period} s cycles, {what}, forearm horizontal thumb up"),
            duration_s: LEAD_IN_S + 15.0 * period,
            motion: motion_with(
                &thumb_up,
                Dof::Flexion,
                Track::Cyclic { offset: 0.0, amplitude, period_s: period, start_s: LEAD_IN_S, cogwheel_depth: depth, cogwheel_hz: cog_hz },
            ),
            disturbances: Vec::new(),
            rigidity: Some(RigidityExpectation::for_cycle(amplitude, period, depth, cog_hz)),
        });
    }

    // Random smooth motion of every degree of freedom.
    let random = |center: f64, half_range: f64, max_freq_hz: f64, label: &str| Track::Random {
        center,
        half_range,
        max_freq_hz,
        terms: 3,
        start_s: LEAD_IN_S,
        label: label.into(),
    };
    out.push(Scenario {
        name: "random".into(),
        description: "120 s of random smooth motion of forearm and wrist (drawn from the seed)"
            .into(),
        duration_s: 120.0,
        motion: Motion {
            heading_deg: random(HEADING_DEG, 40.0, 0.15, "heading"),
            elevation_deg: random(15.0, 40.0, 0.2, "elevation"),
            pronation_deg: random(30.0, 60.0, 0.3, "pronation"),
            flexion_deg: random(5.0, 55.0, 0.5, "flexion"),
            deviation_deg: random(5.0, 20.0, 0.5, "deviation"),
        },
        disturbances: Vec::new(),
        rigidity: None,
    });

    // A metal instrument brought near the hand while the wrist flexes.
    let (motion, end) = clinical(&palm_down, Dof::Flexion, 80.0);
    out.push(Scenario {
        name: "metal_instrument".into(),
        description:
            "flexion palm down while a metal instrument approaches the hand IMU (from 10 s; 300 mG from 12 to 20 s; gone at 22 s)"
                .into(),
        duration_s: end,
        motion,
        disturbances: vec![MagneticDisturbance {
            imu: ImuId::Hand,
            start_s: 10.0,
            ramp_s: 2.0,
            hold_s: 8.0,
            peak_mg: 300.0,
            direction_earth: [0.3, 1.0, 0.2],
        }],
        rigidity: None,
    });
    out
}

/// The mounting calibration procedure ([`bioglove_core::wrist::mounting`]): seconds
/// [0, [`CALIBRATION_NEUTRAL_END_S`]) neutral thumb-up and still, then flexion/extension until
/// [`CALIBRATION_FLEXION_END_S`], radial/ulnar deviation until [`CALIBRATION_DEVIATION_END_S`],
/// then pronation/supination until [`CALIBRATION_DURATION_S`].
/// The core's timing, so the motions line up with the steps the core expects.
pub const CALIBRATION_NEUTRAL_END_S: f64 = bioglove_core::wrist::mounting::NEUTRAL_END_S;
/// End of the calibration's flexion/extension step, seconds.
pub const CALIBRATION_FLEXION_END_S: f64 = bioglove_core::wrist::mounting::FLEXION_END_S;
/// End of the calibration's deviation step, seconds.
pub const CALIBRATION_DEVIATION_END_S: f64 = bioglove_core::wrist::mounting::DEVIATION_END_S;
/// Duration of the calibration procedure, seconds.
pub const CALIBRATION_DURATION_S: f64 = bioglove_core::wrist::mounting::DURATION_S;

/// Stillness before the procedure in [`Scenario::after_mounting_calibration`], seconds.
pub const CALIBRATION_LEAD_S: f64 = 2.0;
/// The move from the procedure's end into the next scenario's first pose, seconds.
pub const CALIBRATION_MOVE_S: f64 = 3.0;

/// The still poses of [`Scenario::still_poses`], (pronation, elevation) in degrees with the
/// forearm at one heading and the wrist straight. Each IMU sees gravity along both ends of its
/// three axes: along its dorsal axis palm up and palm down, along its radial axis thumb up and
/// thumb down, along its length fingers up and down (with the glove on, thumb down takes a turn
/// of the shoulder as well; off the limb, the glove laid on a book turned through its faces).
pub const STILL_POSES: [(f64, f64); 7] = [
    (0.0, 0.0),
    (-90.0, 0.0),
    (-90.0, 90.0),
    (-90.0, -90.0),
    (90.0, 0.0),
    (180.0, 0.0),
    (0.0, 0.0),
];
/// How long each still pose is held, seconds: two of the offset estimate's still windows.
pub const STILL_POSE_HOLD_S: f64 = 2.0;
/// The turn from one still pose to the next, seconds.
pub const STILL_POSE_TURN_S: f64 = 1.5;
/// The move from the last still pose into the scenario's first pose, seconds.
pub const STILL_POSES_MOVE_S: f64 = 3.0;

/// The palm step's keys from `start_s`: to `+a` and held, to `−a` and held, back to 0, in the
/// step's 5 s.
fn turn_and_hold_keys(start_s: f64, a: f64) -> Track {
    let keys = [
        (0.0, 0.0),
        (0.8, a),
        (2.0, a),
        (3.2, -a),
        (4.4, -a),
        (5.0, 0.0),
    ];
    Track::Keys(
        keys.iter()
            .map(|&(t, value)| Key {
                t_s: start_s + t,
                value,
            })
            .collect(),
    )
}

/// Keys going `base → +a → −a → +a → −a → base` between `start_s` and `end_s`.
fn swing_keys(start_s: f64, end_s: f64, amplitude: f64) -> Track {
    let step = (end_s - start_s) / 8.0;
    let values = [0.0, amplitude, -amplitude, amplitude, -amplitude, 0.0];
    let times = [0.0, 1.0, 3.0, 5.0, 7.0, 8.0];
    Track::Keys(
        times
            .iter()
            .zip(values)
            .map(|(t, value)| Key {
                t_s: start_s + t * step,
                value,
            })
            .collect(),
    )
}

impl Scenario {
    /// The mounting calibration procedure, forearm horizontal and thumb-up (see
    /// [`CALIBRATION_DURATION_S`]): neutral, then flexion/extension ±40°, deviation ±20°, and
    /// pronation and supination of 70°, each held a moment.
    pub fn mounting_calibration() -> Scenario {
        let thumb_up = PRON_POSTURES[0];
        let mut motion = motion_with(&thumb_up, Dof::Flexion, Track::Constant(0.0));
        motion.flexion_deg = swing_keys(CALIBRATION_NEUTRAL_END_S, CALIBRATION_FLEXION_END_S, 40.0);
        motion.deviation_deg =
            swing_keys(CALIBRATION_FLEXION_END_S, CALIBRATION_DEVIATION_END_S, 20.0);
        motion.pronation_deg = turn_and_hold_keys(CALIBRATION_DEVIATION_END_S, 70.0);
        Scenario {
            name: "mounting_calibration".into(),
            description: "the mounting calibration: 3 s neutral thumb-up, 5 s flexion/extension ±40°, 5 s deviation ±20°, 5 s pronation and supination 70°, each held".into(),
            duration_s: CALIBRATION_DURATION_S,
            motion,
            disturbances: Vec::new(),
            rigidity: None,
        }
    }

    /// This scenario recorded right after the mounting calibration procedure, as a clinician
    /// runs them in one session: [`CALIBRATION_LEAD_S`] still thumb-up (the procedure is
    /// started at its end), the procedure, a [`CALIBRATION_MOVE_S`] move into this scenario's
    /// first pose, then this scenario, which starts [`Scenario::after_calibration_offset_s`]
    /// into the result. The scenario's own disturbances move with it.
    pub fn after_mounting_calibration(&self) -> Scenario {
        self.after_procedure(
            &Scenario::mounting_calibration(),
            CALIBRATION_LEAD_S,
            CALIBRATION_MOVE_S,
            "the mounting calibration",
        )
    }

    /// The glove turned through still poses that show each IMU gravity along both ends of its
    /// three axes ([`STILL_POSES`]), forearm and hand in line, then a [`STILL_POSES_MOVE_S`]
    /// move into this scenario's first pose, then this scenario, which starts
    /// [`Scenario::after_still_poses_offset_s`] into the result. It is what a check of the glove
    /// before an evaluation would give the trackers' accelerometer offset estimate
    /// (`bioglove_core::fusion::accel_offset`): still means in every direction, so that the part
    /// of the offset along a direction the evaluation never turns an IMU to is seen too.
    pub fn after_still_poses(&self) -> Scenario {
        self.after_procedure(
            &Scenario::still_poses(),
            0.0,
            STILL_POSES_MOVE_S,
            "six still poses",
        )
    }

    /// The still poses of [`Scenario::after_still_poses`] on their own, forearm heading 30°.
    pub fn still_poses() -> Scenario {
        let mut pronation = Vec::new();
        let mut elevation = Vec::new();
        let mut t = 0.0;
        for (i, &(p, e)) in STILL_POSES.iter().enumerate() {
            if i > 0 {
                t += STILL_POSE_TURN_S;
            }
            for t_s in [t, t + STILL_POSE_HOLD_S] {
                pronation.push(Key { t_s, value: p });
                elevation.push(Key { t_s, value: e });
            }
            t += STILL_POSE_HOLD_S;
        }
        Scenario {
            name: "still_poses".into(),
            description: "the glove turned through six still poses, wrist straight: thumb up, palm up, fingers up, fingers down, palm down, thumb down, thumb up".into(),
            duration_s: t,
            motion: Motion {
                heading_deg: Track::Constant(HEADING_DEG),
                elevation_deg: Track::Keys(elevation),
                pronation_deg: Track::Keys(pronation),
                flexion_deg: Track::Constant(0.0),
                deviation_deg: Track::Constant(0.0),
            },
            disturbances: Vec::new(),
            rigidity: None,
        }
    }

    /// Where the scenario starts in [`Scenario::after_still_poses`], seconds.
    pub fn after_still_poses_offset_s() -> f64 {
        Scenario::still_poses().duration_s + STILL_POSES_MOVE_S
    }

    /// `procedure` after `lead_s` still in its first pose, a `move_s` move into this scenario's
    /// first pose, then this scenario with its disturbances moved along.
    fn after_procedure(
        &self,
        procedure: &Scenario,
        lead_s: f64,
        move_s: f64,
        what: &str,
    ) -> Scenario {
        let offset = lead_s + procedure.duration_s + move_s;
        let join = |first: &Track, then: &Track| Track::Then {
            first: Box::new(Track::Then {
                first: Box::new(Track::Constant(first.value(0.0))),
                switch_s: lead_s,
                move_s: 0.0,
                second: Box::new(first.clone()),
            }),
            switch_s: lead_s + procedure.duration_s,
            move_s,
            second: Box::new(then.clone()),
        };
        let (c, m) = (&procedure.motion, &self.motion);
        let motion = Motion {
            heading_deg: join(&c.heading_deg, &m.heading_deg),
            elevation_deg: join(&c.elevation_deg, &m.elevation_deg),
            pronation_deg: join(&c.pronation_deg, &m.pronation_deg),
            flexion_deg: join(&c.flexion_deg, &m.flexion_deg),
            deviation_deg: join(&c.deviation_deg, &m.deviation_deg),
        };
        Scenario {
            name: self.name.clone(),
            description: format!("{what}, then {}", self.description),
            duration_s: offset + self.duration_s,
            motion,
            disturbances: self
                .disturbances
                .iter()
                .map(|d| MagneticDisturbance {
                    start_s: d.start_s + offset,
                    ..*d
                })
                .collect(),
            rigidity: self.rigidity,
        }
    }

    /// Where the scenario starts in [`Scenario::after_mounting_calibration`], seconds.
    pub fn after_calibration_offset_s() -> f64 {
        CALIBRATION_LEAD_S + CALIBRATION_DURATION_S + CALIBRATION_MOVE_S
    }

    /// The procedure begun `start_s` seconds in (still thumb-up until then), then, from 1 s
    /// after it, flexion to 60° and extension to 50° and back (about 8 s, then 1 s still): a
    /// recording of a calibration followed by a measurement.
    pub fn mounting_calibration_then_flexion(start_s: f64) -> Scenario {
        let thumb_up = PRON_POSTURES[0];
        let mut motion = motion_with(&thumb_up, Dof::Flexion, Track::Constant(0.0));
        let keys = |track: Track| match track {
            Track::Keys(k) => k,
            _ => Vec::new(),
        };
        let end = start_s + CALIBRATION_DURATION_S;
        let mut flexion = keys(swing_keys(
            start_s + CALIBRATION_NEUTRAL_END_S,
            start_s + CALIBRATION_FLEXION_END_S,
            40.0,
        ));
        for (t, value) in [
            (1.0, 0.0),
            (3.0, 60.0),
            (4.5, 60.0),
            (6.0, 0.0),
            (7.0, -50.0),
            (8.5, -50.0),
            (9.5, 0.0),
        ] {
            flexion.push(Key {
                t_s: end + t,
                value,
            });
        }
        motion.flexion_deg = Track::Keys(flexion);
        motion.deviation_deg = swing_keys(
            start_s + CALIBRATION_FLEXION_END_S,
            start_s + CALIBRATION_DEVIATION_END_S,
            20.0,
        );
        motion.pronation_deg = turn_and_hold_keys(start_s + CALIBRATION_DEVIATION_END_S, 70.0);
        Scenario {
            name: "mounting_calibration_then_flexion".into(),
            description: format!(
                "{start_s} s still thumb-up, the mounting calibration, then flexion 60°, extension 50°"
            ),
            duration_s: end + 10.5,
            motion,
            disturbances: Vec::new(),
            rigidity: None,
        }
    }

    /// Names and descriptions of every library scenario.
    pub fn list() -> Vec<ScenarioInfo> {
        catalog()
            .into_iter()
            .map(|s| ScenarioInfo {
                name: s.name,
                description: s.description,
            })
            .collect()
    }

    /// The library scenario called `name`.
    pub fn by_name(name: &str) -> Result<Scenario, UnknownScenario> {
        catalog()
            .into_iter()
            .find(|s| s.name == name)
            .ok_or_else(|| UnknownScenario(name.to_owned()))
    }

    /// A scenario of your own.
    pub fn custom(
        name: impl Into<String>,
        description: impl Into<String>,
        duration_s: f64,
        motion: Motion,
    ) -> Scenario {
        Scenario {
            name: name.into(),
            description: description.into(),
            duration_s,
            motion,
            disturbances: Vec::new(),
            rigidity: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same_pose(a: Pose, b: Pose) -> bool {
        [
            (a.heading_deg, b.heading_deg),
            (a.elevation_deg, b.elevation_deg),
            (a.pronation_deg, b.pronation_deg),
            (a.flexion_deg, b.flexion_deg),
            (a.deviation_deg, b.deviation_deg),
        ]
        .iter()
        .all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn names_are_unique_and_found() {
        let list = Scenario::list();
        assert!(list.len() > 25);
        for info in &list {
            assert_eq!(
                list.iter().filter(|i| i.name == info.name).count(),
                1,
                "{}",
                info.name
            );
            assert_eq!(
                Scenario::by_name(&info.name).map(|s| s.name),
                Ok(info.name.clone())
            );
        }
        assert!(Scenario::by_name("nope").is_err());
    }

    #[test]
    fn keys_hold_and_move_smoothly() {
        let (track, end) = step_keys(0.0, &[0.0, 30.0, 0.0], 15.0, 2.0, 5.0);
        assert_eq!(end, 5.0 + 45.0 + 4.0);
        assert_eq!(track.value(10.0), 0.0);
        assert!(track.is_static(10.0));
        assert!(!track.is_static(21.0));
        assert_eq!(track.value(30.0), 30.0);
        assert!(track.is_static(30.0));
        let mid = track.value(21.0);
        assert!(
            (mid - 15.0).abs() < 1e-9,
            "midpoint of a minimum-jerk move is half way: {mid}"
        );
    }

    #[test]
    fn then_runs_one_track_moves_smoothly_and_runs_the_other_from_its_start() {
        let t = Track::Then {
            first: Box::new(Track::Constant(10.0)),
            switch_s: 2.0,
            move_s: 1.0,
            second: Box::new(Track::Keys(vec![
                Key {
                    t_s: 0.0,
                    value: 40.0,
                },
                Key {
                    t_s: 2.0,
                    value: 60.0,
                },
            ])),
        };
        assert_eq!(t.value(1.9), 10.0);
        assert!(t.is_static(1.9));
        assert!((t.value(2.5) - 25.0).abs() < 1e-9);
        assert!(!t.is_static(2.5));
        assert_eq!(t.value(3.0), 40.0);
        assert!((t.value(4.0) - 50.0).abs() < 1e-9);
        assert!(!t.is_static(4.0));
        assert_eq!(t.value(9.0), 60.0);
        assert!(t.is_static(9.0));
    }

    #[test]
    fn a_scenario_after_the_calibration_starts_where_the_procedure_ends() {
        let calibration = Scenario::mounting_calibration();
        let original = Scenario::by_name("supination_raised").unwrap();
        let after = original.after_mounting_calibration();
        let offset = Scenario::after_calibration_offset_s();
        assert!((after.duration_s - (offset + original.duration_s)).abs() < 1e-9);
        let same = same_pose;
        // Still before the procedure, then the procedure on its own clock.
        assert!(same(after.motion.pose(0.0), calibration.motion.pose(0.0)));
        assert!(after.motion.is_static(CALIBRATION_LEAD_S - 0.1));
        for t in [1.0, 4.0, 8.0, 12.0] {
            let p = after.motion.pose(CALIBRATION_LEAD_S + t);
            assert!(same(p, calibration.motion.pose(t)), "{t} s");
        }
        // Then the scenario on its own.
        for t in [0.0, 3.0, 7.5, original.duration_s - 0.1] {
            assert!(
                same(after.motion.pose(offset + t), original.motion.pose(t)),
                "{t} s"
            );
            assert_eq!(
                after.motion.is_static(offset + t),
                original.motion.is_static(t)
            );
        }
        assert!(!after.motion.is_static(offset - CALIBRATION_MOVE_S / 2.0));
    }

    #[test]
    fn the_still_poses_show_each_imu_gravity_along_both_ends_of_each_axis() {
        use crate::kinematics::{arm_segment, hand_segment};
        use bioglove_core::Limb;
        use nalgebra::Vector3;
        let poses = Scenario::still_poses();
        for limb in [Limb::Left, Limb::Right] {
            // Which signed axis of each segment points up in each hold's middle.
            let mut seen = [[false; 6]; 2];
            let mut t = STILL_POSE_HOLD_S / 2.0;
            while t < poses.duration_s {
                assert!(poses.motion.is_static(t), "{t} s");
                let pose = poses.motion.pose(t);
                for (i, q) in [hand_segment(limb, &pose), arm_segment(limb, &pose)]
                    .iter()
                    .enumerate()
                {
                    let up = q.inverse() * Vector3::z();
                    let (axis, value) = up.iamax_full();
                    let value = up[(axis, value)];
                    assert!(value.abs() > 0.999, "{limb:?} {t} s: {up:?}");
                    seen[i][2 * axis + usize::from(value < 0.0)] = true;
                }
                t += STILL_POSE_HOLD_S + STILL_POSE_TURN_S;
            }
            assert_eq!(seen, [[true; 6]; 2], "{limb:?}");
        }
        // The scenario follows them, and its disturbances move with it.
        let original = Scenario::by_name("metal_instrument").unwrap();
        let after = original.after_still_poses();
        let offset = Scenario::after_still_poses_offset_s();
        let same = same_pose;
        assert!(same(after.motion.pose(0.0), poses.motion.pose(0.0)));
        assert!(!after.motion.is_static(offset - STILL_POSES_MOVE_S / 2.0));
        for t in [0.0, 5.0, original.duration_s - 0.1] {
            let (a, b) = (after.motion.pose(offset + t), original.motion.pose(t));
            assert!(same(a, b), "{t} s: {a:?} {b:?}");
        }
        assert_eq!(
            after.disturbances[0].start_s,
            original.disturbances[0].start_s + offset
        );
    }

    #[test]
    fn random_tracks_depend_on_seed_and_start_at_rest() {
        let s = Scenario::by_name("random").unwrap();
        let a = s.motion.resolve(1);
        let b = s.motion.resolve(2);
        assert_ne!(a.pose(30.0), b.pose(30.0));
        assert_eq!(a.pose(30.0), s.motion.resolve(1).pose(30.0));
        let p0 = a.pose(LEAD_IN_S);
        let p1 = a.pose(LEAD_IN_S + 0.01);
        assert!((p0.flexion_deg - p1.flexion_deg).abs() < 0.01);
        assert!(a.is_static(1.0) && !a.is_static(30.0));
        // Bounded by the half range.
        for i in 0..1200 {
            let f = a.pose(i as f64 * 0.1).flexion_deg;
            assert!((f - 5.0).abs() <= 55.0 + 1e-9);
        }
    }

    #[test]
    fn rigidity_expectation_matches_the_closed_form() {
        // Smooth: rate (Aω/2)·sin ωt; μω = Aω/(2π), μp = Aω/2.
        let e = RigidityExpectation::for_cycle(40.0, 4.0, 0.0, 4.0);
        let w = core::f64::consts::TAU / 4.0;
        assert!((e.peak_flexion_rate_dps - 20.0 * w).abs() < 1e-3);
        assert!((e.mean_flexion_rate_dps - 40.0 * w / (2.0 * core::f64::consts::PI)).abs() < 1e-3);
        assert!((e.phi - (20.0 * w) / core::f64::consts::PI.sqrt()).abs() < 1e-3);
        assert_eq!(improvement_from_phi(e.phi), e.improvement_pct);
        assert_eq!(improvement_from_phi(100.0), 0.0);
        assert_eq!(improvement_from_phi(17.7), 80.0);
        let slow = RigidityExpectation::for_cycle(30.0, 6.0, 0.0, 4.0);
        assert!(
            slow.improvement_pct > 35.0 && slow.improvement_pct < 80.0,
            "{slow:?}"
        );
        let cog = RigidityExpectation::for_cycle(40.0, 4.0, 0.8, 4.0);
        assert!(cog.peak_flexion_rate_dps > e.peak_flexion_rate_dps);
        // Same amplitude and period: the same mean flexion rate.
        assert!((cog.mean_flexion_rate_dps - e.mean_flexion_rate_dps).abs() < 0.05);
    }
}

//! The detail page's chart of the three wrist angles over the whole evaluation, computed on the
//! server from the stored raw log with the core (the same session the page ran), drawn as SVG
//! with presentation attributes only (the page's CSP allows no inline styles).

use bioglove_core::Placement;
use bioglove_core::rawlog::{ParseLimits, RawLogReader, keys};
use bioglove_core::session::{EvaluationSession, EvaluationSetup};
use bioglove_core::{ImuId, Limb};
use std::fmt::Write as _;

/// The largest raw log charted on a page view (about an hour at the glove's rate); larger ones
/// are downloaded instead.
pub const MAX_CHART_LOG_BYTES: usize = 24 * 1024 * 1024;
/// Points per line at most: more than the chart is wide.
const MAX_POINTS: usize = 1500;

/// One computed pair: receive time and the three angles.
struct Point {
    t_s: f64,
    angles: [f64; 3],
}

/// Replays `raw` (a version-1 raw log) through the core's session for `limb`; the angles of
/// every hand+arm pair. `None` when the log is not in the project's format.
fn replay(raw: &[u8], limb: Limb) -> Option<Vec<Point>> {
    let limits = ParseLimits {
        max_bytes: raw.len().max(ParseLimits::DEFAULT.max_bytes),
        ..ParseLimits::DEFAULT
    };
    let mut reader = RawLogReader::new(raw, &limits).ok()?;
    let placement = match reader.header().get(keys::PLACEMENT) {
        Some("palm") => Placement::Palm,
        _ => Placement::Top,
    };
    let mut session =
        EvaluationSession::new(EvaluationSetup::new("chart", limb, placement), 0).ok()?;
    let mut out = Vec::new();
    let (mut pairs, mut marks_done) = (0, 0);
    while let Some(record) = reader.next() {
        let record = record.ok()?;
        // A mounting calibration marked in the log changes the angles after it, as on the page.
        for mark in &reader.marks()[marks_done..] {
            session.apply_mark(mark);
        }
        marks_done = reader.marks().len();
        session.push(&record.sample);
        if record.sample.imu == ImuId::Arm && session.stats().pairs > pairs {
            pairs = session.stats().pairs;
            if let Some(a) = session.live().angles {
                out.push(Point {
                    t_s: record.sample.t_s,
                    angles: [
                        a.flexion_extension_deg,
                        a.pronation_supination_deg,
                        a.radial_ulnar_deg,
                    ],
                });
            }
        }
    }
    Some(out)
}

/// The SVG chart of `raw`'s angles, or `None` when there is nothing to draw.
pub fn angle_chart_svg(raw: &[u8], limb: Limb) -> Option<String> {
    let points = replay(raw, limb)?;
    let (first, last) = (points.first()?.t_s, points.last()?.t_s);
    let span = (last - first).max(1.0);
    let (w, h, left, right, top, bottom) = (860.0, 300.0, 48.0, 12.0, 12.0, 36.0);
    let (pw, ph) = (w - left - right, h - top - bottom);
    let x = |t: f64| left + (t - first) / span * pw;
    // −120° … +120° covers every wrist angle; the scale is fixed so charts compare at a glance.
    let y = |deg: f64| top + (120.0 - deg.clamp(-120.0, 120.0)) / 240.0 * ph;
    let mut svg = String::new();
    let _ = write!(
        svg,
        r##"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {w} {h}" role="img" aria-labelledby="angle-chart-title" class="angle-chart"><title id="angle-chart-title">Wrist angles over the evaluation ({n} samples, {secs:.0} s): flexion/extension, pronation/supination and ulnar/radial deviation, degrees</title>"##,
        n = points.len(),
        secs = span
    );
    for deg in [-120, -90, -60, -30, 0, 30, 60, 90, 120] {
        let yy = y(f64::from(deg));
        let stroke = if deg == 0 { "#5b6675" } else { "#d5dbe3" };
        let _ = write!(
            svg,
            r##"<line x1="{left}" x2="{x2}" y1="{yy:.1}" y2="{yy:.1}" stroke="{stroke}" stroke-width="1"/><text x="{tx}" y="{ty:.1}" font-size="11" text-anchor="end" fill="#334155">{deg}°</text>"##,
            x2 = w - right,
            tx = left - 6.0,
            ty = yy + 4.0
        );
    }
    let step = nice_step(span);
    let mut t = 0.0;
    while t <= span + 1e-9 {
        let xx = x(first + t);
        let _ = write!(
            svg,
            r##"<line x1="{xx:.1}" x2="{xx:.1}" y1="{top}" y2="{yb}" stroke="#eef2f6" stroke-width="1"/><text x="{xx:.1}" y="{ty}" font-size="11" text-anchor="middle" fill="#334155">{label}</text>"##,
            yb = h - bottom,
            ty = h - bottom + 16.0,
            label = time_label(t)
        );
        t += step;
    }
    let stride = points.len().div_ceil(MAX_POINTS).max(1);
    for (i, color) in ["#0a5c8a", "#a4262c", "#1e7a3c"].into_iter().enumerate() {
        svg.push_str(r#"<polyline fill="none" stroke-width="1.5" stroke=""#);
        svg.push_str(color);
        svg.push_str(r#"" points=""#);
        for p in points.iter().step_by(stride) {
            let _ = write!(svg, "{:.1},{:.1} ", x(p.t_s), y(p.angles[i]));
        }
        svg.push_str(r#""/>"#);
    }
    let legend = [
        ("#0a5c8a", "Flexion (+) / extension (−)"),
        ("#a4262c", "Pronation (+) / supination (−)"),
        ("#1e7a3c", "Ulnar (+) / radial (−) deviation"),
    ];
    for (i, (color, label)) in legend.into_iter().enumerate() {
        let lx = left + 8.0 + i as f64 * 250.0;
        let ly = h - 6.0;
        let _ = write!(
            svg,
            r##"<rect x="{lx}" y="{ry}" width="14" height="4" fill="{color}"/><text x="{tx}" y="{ly}" font-size="12" fill="#1b2430">{label}</text>"##,
            ry = ly - 5.0,
            tx = lx + 20.0
        );
    }
    svg.push_str("</svg>");
    Some(svg)
}

/// A tick step of 1, 2, 5 × 10ⁿ seconds giving about 8 ticks.
fn nice_step(span_s: f64) -> f64 {
    let raw = span_s / 8.0;
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag)
}

/// `42 s`, `3:05`, `1:02:03`.
fn time_label(t_s: f64) -> String {
    let s = t_s.round() as i64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{}:{:02}", s / 60, s % 60),
        _ => format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bioglove_sim::{Scenario, SimConfig, simulate};

    #[test]
    fn the_chart_follows_the_recorded_angles() {
        let sim = simulate(
            &Scenario::by_name("flexion_palm_down").unwrap(),
            &SimConfig::ideal(2),
        )
        .unwrap();
        let raw = sim.raw_log();
        let points = replay(&raw, Limb::Right).unwrap();
        let peak = points.iter().map(|p| p.angles[0]).fold(0.0, f64::max);
        assert!(peak > 70.0, "flexion peak {peak}");
        let svg = angle_chart_svg(&raw, Limb::Right).unwrap();
        assert_eq!(svg.matches("<polyline").count(), 3);
        assert!(!svg.contains("style="), "no inline styles under the CSP");
        assert!(svg.contains("<title"));
    }

    #[test]
    fn a_marked_mounting_calibration_is_applied_to_the_chart() {
        use bioglove_core::protocol::Decoder;
        let config = SimConfig {
            misalignment_deg: bioglove_sim::kinematics::random_misalignment(3, 15.0),
            ..SimConfig::ideal(3)
        };
        let sim = simulate(&Scenario::mounting_calibration_then_flexion(4.0), &config).unwrap();
        let setup = EvaluationSetup::new("P-1", Limb::Right, Placement::Top);
        let mut session = EvaluationSession::new(setup, 0).unwrap();
        let (mut decoder, mut events) = (Decoder::new(), Vec::new());
        for n in &sim.notifications {
            events.clear();
            decoder.push(&n.bytes, n.receive_t_s, &mut events);
            events.iter().for_each(|e| session.push_event(e));
            if n.receive_t_s >= 4.0 && session.mounting_procedure().is_none() {
                session.start_mounting_calibration(n.receive_t_s).unwrap();
            }
        }
        let raw = session.raw_log();
        // The largest flexion after the procedure (the truth's is 60°).
        let peak = |raw: &[u8]| {
            replay(raw, Limb::Right)
                .unwrap()
                .iter()
                .filter(|p| p.t_s > 20.0)
                .map(|p| p.angles[0])
                .fold(0.0, f64::max)
        };
        let text = String::from_utf8(raw.to_vec()).unwrap();
        let unmarked: String = text
            .split_inclusive('\n')
            .filter(|l| !l.contains(" !"))
            .collect();
        let (with, without) = (peak(raw), peak(unmarked.as_bytes()));
        assert!((with - 60.0).abs() < 4.0, "{with}");
        assert!(
            (without - 60.0).abs() > (with - 60.0).abs() + 1.0,
            "{without} vs {with}"
        );
    }

    #[test]
    fn a_log_in_another_format_draws_nothing() {
        assert!(
            angle_chart_svg(b"*0.01;0.02;0.98;0.1;0.2;0.3;100;200;300#\n", Limb::Left).is_none()
        );
        assert!(angle_chart_svg(b"", Limb::Left).is_none());
        assert_eq!(time_label(65.0), "1:05");
        assert_eq!(nice_step(100.0), 20.0);
    }
}

//! A deep brain stimulation session's trials: ordered by improvement with the best setting
//! marked, and the chart of improvement against amplitude, one series per electrode track and
//! depth.

use crate::db::dbs::Trial;
use std::fmt::Write as _;

/// The trials, best improvement first (unmeasured last, ties in recording order), and the index
/// of the best valid one, if any trial was measured.
pub fn ranked(mut trials: Vec<Trial>) -> (Vec<Trial>, Option<usize>) {
    trials.sort_by(|a, b| {
        let key = |t: &Trial| (t.discarded, t.improvement.is_none());
        key(a)
            .cmp(&key(b))
            .then_with(|| {
                b.improvement
                    .unwrap_or(f64::NEG_INFINITY)
                    .total_cmp(&a.improvement.unwrap_or(f64::NEG_INFINITY))
            })
            .then_with(|| (a.recorded_at, a.evaluation_id).cmp(&(b.recorded_at, b.evaluation_id)))
    });
    let best = trials
        .first()
        .filter(|t| !t.discarded && t.improvement.is_some())
        .map(|_| 0);
    (trials, best)
}

/// The series name of a trial: its track and depth.
pub fn series_name(t: &Trial) -> String {
    format!("{} at {:+.1} mm", t.electrode_track, t.depth_mm)
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Improvement (%) against amplitude (mA), one polyline per track and depth (valid, measured
/// trials only), as SVG.
pub fn chart(trials: &[Trial]) -> String {
    const W: f64 = 640.0;
    const H: f64 = 260.0;
    const L: f64 = 48.0;
    const R: f64 = 170.0;
    const T: f64 = 12.0;
    const B: f64 = 36.0;
    let mut series: Vec<(String, Vec<&Trial>)> = Vec::new();
    for t in trials
        .iter()
        .filter(|t| !t.discarded && t.improvement.is_some())
    {
        let name = series_name(t);
        match series.iter_mut().find(|(n, _)| *n == name) {
            Some((_, v)) => v.push(t),
            None => series.push((name, vec![t])),
        }
    }
    for (_, v) in series.iter_mut() {
        v.sort_by(|a, b| a.amplitude_ma.total_cmp(&b.amplitude_ma));
    }
    let amps = series
        .iter()
        .flat_map(|(_, v)| v.iter().map(|t| t.amplitude_ma));
    let x_hi = amps.fold(1.0_f64, f64::max).ceil();
    let y_lo = series
        .iter()
        .flat_map(|(_, v)| v.iter().filter_map(|t| t.improvement))
        .fold(0.0_f64, f64::min)
        .floor();
    let y_hi = 100.0_f64;
    let x = |a: f64| L + a / x_hi * (W - L - R);
    let y = |v: f64| T + (y_hi - v) / (y_hi - y_lo) * (H - T - B);
    let mut o = String::new();
    let _ = write!(
        o,
        r#"<svg class="trend dbs" viewBox="0 0 {W} {H}" width="{W}" height="{H}" role="img" aria-labelledby="dbs-t dbs-d" xmlns="http://www.w3.org/2000/svg"><title id="dbs-t">Rigidity improvement against amplitude</title><desc id="dbs-d">{} series of electrode track and depth</desc>"#,
        series.len()
    );
    let _ = write!(
        o,
        r#"<g class="axis"><line x1="{L}" x2="{L}" y1="{T}" y2="{:.1}"/><line x1="{L}" x2="{:.1}" y1="{:.1}" y2="{:.1}"/>"#,
        H - B,
        W - R,
        H - B,
        H - B
    );
    let mut v = (y_lo / 20.0).floor() * 20.0;
    while v <= y_hi {
        let _ = write!(
            o,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{v:.0}%</text>"#,
            L - 4.0,
            y(v) + 4.0
        );
        v += 20.0;
    }
    let steps = x_hi.clamp(1.0, 10.0) as i64;
    for i in 0..=steps {
        let a = x_hi * i as f64 / steps as f64;
        let _ = write!(
            o,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{a:.1}</text>"#,
            x(a),
            H - B + 14.0
        );
    }
    let _ = write!(
        o,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">amplitude (mA)</text></g>"#,
        L + (W - L - R) / 2.0,
        H - 4.0
    );
    for (i, (name, pts)) in series.iter().enumerate() {
        let class = format!("series k{}", i % 6);
        let coords: Vec<String> = pts
            .iter()
            .map(|t| {
                format!(
                    "{:.1},{:.1}",
                    x(t.amplitude_ma),
                    y(t.improvement.unwrap_or(0.0))
                )
            })
            .collect();
        if pts.len() > 1 {
            let _ = write!(
                o,
                r#"<polyline class="{class}" points="{}"/>"#,
                coords.join(" ")
            );
        }
        for (t, c) in pts.iter().zip(&coords) {
            let (cx, cy) = c.split_once(',').unwrap_or(("0", "0"));
            let _ = write!(
                o,
                r#"<g class="point {class}" data-evaluation="{}"><circle cx="{cx}" cy="{cy}" r="4"/><title>{} · {:.1} mA · {:.1}%</title></g>"#,
                t.evaluation_id,
                esc(name),
                t.amplitude_ma,
                t.improvement.unwrap_or(0.0)
            );
        }
        let ly = T + 8.0 + i as f64 * 16.0;
        let _ = write!(
            o,
            r#"<g class="legend"><line class="{class}" x1="{:.1}" x2="{:.1}" y1="{ly:.1}" y2="{ly:.1}"/><text x="{:.1}" y="{:.1}">{}</text></g>"#,
            W - R + 8.0,
            W - R + 26.0,
            W - R + 30.0,
            ly + 4.0,
            esc(name)
        );
    }
    o.push_str("</svg>");
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(id: i64, imp: Option<f64>, discarded: bool) -> Trial {
        Trial {
            evaluation_id: id,
            recorded_at: id,
            improvement: imp,
            discarded,
            electrode_track: "central".into(),
            depth_mm: -1.0,
            contact: 1,
            amplitude_ma: id as f64,
            pulse_width_us: 60.0,
            frequency_hz: 130.0,
        }
    }

    #[test]
    fn best_first_unmeasured_and_discarded_last() {
        let (r, best) = ranked(vec![
            trial(1, Some(20.0), false),
            trial(2, None, false),
            trial(3, Some(90.0), true),
            trial(4, Some(55.0), false),
            trial(5, Some(55.0), false),
        ]);
        let ids: Vec<i64> = r.iter().map(|t| t.evaluation_id).collect();
        assert_eq!(ids, [4, 5, 1, 2, 3]);
        assert_eq!(best, Some(0));
        let (_, none) = ranked(vec![trial(1, None, false)]);
        assert_eq!(none, None);
        assert_eq!(chart(&r).matches("<circle").count(), 3);
    }
}

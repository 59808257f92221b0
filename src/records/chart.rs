//! The trend chart of one movement as SVG, written here rather than with plotters: the page needs
//! a chart that reads without JavaScript, in print and with a screen reader (a `<title>` and
//! `<desc>`, a `<title>` per point, series told apart by line style and marker as well as colour,
//! CSS classes the print stylesheet can restyle), and that is a few dozen elements of text.

use super::history::{MeasureHistory, Point};
use super::reference;
use crate::domain::{Limb, Methodology};
use crate::web::views;
use std::fmt::Write as _;

const W: f64 = 640.0;
const H: f64 = 240.0;
const LEFT: f64 = 48.0;
const RIGHT: f64 = 150.0;
const TOP: f64 = 14.0;
const BOTTOM: f64 = 34.0;

/// Escapes text for SVG/XML content and attributes.
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A "nice" tick step for a span of `span` with about `n` ticks.
fn step(span: f64, n: f64) -> f64 {
    let raw = (span / n).max(1e-9);
    let mag = 10_f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|f| f * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag)
}

/// The SVG of `h`; `id` makes its element ids unique on the page.
pub fn svg(h: &MeasureHistory, id: &str) -> String {
    let unit = h.measure.unit().symbol();
    let label = h.measure.label();
    let all: Vec<&Point> = h.left.iter().chain(&h.right).collect();
    let reference = reference::of(h.measure);
    let (t0, t1) = match (
        all.iter().map(|p| p.at_ms).min(),
        all.iter().map(|p| p.at_ms).max(),
    ) {
        (Some(a), Some(b)) if b > a => (a, b),
        (Some(a), _) => (a - 86_400_000, a + 86_400_000),
        _ => (0, 86_400_000),
    };
    let mut hi = all.iter().map(|p| p.value).fold(0.0_f64, f64::max);
    let mut lo = all.iter().map(|p| p.value).fold(0.0_f64, f64::min);
    if let Some(r) = reference {
        hi = hi.max(r.normal.deg).max(r.functional.deg);
        lo = lo.min(0.0);
    }
    let s = step((hi - lo).max(10.0), 5.0);
    let (lo, hi) = (
        (lo / s).floor() * s,
        (hi / s).ceil() * s + if hi == 0.0 { s } else { 0.0 },
    );
    let x = |t: i64| LEFT + (t - t0) as f64 / (t1 - t0) as f64 * (W - LEFT - RIGHT);
    let y = |v: f64| TOP + (hi - v) / (hi - lo) * (H - TOP - BOTTOM);
    let mut o = String::new();
    let desc = describe(h);
    let id = esc(id);
    let _ = write!(
        o,
        r#"<svg class="trend" viewBox="0 0 {W} {H}" width="{W}" height="{H}" role="img" aria-labelledby="{id}-t {id}-d" xmlns="http://www.w3.org/2000/svg"><title id="{id}-t">{} over time</title><desc id="{id}-d">{}</desc>"#,
        esc(label),
        esc(&desc)
    );
    // Reference band: between the functional range and the normal range of motion.
    if let Some(r) = reference {
        let (a, b) = (
            r.functional.deg.min(r.normal.deg),
            r.functional.deg.max(r.normal.deg),
        );
        let _ = write!(
            o,
            r#"<rect class="band" x="{LEFT}" y="{:.1}" width="{:.1}" height="{:.1}"><title>From the functional range ({}°, {}) to the normal range of motion ({}°, {})</title></rect>"#,
            y(b),
            W - LEFT - RIGHT,
            y(a) - y(b),
            r.functional.deg,
            esc(r.functional.source),
            r.normal.deg,
            esc(r.normal.source)
        );
        for (class, v, text) in [
            (
                "ref normal",
                r.normal.deg,
                format!("normal {}°", r.normal.deg),
            ),
            (
                "ref functional",
                r.functional.deg,
                format!("functional {}°", r.functional.deg),
            ),
        ] {
            let _ = write!(
                o,
                r#"<line class="{class}" x1="{LEFT}" x2="{:.1}" y1="{:.1}" y2="{:.1}"/><text class="ref-label" x="{:.1}" y="{:.1}">{}</text>"#,
                W - RIGHT,
                y(v),
                y(v),
                W - RIGHT + 4.0,
                y(v) + 4.0,
                esc(&text)
            );
        }
    }
    // Axes and ticks.
    let _ = write!(
        o,
        r#"<g class="axis"><line x1="{LEFT}" x2="{LEFT}" y1="{TOP}" y2="{:.1}"/><line x1="{LEFT}" x2="{:.1}" y1="{:.1}" y2="{:.1}"/>"#,
        H - BOTTOM,
        W - RIGHT,
        H - BOTTOM,
        H - BOTTOM
    );
    let mut v = lo;
    while v <= hi + 1e-9 {
        let _ = write!(
            o,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{v:.0}{unit}</text>"#,
            LEFT - 4.0,
            y(v) + 4.0
        );
        v += s;
    }
    let ticks = if t1 - t0 <= 2 * 86_400_000 { 1 } else { 3 };
    for i in 0..=ticks {
        let t = t0 + (t1 - t0) * i / ticks;
        let day = views::iso_utc(t).get(..10).unwrap_or_default().to_owned();
        let _ = write!(
            o,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{day}</text>"#,
            x(t),
            H - BOTTOM + 16.0
        );
    }
    o.push_str("</g>");
    // Series: left solid with circles, right dashed with squares; passive points hollow.
    for (limb, series) in [(Limb::Left, &h.left), (Limb::Right, &h.right)] {
        let class = format!("series s-{}", limb.as_str());
        if series.len() > 1 {
            let pts: Vec<String> = series
                .iter()
                .map(|p| format!("{:.1},{:.1}", x(p.at_ms), y(p.value)))
                .collect();
            let _ = write!(
                o,
                r#"<polyline class="{class}" points="{}"/>"#,
                pts.join(" ")
            );
        }
        for p in series.iter() {
            let (cx, cy) = (x(p.at_ms), y(p.value));
            let hollow = if p.methodology == Methodology::Passive {
                " hollow"
            } else {
                ""
            };
            let tip = format!(
                "{} · {} · {} · {:.1}{unit}",
                views::display_utc(p.at_ms),
                limb.as_str(),
                p.methodology.as_str(),
                p.value
            );
            let shape = match limb {
                Limb::Left => format!(r#"<circle cx="{cx:.1}" cy="{cy:.1}" r="4"/>"#),
                Limb::Right => format!(
                    r#"<rect x="{:.1}" y="{:.1}" width="8" height="8"/>"#,
                    cx - 4.0,
                    cy - 4.0
                ),
            };
            let _ = write!(
                o,
                r#"<g class="point p-{}{hollow}" data-evaluation="{}">{shape}<title>{}</title></g>"#,
                limb.as_str(),
                p.evaluation_id,
                esc(&tip)
            );
        }
    }
    // Legend, in the right margin above the axis labels.
    let lx = W - RIGHT + 4.0;
    let (y1, y2) = (H - BOTTOM - 22.0, H - BOTTOM - 8.0);
    let _ = write!(
        o,
        r#"<g class="legend"><line class="series s-left" x1="{lx}" x2="{:.1}" y1="{y1:.1}" y2="{y1:.1}"/><text x="{:.1}" y="{:.1}">left</text><line class="series s-right" x1="{lx}" x2="{:.1}" y1="{y2:.1}" y2="{y2:.1}"/><text x="{:.1}" y="{:.1}">right</text></g>"#,
        lx + 18.0,
        lx + 22.0,
        y1 + 4.0,
        lx + 18.0,
        lx + 22.0,
        y2 + 4.0
    );
    o.push_str("</svg>");
    o
}

/// The chart's text alternative: per limb, how many values and the latest one.
pub fn describe(h: &MeasureHistory) -> String {
    let unit = h.measure.unit().symbol();
    let side = |name: &str, s: &[Point]| match s.last() {
        None => format!("{name}: not measured"),
        Some(p) => format!(
            "{name}: {} evaluation{}, latest {:.1}{unit} on {}",
            s.len(),
            if s.len() == 1 { "" } else { "s" },
            p.value,
            views::display_utc(p.at_ms)
        ),
    };
    format!("{}; {}", side("Left", &h.left), side("Right", &h.right))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Measure;

    #[test]
    fn the_svg_has_one_marker_per_value_and_escapes_text() {
        let p = |id, at, v| Point {
            evaluation_id: id,
            at_ms: at,
            value: v,
            methodology: Methodology::Active,
            uncertainty_deg: None,
        };
        let h = MeasureHistory {
            measure: Measure::Flexion,
            left: vec![p(1, 0, 40.0), p(2, 86_400_000 * 10, 60.0)],
            right: vec![p(3, 86_400_000 * 5, 75.0)],
            changes: vec![],
            contralateral: None,
        };
        let s = svg(&h, "c<1>");
        assert!(s.starts_with("<svg") && s.ends_with("</svg>"));
        assert_eq!(s.matches("class=\"point p-left").count(), 2);
        assert_eq!(s.matches("class=\"point p-right").count(), 1);
        assert_eq!(s.matches("<polyline").count(), 1, "one value: no line");
        assert!(s.contains("c&lt;1&gt;-t"));
        assert!(s.contains("normal 80°") && s.contains("functional 54°"));
        assert!(describe(&h).contains("latest 60.0°"));
    }
}

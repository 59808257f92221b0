//! SVG figures of the study, drawn with plotters' SVG backend (no system fonts needed).

use plotters::prelude::*;

use crate::stats::BlandAltman;

const SIZE: (u32, u32) = (900, 560);
const COLOURS: [RGBColor; 3] = [
    RGBColor(200, 40, 40),
    RGBColor(30, 110, 200),
    RGBColor(30, 150, 60),
];

/// plotters' errors carry the backend's error type, which is not `Send + Sync`: flatten to text.
fn err<E: std::fmt::Display>(e: E) -> String {
    format!("plot: {e}")
}

/// The legend sample of a line series: a short stroke in its style.
fn line_key(style: impl Into<ShapeStyle>) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    let style = style.into();
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style)
}

/// Draws the series legend, boxed in the upper right corner as in every figure of the study.
fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)
}

/// Padded bounds of the finite values in `values`; a flat or empty series gets a unit span.
fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = (hi - lo).max(1e-9);
    let pad = if hi - lo < 1e-9 { 0.5 } else { 0.05 * span };
    (lo - pad, hi + pad)
}

/// RMSE (raw and after the moving average) of roll, pitch and yaw against β, with the global β
/// marked.
pub fn rmse_vs_gain(
    x_label: &str,
    gains: &[f64],
    rmse: &[[f64; 3]],
    rmse_ma3: &[[f64; 3]],
    marked: Option<f64>,
) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (x0, x1) = bounds(gains.iter().copied());
        let (_, y1) = bounds(rmse.iter().chain(rmse_ma3).flat_map(|r| r.iter().copied()));
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("RMSE vs {x_label}"), ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(56)
            .build_cartesian_2d(x0..x1, 0.0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .x_desc(x_label)
            .y_desc("RMSE (deg)")
            .draw()
            .map_err(err)?;
        for (k, name) in super::eval::ANGLES.iter().enumerate() {
            let colour = COLOURS[k];
            let pts = gains
                .iter()
                .zip(rmse)
                .map(|(&g, r)| (g, r[k]))
                .filter(|p| p.1.is_finite());
            chart
                .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                .map_err(err)?
                .label(name.to_string())
                .legend(line_key(colour.stroke_width(2)));
            let pts = gains
                .iter()
                .zip(rmse_ma3)
                .map(|(&g, r)| (g, r[k]))
                .filter(|p| p.1.is_finite());
            let light = colour.mix(0.45);
            chart
                .draw_series(LineSeries::new(pts, light.stroke_width(1)))
                .map_err(err)?
                .label(format!("{name}, 3-sample average"))
                .legend(line_key(light.stroke_width(1)));
        }
        if let Some(g) = marked {
            chart
                .draw_series(LineSeries::new([(g, 0.0), (g, y1)], BLACK.mix(0.6)))
                .map_err(err)?
                .label(format!("global {x_label} = {g}"))
                .legend(line_key(BLACK.mix(0.6)));
        }
        draw_legend(&mut chart)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// A Bland-Altman plot: mean of estimate and truth against their difference, with the bias and
/// the ±1.96 SD limits. `highlight` marks the static-hold samples in a second colour.
pub fn bland_altman(
    angle: &str,
    means: &[f64],
    diffs: &[f64],
    highlight: &[bool],
    ba: &BlandAltman,
) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (x0, x1) = bounds(means.iter().copied());
        let (y0, y1) = bounds(
            diffs
                .iter()
                .copied()
                .chain([ba.lower_limit, ba.upper_limit]),
        );
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("Bland-Altman, {angle}: estimate - truth"),
                ("sans-serif", 22),
            )
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(56)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .x_desc("mean of estimate and truth (deg)")
            .y_desc("difference (deg)")
            .draw()
            .map_err(err)?;
        let moving = COLOURS[1].mix(0.35);
        let still = COLOURS[0].mix(0.6);
        chart
            .draw_series(
                means
                    .iter()
                    .zip(diffs)
                    .zip(highlight)
                    .filter(|((m, d), _)| m.is_finite() && d.is_finite())
                    .map(|((&m, &d), &h)| {
                        Circle::new((m, d), 2, if h { still.filled() } else { moving.filled() })
                    }),
            )
            .map_err(err)?;
        let lines = [
            (
                ba.mean_diff,
                format!("mean {:.3}", ba.mean_diff),
                BLACK.mix(0.8),
            ),
            (
                ba.upper_limit,
                format!("+1.96 SD {:.3}", ba.upper_limit),
                COLOURS[2].mix(0.9),
            ),
            (
                ba.lower_limit,
                format!("-1.96 SD {:.3}", ba.lower_limit),
                COLOURS[2].mix(0.9),
            ),
        ];
        for (y, label, style) in lines {
            chart
                .draw_series(LineSeries::new([(x0, y), (x1, y)], style.stroke_width(2)))
                .map_err(err)?
                .label(label)
                .legend(line_key(style.stroke_width(2)));
        }
        chart
            .draw_series(std::iter::once(Circle::new((x0, y0), 0, still.filled())))
            .map_err(err)?
            .label("static hold")
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, still.filled()));
        chart
            .draw_series(std::iter::once(Circle::new((x0, y0), 0, moving.filled())))
            .map_err(err)?
            .label("moving")
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, moving.filled()));
        draw_legend(&mut chart)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// Estimate and truth of roll, pitch and yaw against time, one panel per angle; each panel is
/// `(time s, estimate deg, truth deg)` (an empty panel says so).
pub fn estimate_vs_truth(
    panels: &[(Vec<f64>, Vec<f64>, Vec<f64>); 3],
    title: &str,
) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (SIZE.0, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(title, ("sans-serif", 22)).map_err(err)?;
        let areas = root.split_evenly((3, 1));
        for (k, area) in areas.iter().enumerate() {
            let (t_s, estimate, truth) = &panels[k];
            let (x0, x1) = bounds(t_s.iter().copied());
            let (y0, y1) = bounds(estimate.iter().chain(truth).copied());
            let mut chart = ChartBuilder::on(area)
                .margin(8)
                .x_label_area_size(36)
                .y_label_area_size(56)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(err)?;
            let y_desc = if t_s.is_empty() {
                format!("{} (not scored)", super::eval::ANGLES[k])
            } else {
                format!("{} (deg)", super::eval::ANGLES[k])
            };
            chart
                .configure_mesh()
                .light_line_style(WHITE)
                .x_desc("time (s)")
                .y_desc(y_desc)
                .draw()
                .map_err(err)?;
            if t_s.is_empty() {
                continue;
            }
            chart
                .draw_series(LineSeries::new(
                    t_s.iter().zip(truth).map(|(&t, &v)| (t, v)),
                    BLACK.stroke_width(2),
                ))
                .map_err(err)?
                .label("truth")
                .legend(line_key(BLACK.stroke_width(2)));
            let colour = COLOURS[k];
            chart
                .draw_series(LineSeries::new(
                    t_s.iter().zip(estimate).map(|(&t, &v)| (t, v)),
                    colour.stroke_width(1),
                ))
                .map_err(err)?
                .label("estimate")
                .legend(line_key(colour.stroke_width(1)));
            draw_legend(&mut chart)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// Heat map of the distance from the origin of the (roll, pitch, yaw) RMSE over a two-gain grid
/// (`xs` across, `ys` up; `distance` y-major), darker = better, with the chosen point marked:
/// the Mahony grid (Kp, Ki) and the VQF grid (τ_acc, τ_mag).
pub fn gain_map(
    title: &str,
    (x_desc, y_desc): (&str, &str),
    kps: &[f64],
    kis: &[f64],
    distance: &[f64],
    marked: Option<(f64, f64)>,
) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let half = |v: &[f64]| {
            if v.len() > 1 {
                (v[1] - v[0]) / 2.0
            } else {
                0.5
            }
        };
        let (hx, hy) = (half(kps), half(kis));
        let xr =
            (kps.first().copied().unwrap_or(0.0) - hx)..(kps.last().copied().unwrap_or(1.0) + hx);
        let yr =
            (kis.first().copied().unwrap_or(0.0) - hy)..(kis.last().copied().unwrap_or(1.0) + hy);
        let finite: Vec<f64> = distance.iter().copied().filter(|d| d.is_finite()).collect();
        let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
        // Cap the colour scale at 4× the best, so the interesting region keeps its contrast.
        let hi = finite
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
            .min(4.0 * lo.max(1e-9));
        let caption = format!(
            "{title}: |(RMSE roll, pitch, yaw)|, darkest {lo:.2} deg, white >= {hi:.2} deg"
        );
        let mut chart = ChartBuilder::on(&root)
            .caption(caption, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(56)
            .build_cartesian_2d(xr, yr)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .disable_mesh()
            .draw()
            .map_err(err)?;
        let cells = kis
            .iter()
            .enumerate()
            .flat_map(|(j, &ki)| kps.iter().enumerate().map(move |(i, &kp)| (i, j, kp, ki)));
        chart
            .draw_series(cells.map(|(i, j, kp, ki)| {
                let d = distance[j * kps.len() + i];
                let f = if d.is_finite() && hi > lo {
                    ((d - lo) / (hi - lo)).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let shade = (40.0 + 215.0 * f) as u8;
                Rectangle::new(
                    [(kp - hx, ki - hy), (kp + hx, ki + hy)],
                    RGBColor(shade, shade, 255).filled(),
                )
            }))
            .map_err(err)?;
        if let Some((kp, ki)) = marked {
            chart
                .draw_series(std::iter::once(Circle::new(
                    (kp, ki),
                    6,
                    COLOURS[0].stroke_width(3),
                )))
                .map_err(err)?
                .label(format!("global Kp = {kp}, Ki = {ki}"))
                .legend(|(x, y)| Circle::new((x + 10, y), 5, COLOURS[0].stroke_width(3)));
            draw_legend(&mut chart)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_render_to_svg_with_text() {
        let g = [0.0, 0.1, 0.2];
        let r = [[3.0, 2.0, 1.0], [1.0, 1.5, 2.0], [2.0, 2.5, 3.0]];
        let svg = rmse_vs_gain("beta", &g, &r, &r, Some(0.1)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("RMSE vs beta") && svg.contains("polyline")
        );
        // The legend names every series, the marked gain included.
        for label in ["roll", "yaw, 3-sample average", "global beta = 0.1"] {
            assert!(svg.contains(label), "legend lacks {label:?}");
        }
        let ba = BlandAltman::new(&[1.0, 2.0, 3.0], &[1.1, 1.9, 3.2]).unwrap();
        let svg = bland_altman(
            "roll",
            &[1.0, 2.0, 3.0],
            &[0.1, -0.1, 0.2],
            &[true, false, true],
            &ba,
        )
        .unwrap();
        assert!(svg.contains("circle") && svg.contains("Bland-Altman"));
        for label in ["static hold", "moving", "+1.96 SD", "-1.96 SD"] {
            assert!(svg.contains(label), "legend lacks {label:?}");
        }
        let panel = (vec![0.0, 1.0], vec![0.0, 1.1], vec![0.0, 1.0]);
        let svg =
            estimate_vs_truth(&[panel.clone(), (vec![], vec![], vec![]), panel], "test").unwrap();
        assert!(svg.contains("truth") && svg.contains("not scored"));
        let svg = gain_map(
            "Mahony",
            ("Kp", "Ki"),
            &[0.0, 1.0],
            &[0.0, 0.5],
            &[1.0, 2.0, 3.0, f64::NAN],
            Some((0.0, 0.0)),
        )
        .unwrap();
        assert!(svg.contains("rect"));
    }
}

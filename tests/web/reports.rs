//! Printable reports: one evaluation (maxima, % of the clinician's targets, reference ranges,
//! quality marks, the angle chart, notes) and a patient's history, over HTTP on both engines; and in headless Chromium, printed
//! to PDF on A4 and US Letter (screenshots and PDFs kept as artifacts).

use crate::chrome::{Browser, screenshots, sign_in_at};
use crate::common::*;
use crate::on_both_engines;
use bioglove_core::session::Targets;
use fantoccini::Locator;
use fantoccini::wd::{PrintConfiguration, PrintSize};

const DAY: i64 = 86_400_000;

/// A patient with a few evaluations of both limbs; the last has notes, quality marks with doubts
/// and a replayable raw log (the longest report: marks and the angle chart). Returns its ids.
async fn plant(app: &TestApp, f: &Fixture) -> Vec<i64> {
    let t0 = 1_762_000_000_000;
    let mut ids = vec![];
    for (i, (limb, flexion)) in [
        ("left", 45.0),
        ("right", 78.0),
        ("left", 52.0),
        ("left", 66.0),
    ]
    .into_iter()
    .enumerate()
    {
        ids.push(
            add_evaluation(
                &app.db,
                f.a1,
                "REPORT-1",
                t0 + i as i64 * 7 * DAY,
                limb,
                flexion,
                false,
            )
            .await,
        );
    }
    sqlx::query("UPDATE evaluations SET notes = $1, sensor_position = 'top' WHERE id = $2")
        .bind("Pain at end of range.\nRe-test in 2 weeks <b>not bold</b>")
        .bind(ids[3])
        .execute(app.db.pool())
        .await
        .unwrap();
    let doubtful = bioglove_wire::Quality {
        field_rejected_share: 0.3,
        frames_dropped: 120,
        frames_dropped_share: 0.07,
        mounting_calibrated: false,
        angle_uncertainty_deg: 12.0,
        ..clean_quality(1.0)
    };
    set_quality(&app.db, ids[3], &doubtful).await;
    attach_sim_raw_log(&app.db, ids[3], "flexion_palm_down").await;
    ids
}

async fn reports_state_what_the_clinician_needs(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let ids = plant(app, &f).await;
    // a1's own flexion target: 66° is 60% of 110°.
    let targets = Targets {
        flexion_deg: 110.0,
        ..Targets::default()
    };
    bioglove::db::preferences::put(&app.db, f.a1, &targets)
        .await
        .unwrap();

    let mut a1 = app.client();
    a1.sign_in("a1", PW).await;
    let detail = a1.get(&format!("/evaluations/{}", ids[3])).await;
    assert!(
        detail
            .body
            .contains(&format!("href=\"/evaluations/{}/report\"", ids[3]))
    );
    let r = a1.get(&format!("/evaluations/{}/report", ids[3])).await;
    assert_eq!(r.status, 200, "{}", head(&r.body, 400));
    let b = &r.body;
    assert!(b.contains("class=\"report paper-a4\""));
    let css = a1.get("/static/css/report.css").await;
    assert_eq!(css.status, 200);
    assert!(css.body.contains("@page a4") && css.body.contains("@page letter"));
    for expected in [
        "Hospital A",
        "REPORT-1",
        "Test a1 (a1)",
        "<dt>Limb</dt><dd>left</dd>",
        "<dt>Methodology</dt><dd>active</dd>",
        "<dt>Sensor position</dt><dd>top</dd>",
        "(targets: the clinician's)",
        "66.0°",
        "110°",
        "60%",
        "80° (AAOS 1965; Greene &#38; Heckman 1994)",
        "54° (Ryu et al. 1991)",
        "50° (Morrey et al. 1981)",
        "Pain at end of range.",
        "&#60;b&#62;not bold&#60;/b&#62;",
        "J Bone Joint Surg Am 1981",
        "href=\"/evaluations/",
        "<th scope=\"row\">Magnetic field rejected</th><td>30 % of the time</td>",
        "3 of 9 marks flagged: check before relying on the angles.",
        "class=\"angle-chart\"",
    ] {
        assert!(
            b.contains(expected),
            "missing {expected:?} in {}",
            head(b, 6000)
        );
    }
    // Extension: 60 of the default 70° target.
    assert!(b.contains("<th scope=\"row\">Extension</th><td class=\"num\">60.0°</td><td class=\"num\">70°</td><td class=\"num\">86%</td>"));
    let letter = a1
        .get(&format!("/evaluations/{}/report?paper=letter", ids[3]))
        .await;
    assert!(letter.body.contains("class=\"report paper-letter\""));
    assert!(letter.body.contains("?paper=a4\""));

    // The patient's history report: the page's charts and table, standalone.
    let url = format!("/patient/report?institution={}&id=REPORT-1", f.inst_a);
    let h = a1.get(&url).await;
    assert_eq!(h.status, 200);
    assert!(h.body.contains("patient history") && h.body.contains("<svg class=\"trend\""));
    assert!(
        !h.body.contains("class=\"topbar\""),
        "no navigation on a report"
    );
    for id in &ids {
        assert!(h.body.contains(&format!("id=\"evaluation-{id}\"")));
    }
    let patient = a1
        .get(&format!("/patient?institution={}&id=REPORT-1", f.inst_a))
        .await;
    assert!(patient.body.contains("/patient/report?institution="));

    // As the pages: another institution's clinician finds nothing.
    let mut b1 = app.client();
    b1.sign_in("b1", PW).await;
    assert_eq!(
        b1.get(&format!("/evaluations/{}/report", ids[3]))
            .await
            .status,
        404
    );
    assert_eq!(b1.get(&url).await.status, 404);
    assert_ne!(app.client().get(&url).await.status, 200);
}
on_both_engines!(
    reports_state_what_the_clinician_needs_both,
    reports_state_what_the_clinician_needs
);

/// The page boxes of a PDF (`/MediaBox [0 0 w h]`), in points.
fn media_boxes(pdf: &[u8]) -> Vec<(f64, f64)> {
    let text = String::from_utf8_lossy(pdf);
    text.split("/MediaBox [")
        .skip(1)
        .filter_map(|s| {
            let nums: Vec<f64> = s
                .split(']')
                .next()?
                .split_whitespace()
                .filter_map(|n| n.parse().ok())
                .collect();
            (nums.len() == 4).then(|| (nums[2] - nums[0], nums[3] - nums[1]))
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reports_print_to_pdf_on_a4_and_letter() {
    let Some(browser) = Browser::start().await else {
        return;
    };
    let c = browser.client.clone();
    let shots = screenshots();
    let app = TestApp::spawn(Engine::Sqlite).await.unwrap();
    let f = Fixture::seed(&app.db).await;
    let ids = plant(&app, &f).await;
    sign_in_at(&c, &app.base, "a1").await;

    c.goto(&format!(
        "{}/patient?institution={}&id=REPORT-1",
        app.base, f.inst_a
    ))
    .await
    .unwrap();
    let charts = c.find_all(Locator::Css("svg.trend")).await.unwrap();
    assert_eq!(charts.len(), 5, "five movements measured");
    std::fs::write(
        shots.join("7-patient-history.png"),
        c.screenshot().await.unwrap(),
    )
    .unwrap();

    for (paper, size, points) in [
        ("a4", PrintSize::A4, (595.0, 842.0)),
        ("letter", PrintSize::US_LETTER, (612.0, 792.0)),
    ] {
        c.goto(&format!(
            "{}/evaluations/{}/report?paper={paper}",
            app.base, ids[3]
        ))
        .await
        .unwrap();
        c.find(Locator::Css("button[data-print]")).await.unwrap();
        std::fs::write(
            shots.join(format!("8-evaluation-report-{paper}.png")),
            c.screenshot().await.unwrap(),
        )
        .unwrap();
        let config = PrintConfiguration::builder()
            .size(size.clone())
            .build()
            .unwrap();
        let pdf = c.print(config).await.unwrap();
        assert!(pdf.starts_with(b"%PDF"));
        std::fs::write(shots.join(format!("8-evaluation-report-{paper}.pdf")), &pdf).unwrap();
        let boxes = media_boxes(&pdf);
        // One evaluation, with its quality marks and angle chart, fits on one page of either
        // paper.
        assert_eq!(boxes.len(), 1, "{paper}: {boxes:?}");
        let (w, h) = boxes[0];
        assert!(
            (w - points.0).abs() < 2.0 && (h - points.1).abs() < 2.0,
            "{paper}: {w}×{h}"
        );

        c.goto(&format!(
            "{}/patient/report?institution={}&id=REPORT-1&paper={paper}",
            app.base, f.inst_a
        ))
        .await
        .unwrap();
        let pdf = c
            .print(PrintConfiguration::builder().size(size).build().unwrap())
            .await
            .unwrap();
        assert!(pdf.starts_with(b"%PDF"));
        assert!(!media_boxes(&pdf).is_empty());
        std::fs::write(shots.join(format!("9-patient-report-{paper}.pdf")), &pdf).unwrap();
    }
    browser.close().await;
    app.finish().await;
    eprintln!("screenshots and PDFs in {}", shots.display());
}

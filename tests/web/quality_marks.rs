//! Quality marks on the pages: an evaluation uploaded with marks (through the API, as the
//! browser client sends them) shows them in words beside the angles on its detail page and its
//! report, flagged where they should make a clinician doubt the angles; one without marks says
//! "not recorded". The patient page judges changes by the evaluations' own uncertainty. And in
//! headless Chromium, the pages with marks pass axe-core.

use crate::chrome::{Browser, assert_accessible, shot, sign_in_at};
use crate::common::*;
use crate::on_both_engines;
use fantoccini::Locator;
use serde_json::json;

const DAY: i64 = 86_400_000;

/// The quality section of a page.
fn marks_section(body: &str) -> &str {
    body.split("id=\"quality-marks\"")
        .nth(1)
        .and_then(|s| s.split("</section>").next())
        .unwrap_or_else(|| panic!("no quality section in {}", head(body, 3000)))
}

/// Uploads an evaluation with `quality` through the API with `c`'s browser session; its id.
async fn upload_with(
    app: &TestApp,
    c: &mut TestClient,
    patient: &str,
    quality: serde_json::Value,
) -> i64 {
    let uuid = uuid::Uuid::new_v4().to_string();
    let body = json!({
        "uuid": uuid, "patient_id": patient, "date_time": "2026-12-16T10:20:30+01:00",
        "max_flexion": 61.5, "max_extension": 55.0, "max_pronation": 80.0,
        "max_supination": 82.25, "max_radial_deviation": 18.0, "max_ulnar_deviation": 29.0,
        "max_rigidity_improvement": 0.0, "limb": "right", "sensor_position": "top",
        "methodology": "active", "algorithm": "vqf/default", "client_version": "bioglove-test/1.0",
        "quality": quality
    });
    let csrf = c.ensure_csrf().await;
    let r = c
        .request(
            "POST",
            "/api/v1/evaluations",
            &[("x-csrf-token", &csrf)],
            Some((body.to_string(), "application/json")),
        )
        .await;
    assert_eq!(r.status, 201, "{}", head(&r.body, 600));
    bioglove::db::uploads::id_by_uuid(&app.db, &uuid)
        .await
        .unwrap()
        .unwrap()
}

async fn the_detail_page_and_the_report_show_the_marks(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let mut a1 = app.client();
    a1.sign_in("a1", PW).await;
    // A disturbed recording: the field rejected a third of the time, the hand–forearm heading
    // unconfirmed for 30 % of the poses, an accelerometer off 1 g at rest for 40 % of them (the
    // glove switched on tilted), 6 % of the frames lost.
    let disturbed = upload_with(
        app,
        &mut a1,
        "QM-1",
        json!({
            "field_rejected_share": 0.34, "relative_heading_held_share": 0.1,
            "relative_heading_unconfirmed_share": 0.3, "accelerometer_offset_share": 0.4, "frames_dropped": 240, "frames_dropped_share": 0.06, "mounting_calibrated": false,
            "heading_held_share": 0.0, "angle_uncertainty_deg": 6.2, "glove_checked": false
        }),
    )
    .await;
    attach_sim_raw_log(&app.db, disturbed, "flexion_palm_down").await;
    let clean = upload_with(
        app,
        &mut a1,
        "QM-2",
        serde_json::to_value(clean_quality(1.4)).unwrap(),
    )
    .await;

    for path in [
        format!("/evaluations/{disturbed}"),
        format!("/evaluations/{disturbed}/report"),
    ] {
        let page = a1.get(&path).await;
        assert_eq!(page.status, 200, "{path}");
        let q = marks_section(&page.body);
        for shown in [
            "<th scope=\"row\">Angle uncertainty (estimated, 1 SD)</th><td>± 6°</td><td></td>",
            "<th scope=\"row\">Mounting calibration</th><td>not done</td><td></td>",
            "<th scope=\"row\">Glove check (six still poses)</th><td>not done</td><td></td>",
            "<tr class=\"doubt\"><th scope=\"row\">Magnetic field rejected</th><td>34 % of the time</td>",
            "</span> pronation and supination may have drifted</strong>",
            "<td>240 (6.0 %)</td>",
            "</span> a short peak may have been missed</strong>",
            "<td>10 % of the poses</td><td></td>",
            "<tr class=\"doubt\"><th scope=\"row\">Hand–forearm heading unconfirmed</th><td>30 % of the poses</td>",
            "</span> flexion and deviation may be far off</strong>",
            "<tr class=\"doubt\"><th scope=\"row\">Accelerometer offset (glove switched on tilted)</th><td>40 % of the poses</td>",
            "</span> all angles may be off by a few degrees</strong>",
            "4 of 9 marks flagged: check before relying on the angles.",
        ] {
            assert!(q.contains(shown), "{path}: {shown:?} in {q}");
        }
        assert_eq!(q.matches("<tr class=\"doubt\">").count(), 4, "{path}: {q}");
        // Beside the angles: the marks follow the maxima.
        let (maxima, marks) = (
            page.body.find("61.5").unwrap(),
            page.body.find("id=\"quality-marks\"").unwrap(),
        );
        assert!(maxima < marks, "{path}");
        // The angle chart from the stored raw log, on the page and the report alike.
        assert_eq!(
            page.body.matches("class=\"angle-chart\"").count(),
            1,
            "{path}"
        );
    }

    // A clean, calibrated recording: no doubt marks.
    let page = a1.get(&format!("/evaluations/{clean}")).await;
    let q = marks_section(&page.body);
    assert!(q.contains("(estimated, 1 SD)</th><td>± 1°</td>"), "{q}");
    assert!(q.contains("<th scope=\"row\">Mounting calibration</th><td>done</td>"));
    assert!(q.contains("<th scope=\"row\">Glove check (six still poses)</th><td>done</td>"));
    assert!(q.contains("<td>2.0 % of the time</td>"), "{q}");
    assert!(
        q.contains(
            "<th scope=\"row\">Hand–forearm heading unconfirmed</th><td>0 % of the poses</td>"
        ),
        "{q}"
    );
    assert!(!q.contains("doubt"), "{q}");

    // A client older than the unconfirmed and accelerometer shares and the glove check: those
    // marks say so, unflagged; the others show.
    let mut older = serde_json::to_value(clean_quality(1.4)).unwrap();
    for newer in [
        "relative_heading_unconfirmed_share",
        "accelerometer_offset_share",
        "glove_checked",
    ] {
        older.as_object_mut().unwrap().remove(newer);
    }
    let older = upload_with(app, &mut a1, "QM-3", older).await;
    let page = a1.get(&format!("/evaluations/{older}")).await;
    let q = marks_section(&page.body);
    assert!(
        q.contains("<th scope=\"row\">Hand–forearm heading unconfirmed</th><td>not recorded (older client)</td><td></td>"),
        "{q}"
    );
    assert!(
        q.contains("<th scope=\"row\">Accelerometer offset (glove switched on tilted)</th><td>not recorded (older client)</td><td></td>"),
        "{q}"
    );
    assert!(
        q.contains("<th scope=\"row\">Glove check (six still poses)</th><td>not recorded (older client)</td><td></td>"),
        "{q}"
    );
    assert!(q.contains("(estimated, 1 SD)</th><td>± 1°</td>"), "{q}");
    assert!(!q.contains("doubt"), "{q}");

    // Evaluations stored without marks (the fixture's, as the demo and imports store them).
    for path in [
        format!("/evaluations/{}", f.eval_a1[0]),
        format!("/evaluations/{}/report", f.eval_a1[0]),
    ] {
        let page = a1.get(&path).await;
        let q = marks_section(&page.body);
        assert!(q.contains("Quality marks: not recorded."), "{path}: {q}");
        assert!(!q.contains("<table"), "{path}");
    }
    // The report has no chart without a replayable raw log.
    let report = a1
        .get(&format!("/evaluations/{}/report", f.eval_a1[0]))
        .await;
    assert!(!report.body.contains("class=\"angle-chart\""));
}
on_both_engines!(
    the_detail_page_and_the_report_show_the_marks_both,
    the_detail_page_and_the_report_show_the_marks
);

/// The part of the patient page about one movement.
fn section<'a>(body: &'a str, field: &str) -> &'a str {
    body.split(&format!("id=\"trend-{field}\""))
        .nth(1)
        .and_then(|s| s.split("</section>").next())
        .unwrap_or_else(|| panic!("no section for {field}"))
}

async fn the_patient_page_judges_changes_by_the_evaluations_uncertainty(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let t0 = 1_760_000_000_000;
    // Left flexion, with each evaluation's uncertainty:
    //   50 (±1°) → 55 (±1°): +5 over MDC 1.96·√2·1 = 2.8°: a change (the cited 12° would not);
    //   55 (±1°) → 63 (±5°): +8 under MDC 1.96·√26 = 10.0°: within error;
    //   63 (±5°) → 73 (no marks): +10 under the cited 12°: within error;
    //   73 (no marks) → 86 (±1°): +13 over the cited 12°: a change.
    let plan = [
        (50.0, Some(1.0)),
        (55.0, Some(1.0)),
        (63.0, Some(5.0)),
        (73.0, None),
        (86.0, Some(1.0)),
    ];
    for (i, (flexion, u)) in plan.into_iter().enumerate() {
        let id = add_evaluation(
            &app.db,
            f.a1,
            "MDC-1",
            t0 + i as i64 * 10 * DAY,
            "left",
            flexion,
            false,
        )
        .await;
        if let Some(u) = u {
            set_quality(&app.db, id, &clean_quality(u)).await;
        }
    }
    let mut a1 = app.client();
    a1.sign_in("a1", PW).await;
    let page = a1
        .get(&format!("/patient?institution={}&id=MDC-1", f.inst_a))
        .await;
    assert_eq!(page.status, 200);
    let flexion = section(&page.body, "max_flexion");
    assert_eq!(
        flexion.matches("class=\"change increased\"").count(),
        2,
        "{flexion}"
    );
    assert_eq!(flexion.matches("class=\"change within\"").count(), 2);
    for text in [
        "increased by 5.0° (beyond ±2.8°, from the uncertainty of both evaluations)",
        "within measurement error (±10.0°, from the uncertainty of both evaluations)",
        "within measurement error (±12°)",
        "increased by 13.0° (beyond ±12°)",
    ] {
        assert!(flexion.contains(text), "{text:?} in {flexion}");
    }
    // The page says how the MDC is chosen, and cites it.
    assert!(page.body.contains("MDC95 = 1.96 · √(u₁² + u₂²), Weir 2005"));
    assert!(
        page.body
            .contains("Weir JP. Quantifying test-retest reliability")
    );
    // The printed history judges the same way.
    let report = a1
        .get(&format!(
            "/patient/report?institution={}&id=MDC-1",
            f.inst_a
        ))
        .await;
    assert!(
        report
            .body
            .contains("increased by 5.0° (beyond ±2.8°, from the uncertainty of both evaluations)")
    );
}
on_both_engines!(
    the_patient_page_judges_changes_by_the_evaluations_uncertainty_both,
    the_patient_page_judges_changes_by_the_evaluations_uncertainty
);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pages_with_quality_marks_are_accessible() {
    let Some(browser) = Browser::start().await else {
        return;
    };
    let c = browser.client.clone();
    let app = TestApp::spawn(Engine::Sqlite).await.unwrap();
    let f = Fixture::seed(&app.db).await;
    let id = f.eval_a1[1];
    set_quality(
        &app.db,
        id,
        &bioglove_wire::Quality {
            field_rejected_share: 0.4,
            mounting_calibrated: false,
            angle_uncertainty_deg: 11.0,
            ..clean_quality(1.0)
        },
    )
    .await;
    attach_sim_raw_log(&app.db, id, "flexion_palm_down").await;
    sign_in_at(&c, &app.base, "a1").await;
    for (path, name) in [
        (
            format!("/evaluations/{id}"),
            "evaluation detail with quality marks",
        ),
        (
            format!("/evaluations/{id}/report"),
            "evaluation report with quality marks",
        ),
        (
            format!("/evaluations/{}", f.eval_a1[2]),
            "evaluation detail without quality marks",
        ),
    ] {
        c.goto(&format!("{}{path}", app.base)).await.unwrap();
        c.find(Locator::Id("quality-marks")).await.unwrap();
        shot(&c, &format!("quality-{}", name.replace(' ', "-"))).await;
        assert_accessible(&c, name).await;
    }
    browser.close().await;
    app.finish().await;
}

/// The rows of a CSV file by the value of `key_column`, as maps of column name to cell.
fn csv_rows(
    bytes: &[u8],
    key_column: &str,
) -> std::collections::HashMap<String, std::collections::HashMap<String, String>> {
    let text = std::str::from_utf8(bytes)
        .unwrap()
        .trim_start_matches('\u{feff}');
    let mut rd = csv::Reader::from_reader(text.as_bytes());
    let header: Vec<String> = rd.headers().unwrap().iter().map(str::to_owned).collect();
    rd.records()
        .map(|r| {
            let row: std::collections::HashMap<String, String> = header
                .iter()
                .cloned()
                .zip(r.unwrap().iter().map(str::to_owned))
                .collect();
            (row[key_column].clone(), row)
        })
        .collect()
}

async fn the_exports_carry_the_quality_columns(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let marked = f.eval_a1[1];
    set_quality(
        &app.db,
        marked,
        &bioglove_wire::Quality {
            field_rejected_share: 0.25,
            frames_dropped: 7,
            frames_dropped_share: 0.0035,
            mounting_calibrated: false,
            angle_uncertainty_deg: 5.099,
            relative_heading_unconfirmed_share: Some(0.125),
            accelerometer_offset_share: Some(0.0625),
            glove_checked: Some(false),
            ..clean_quality(1.0)
        },
    )
    .await;
    let expect = [
        ("quality_angle_uncertainty_deg", "5.10"),
        ("quality_mounting_calibrated", "no"),
        ("quality_field_rejected_share", "0.2500"),
        ("quality_relative_heading_held_share", "0.0000"),
        ("quality_relative_heading_unconfirmed_share", "0.1250"),
        ("quality_heading_held_share", "0.0000"),
        ("quality_frames_dropped", "7"),
        ("quality_frames_dropped_share", "0.0035"),
        ("quality_accelerometer_offset_share", "0.0625"),
        ("quality_glove_checked", "no"),
    ];
    let mut a1 = app.client();
    a1.sign_in("a1", PW).await;
    let r = a1.get("/evaluations/export.csv").await;
    assert_eq!(r.status, 200);
    let rows = csv_rows(&r.bytes, "evaluation_id");
    for (column, value) in expect {
        assert_eq!(rows[&marked.to_string()][column], value, "{column}");
        assert_eq!(
            rows[&f.eval_a1[0].to_string()][column],
            "",
            "{column} not recorded"
        );
    }

    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    let r = admin
        .get("/admin/evaluations/research-export.tar.gz?institution=hospital%20a")
        .await;
    assert_eq!(r.status, 200);
    let mut archive = tar::Archive::new(flate2::read::GzDecoder::new(&r.bytes[..]));
    let mut files = std::collections::HashMap::new();
    for entry in archive.entries().unwrap() {
        let mut e = entry.unwrap();
        let path = e.path().unwrap().to_string_lossy().into_owned();
        let mut data = Vec::new();
        std::io::Read::read_to_end(&mut e, &mut data).unwrap();
        files.insert(path, data);
    }
    let rows = csv_rows(&files["evaluations.csv"], "evaluation_id");
    for (column, value) in expect {
        assert_eq!(rows[&marked.to_string()][column], value, "{column}");
        assert_eq!(rows[&f.eval_a1[0].to_string()][column], "", "{column}");
    }
    let dictionary = String::from_utf8(files["README.txt"].clone()).unwrap();
    for (column, _) in expect {
        assert!(dictionary.contains(column), "{column} in the dictionary");
    }
}
on_both_engines!(
    the_exports_carry_the_quality_columns_both,
    the_exports_carry_the_quality_columns
);

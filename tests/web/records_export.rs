//! The CSV export of the evaluation tables: exactly the rows the filter shows (all pages), as the
//! pages' visibility has it, readable by a CSV parser whatever the cells hold, with formula-like
//! cells neutralised.

use crate::common::*;
use bioglove::db::evaluations;

/// Cell texts a spreadsheet would run, or that break naive CSV writers.
const HOSTILE: &[&str] = &[
    "=HYPERLINK(\"http://evil.example/\",\"click\")",
    "+SUM(1,2)",
    "-2+3",
    "@cmd",
    "\tTAB",
    "\rCR",
    "quoted \"x\", with comma",
    "two\r\nlines",
    "São João ü 患者",
];

/// Parses a CSV body: (header, rows). The parser is strict about the record lengths.
fn parse(resp: &Resp) -> (Vec<String>, Vec<Vec<String>>) {
    assert_eq!(resp.status, 200, "{}", head(&resp.body, 300));
    assert!(
        resp.header("content-type")
            .is_some_and(|c| c.starts_with("text/csv; charset=utf-8")),
        "{:?}",
        resp.header("content-type")
    );
    assert!(
        resp.header("content-disposition")
            .is_some_and(|d| d.starts_with("attachment;") && d.contains(".csv")),
    );
    // A UTF-8 byte order mark for spreadsheets, then RFC 4180 with CRLF line ends.
    let body = resp.bytes.strip_prefix("\u{feff}".as_bytes()).expect("BOM");
    assert!(body.ends_with(b"\r\n"));
    let mut r = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(body);
    let header = r
        .headers()
        .unwrap()
        .iter()
        .map(str::to_owned)
        .collect::<Vec<_>>();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(str::to_owned).collect())
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

/// What a neutralised cell reads back as: OWASP's leading apostrophe before formula-like text.
fn neutralised(s: &str) -> String {
    if s.starts_with(['=', '+', '-', '@', '\t', '\r']) {
        format!("'{s}")
    } else {
        s.to_owned()
    }
}

/// The number of matching evaluations the page reports.
fn page_total(body: &str) -> usize {
    if body.contains("No evaluations match.") {
        return 0;
    }
    let summary = body
        .split("class=\"summary\" aria-live=\"polite\">")
        .nth(1)
        .unwrap();
    summary.split(' ').next().unwrap().parse().unwrap()
}

async fn export_matches_the_table(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    let t0 = 1_766_000_000_000;
    let mut hostile_ids = vec![];
    for (i, text) in HOSTILE.iter().enumerate() {
        let id = add_evaluation(
            &app.db,
            f.a1,
            text,
            t0 + i as i64 * 1000,
            "right",
            -5.25,
            false,
        )
        .await;
        sqlx::query("UPDATE evaluations SET notes = $1 WHERE id = $2")
            .bind(format!("{text} note"))
            .bind(id)
            .execute(app.db.pool())
            .await
            .unwrap();
        hostile_ids.push(id);
    }
    // One discarded evaluation: users never see it, administrators do.
    assert!(
        evaluations::set_discarded(&app.db, f.eval_a1[1], true)
            .await
            .unwrap()
    );

    let mut a1 = app.client();
    a1.sign_in("a1", PW).await;
    // The page links to the export of its own filter.
    let page = a1.get("/evaluations?patient=PAT&limb=left").await;
    assert!(
        page.body
            .contains("href=\"/evaluations/export.csv?patient=PAT&#38;limb=left\""),
        "{}",
        head(&page.body, 3000)
    );

    let resp = a1.get("/evaluations/export.csv").await;
    let (header, rows) = parse(&resp);
    let (exports,): (i64,) = sqlx::query_as(
        "SELECT COUNT(*) FROM audit_log WHERE action = 'evaluations_exported' AND actor = 'a1'",
    )
    .fetch_one(app.db.pool())
    .await
    .unwrap();
    assert_eq!(exports, 1, "the export is audited");
    assert!(header.contains(&"max_flexion_deg".to_owned()));
    assert!(header.contains(&"max_rigidity_improvement_percent".to_owned()));
    assert!(rows.iter().all(|r| r.len() == header.len()));
    let table = a1.get("/evaluations").await;
    assert_eq!(rows.len(), page_total(&table.body));
    // 3 + 3 of institution A, one discarded, plus the hostile ones; 4 more than a page of 25 would
    // not matter here, the test below pages through batches.
    assert_eq!(rows.len(), 5 + HOSTILE.len());
    let patient = col(&header, "patient_id");
    let notes = col(&header, "notes");
    let flexion = col(&header, "max_flexion_deg");
    let id_col = col(&header, "evaluation_id");
    // Newest first, like the table: the hostile rows are the newest, the last one leads.
    for (i, text) in HOSTILE.iter().rev().enumerate() {
        assert_eq!(rows[i][patient], neutralised(text), "row {i}");
        assert_eq!(rows[i][notes], neutralised(&format!("{text} note")));
        // Numbers stay numbers, negative ones included.
        assert_eq!(rows[i][flexion], "-5.2");
    }
    let ids: Vec<i64> = rows.iter().map(|r| r[id_col].parse().unwrap()).collect();
    assert!(
        !ids.contains(&f.eval_a1[1]),
        "a discarded evaluation leaked"
    );
    assert!(
        ids.iter().all(|id| !f.eval_b1.contains(id)),
        "another institution leaked"
    );
    assert!(rows.iter().all(|r| r[col(&header, "status")] == "valid"));
    // A user's export ignores the administrators' filters, as the page does.
    let (_, same) = parse(
        &a1.get("/evaluations/export.csv?status=discarded&institution=B")
            .await,
    );
    assert_eq!(same.len(), rows.len());

    // The filter of the page, all of it.
    let (_, left) = parse(
        &a1.get("/evaluations/export.csv?patient=pat&limb=left")
            .await,
    );
    let left_ids: Vec<i64> = left.iter().map(|r| r[id_col].parse().unwrap()).collect();
    assert_eq!(left_ids, vec![f.eval_a1[2], f.eval_a1[0]]);

    // Administrators: every institution and the status filter.
    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    let (h, all) = parse(&admin.get("/admin/evaluations/export.csv").await);
    assert_eq!(all.len(), 9 + HOSTILE.len());
    let (_, discarded) = parse(
        &admin
            .get("/admin/evaluations/export.csv?status=discarded")
            .await,
    );
    assert_eq!(discarded.len(), 1);
    assert_eq!(discarded[0][col(&h, "status")], "discarded");
    assert_eq!(
        discarded[0][col(&h, "evaluation_id")],
        f.eval_a1[1].to_string()
    );
    let (_, b) = parse(
        &admin
            .get("/admin/evaluations/export.csv?institution=hospital%20b")
            .await,
    );
    assert_eq!(b.len(), 3);
    assert!(b.iter().all(|r| r[col(&h, "institution")] == "Hospital B"));
    // An administrator without an institution is sent to the administrators' export.
    admin
        .get("/evaluations/export.csv?patient=x")
        .await
        .assert_redirect("/admin/evaluations/export.csv?patient=x");

    // Others: a clinician may not use the administrators' export; anonymous visitors sign in.
    assert_eq!(a1.get("/admin/evaluations/export.csv").await.status, 403);
    let anon = app.client().get("/evaluations/export.csv").await;
    assert_ne!(anon.status, 200);
    assert!(!anon.body.contains("A1-PAT"));
    let mut b1 = app.client();
    b1.sign_in("b1", PW).await;
    let (_, theirs) = parse(&b1.get("/evaluations/export.csv").await);
    assert_eq!(theirs.len(), 3);
    assert!(theirs.iter().all(|r| r[patient].starts_with("B1-PAT")));
}

/// Runs the scenario with batches of 2 rows, so that the stream crosses many batch boundaries
/// (and one batch boundary falls between rows with the same time).
async fn in_small_batches(engine: Engine) {
    let Some(app) = TestApp::spawn_with(engine, |s| s.export_batch_rows = 2).await else {
        return;
    };
    export_matches_the_table(&app).await;
    // Rows with the same recorded time are ordered by id and none is lost or repeated.
    let f_user = bioglove::db::users::find_by_username(&app.db, "a2")
        .await
        .unwrap()
        .unwrap();
    for i in 0..5 {
        add_evaluation(
            &app.db,
            f_user.id,
            &format!("SAME-{i}"),
            1_767_000_000_000,
            "left",
            1.0,
            false,
        )
        .await;
    }
    let mut a2 = app.client();
    a2.sign_in("a2", PW).await;
    let (h, rows) = parse(&a2.get("/evaluations/export.csv?patient=same").await);
    let names: Vec<&str> = rows
        .iter()
        .map(|r| r[col(&h, "patient_id")].as_str())
        .collect();
    assert_eq!(names, ["SAME-4", "SAME-3", "SAME-2", "SAME-1", "SAME-0"]);
    app.finish().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn export_sqlite() {
    in_small_batches(Engine::Sqlite).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn export_postgres() {
    in_small_batches(Engine::Postgres).await;
}

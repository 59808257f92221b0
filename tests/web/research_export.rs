//! The administrators' research archive: the filter's evaluations pseudonymised, their raw logs,
//! a data dictionary; no patient ID, clinician or note anywhere in it.

use crate::common::*;
use crate::on_both_engines;
use std::collections::HashMap;
use std::io::Read as _;

/// The archive's files by path.
fn unpack(bytes: &[u8]) -> HashMap<String, Vec<u8>> {
    let mut out = HashMap::new();
    let mut a = tar::Archive::new(flate2::read::GzDecoder::new(bytes));
    for entry in a.entries().unwrap() {
        let mut e = entry.unwrap();
        let path = e.path().unwrap().to_string_lossy().into_owned();
        let mut data = Vec::new();
        e.read_to_end(&mut data).unwrap();
        out.insert(path, data);
    }
    out
}

async fn the_research_archive_is_pseudonymous(app: &TestApp) {
    let f = Fixture::seed(&app.db).await;
    // A second evaluation of one patient (same pseudonym), a project-format log naming the
    // patient, and a note that must stay out.
    let log = b"bioglove-rawlog 1\n@patient_id=A1-PAT-1\n0.045000 *0.0100;-0.0200;0.9800;1.50;0.00;-2.25;210.50;-35.00;410.25#\n";
    let again = bioglove::db::evaluations::insert(
        &app.db,
        &bioglove::db::evaluations::NewEvaluation {
            client_uuid: uuid::Uuid::new_v4().to_string(),
            user_id: f.a2,
            patient_id: "A1-PAT-1".into(),
            recorded_at: 1_765_100_000_000,
            limb: bioglove::domain::Limb::Right,
            methodology: bioglove::domain::Methodology::Passive,
            measures: [Some(1.0), None, None, None, None, None, Some(12.5)].into(),
            raw_log: Some(("A1-PAT-1 x".into(), log.to_vec())),
        },
    )
    .await
    .unwrap();
    sqlx::query("UPDATE evaluations SET notes = 'secret note Maria' WHERE id = $1")
        .bind(again)
        .execute(app.db.pool())
        .await
        .unwrap();

    let mut admin = app.client();
    admin.sign_in("admin", PW).await;
    let page = admin
        .get("/admin/evaluations?institution=hospital%20a")
        .await;
    assert!(
        page.body
            .contains("href=\"/admin/evaluations/research-export.tar.gz?institution=hospital+a\"")
    );
    let r = admin
        .get("/admin/evaluations/research-export.tar.gz?institution=hospital%20a")
        .await;
    assert_eq!(r.status, 200);
    assert_eq!(r.header("content-type"), Some("application/gzip"));
    let (detail,): (String,) = sqlx::query_as(
        "SELECT target || ' ' || detail FROM audit_log WHERE action = 'evaluations_exported'",
    )
    .fetch_one(app.db.pool())
    .await
    .unwrap();
    assert!(
        detail.starts_with("research archive of ") && detail.contains("institution=hospital"),
        "{detail}"
    );
    let files = unpack(&r.bytes);
    let dictionary = String::from_utf8(files["README.txt"].clone()).unwrap();
    assert!(dictionary.contains("research_id") && dictionary.contains("max_flexion_deg"));
    let csv_bytes = &files["evaluations.csv"];
    let mut rd = csv::Reader::from_reader(csv_bytes.as_slice());
    let h: Vec<String> = rd.headers().unwrap().iter().map(str::to_owned).collect();
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let rows: Vec<Vec<String>> = rd
        .records()
        .map(|r| r.unwrap().iter().map(str::to_owned).collect())
        .collect();
    // Institution A: 6 of the fixture and the one above.
    assert_eq!(rows.len(), 7);
    let by_id: HashMap<i64, &Vec<String>> = rows
        .iter()
        .map(|r| (r[col("evaluation_id")].parse().unwrap(), r))
        .collect();
    let rid = |id: i64| by_id[&id][col("research_id")].clone();
    assert_eq!(rid(again), rid(f.eval_a1[1]), "one patient, one pseudonym");
    assert_ne!(rid(again), rid(f.eval_a1[0]));
    assert!(rid(again).starts_with("R-"));
    assert_eq!(
        by_id[&again][col("max_rigidity_improvement_percent")],
        "12.5"
    );
    assert_eq!(
        by_id[&again][col("raw_log_file")],
        format!("raw/{again}.txt")
    );
    // The raw logs: the fixture's first evaluation and the one above, the patient line replaced.
    let raw = &files[&format!("raw/{again}.txt")];
    let text = String::from_utf8_lossy(raw);
    assert!(text.contains(&format!("@patient_id={}", rid(again))));
    assert_eq!(raw.len() - rid(again).len(), log.len() - "A1-PAT-1".len());
    assert_eq!(files[&format!("raw/{}.txt", f.eval_a1[0])], RAW_LOG);
    assert_eq!(files.len(), 4, "{:?}", files.keys().collect::<Vec<_>>());
    // Nothing identifying anywhere: patient IDs, clinicians, notes.
    for bytes in files.values() {
        let s = String::from_utf8_lossy(bytes);
        for secret in ["A1-PAT", "A2-PAT", "secret note", "Test a1", "Test a2"] {
            assert!(!s.contains(secret), "{secret:?} in the archive");
        }
        assert!(!s.contains("B1-PAT"), "another institution");
    }
    // Administrators only.
    let mut a1 = app.client();
    a1.sign_in("a1", PW).await;
    assert_eq!(
        a1.get("/admin/evaluations/research-export.tar.gz")
            .await
            .status,
        403
    );
}
on_both_engines!(
    the_research_archive_is_pseudonymous_both,
    the_research_archive_is_pseudonymous
);

//! The OpenAPI document matches the router: every route served is documented, every documented
//! operation is served, and nothing else is.

use crate::client::*;
use crate::common::*;
use std::collections::BTreeSet;

const METHODS: [&str; 5] = ["GET", "POST", "PUT", "DELETE", "PATCH"];

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_openapi_document_matches_the_router() {
    let app = TestApp::spawn(Engine::Sqlite).await.unwrap();
    let api = Api::new(&app.base);
    let r = api.get("/api/v1/openapi.json").await;
    assert_eq!(r.status, 200);
    assert_eq!(r.header("content-type"), Some("application/json"));
    let doc = r.json();
    assert!(
        doc["openapi"].as_str().unwrap().starts_with("3.1"),
        "{}",
        doc["openapi"]
    );
    for schema in [
        "EvaluationUpload",
        "Evaluation",
        "EvaluationList",
        "Problem",
        "Preferences",
        "SignInRequest",
        "SignInResponse",
        "RawLogInfo",
        "Quality",
    ] {
        assert!(
            doc["components"]["schemas"].get(schema).is_some(),
            "schema {schema}"
        );
    }
    assert!(doc["components"]["securitySchemes"].get("bearer").is_some());
    // The quality marks: documented field by field, and optional in the upload.
    let quality = &doc["components"]["schemas"]["Quality"];
    for field in [
        "field_rejected_share",
        "mounting_calibrated",
        "angle_uncertainty_deg",
    ] {
        assert!(
            quality["properties"].get(field).is_some(),
            "{field}: {quality}"
        );
    }
    // The unconfirmed and accelerometer shares are newer than the other marks: documented,
    // 0–1, and optional.
    let required = quality["required"].as_array().unwrap();
    assert!(required.contains(&serde_json::json!("angle_uncertainty_deg")));
    for newer in [
        "relative_heading_unconfirmed_share",
        "accelerometer_offset_share",
    ] {
        let share = &quality["properties"][newer];
        assert_eq!(
            (share["minimum"].as_f64(), share["maximum"].as_f64()),
            (Some(0.0), Some(1.0)),
            "{newer}: {quality}"
        );
        assert!(!required.contains(&serde_json::json!(newer)), "{quality}");
    }
    // So is the glove check, a flag.
    let flag = &quality["properties"]["glove_checked"]["type"];
    assert!(
        *flag == "boolean"
            || flag
                .as_array()
                .is_some_and(|a| a.contains(&serde_json::json!("boolean"))),
        "{quality}"
    );
    assert!(!required.contains(&serde_json::json!("glove_checked")));
    let upload = &doc["components"]["schemas"]["EvaluationUpload"];
    assert!(upload["properties"].get("quality").is_some(), "{upload}");
    assert!(
        !upload["required"]
            .as_array()
            .unwrap()
            .contains(&serde_json::json!("quality")),
        "{upload}"
    );

    let documented: BTreeSet<(String, String)> = doc["paths"]
        .as_object()
        .unwrap()
        .iter()
        .flat_map(|(path, ops)| {
            ops.as_object()
                .unwrap()
                .keys()
                .filter(|m| METHODS.iter().any(|x| x.eq_ignore_ascii_case(m)))
                .map(move |m| (m.to_ascii_uppercase(), path.clone()))
        })
        .collect();
    let served: BTreeSet<(String, String)> = bioglove::api::routes()
        .table()
        .iter()
        .map(|(m, p)| (m.to_string(), p.clone()))
        .collect();
    assert_eq!(
        documented, served,
        "the document and the router list the same operations"
    );

    // And the running server agrees: each documented operation is served (it answers anything
    // but the router's own 404 or 405), and any other method on its path is a 405 problem.
    let paths: BTreeSet<&String> = documented.iter().map(|(_, p)| p).collect();
    for path in paths {
        let concrete = path.replace("{uuid}", &uuid::Uuid::new_v4().to_string());
        for method in METHODS {
            let r = api
                .send(
                    method,
                    &concrete,
                    &[("content-type", "application/json")],
                    b"{}".to_vec(),
                )
                .await;
            let is_documented = documented.contains(&(method.to_owned(), path.clone()));
            let body = String::from_utf8_lossy(&r.bytes).into_owned();
            if is_documented {
                assert_ne!(r.status, 405, "{method} {path}: {body}");
                assert!(
                    !body.contains(bioglove::api::NO_SUCH_ENDPOINT),
                    "{method} {path}: {body}"
                );
            } else {
                assert_eq!(r.status, 405, "{method} {path} is not documented: {body}");
                assert_eq!(r.header("content-type"), Some("application/problem+json"));
                assert!(r.header("allow").is_some());
            }
        }
    }
    // Paths that are not documented are not served.
    for path in [
        "/api/v1/users",
        "/api/v1/evaluations/x/y",
        "/api/v1/sessions/other",
        "/api/v1",
        "/api/v1/",
    ] {
        let r = api.get(path).await;
        let p = r.problem(404, "not-found");
        assert_eq!(p["detail"], bioglove::api::NO_SUCH_ENDPOINT, "{path}");
    }
    app.finish().await;
}

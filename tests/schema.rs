//! The JSON contracts: the shipped schemas in `docs/schema` are the ones derived from the
//! documents' types, real documents validate against them and read back into the types,
//! and the validation can fail (a document with a key missing, renamed or of the wrong
//! type is refused).

use crate::common::{Schema, assert_valid, calibrate, d1, stderr};
use cablecal_core::compensate::document::compensation_schema;
use cablecal_core::report::{FORMAT_VERSION, Report, report_schema};
use std::path::Path;

/// The shipped schema of `kind` is `derived`, byte for byte; with `CABLECAL_BLESS=1` the
/// shipped file is rewritten instead (after a change of the types, reviewed in the diff).
fn assert_shipped(kind: Schema, derived: serde_json::Value) {
    let text = serde_json::to_string_pretty(&derived).unwrap() + "\n";
    let path = kind.path();
    if std::env::var_os("CABLECAL_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &text).unwrap();
    }
    let shipped = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        shipped == text,
        "{} is not the schema of the types: rerun with CABLECAL_BLESS=1 and review the diff \
         (bump format_version: minor for an added key, major for a changed one)",
        path.display()
    );
}

#[test]
fn the_shipped_schemas_are_derived_from_the_document_types() {
    assert_shipped(Schema::Report, report_schema());
    assert_shipped(Schema::Compensation, compensation_schema());
}

/// `calibrate D1 --json`, as bytes.
fn d1_document() -> Vec<u8> {
    let d1 = d1();
    let out = calibrate(&[d1.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    out.stdout
}

#[test]
fn a_report_reads_back_into_its_types_unchanged() {
    let bytes = d1_document();
    let typed: Report = serde_json::from_slice(&bytes).expect("the document reads as Report");
    assert_eq!(typed.format_version, FORMAT_VERSION);
    let again: serde_json::Value = serde_json::to_value(&typed).unwrap();
    let raw: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    assert_eq!(
        again, raw,
        "nothing is lost or added between the types and the text"
    );
}

#[test]
fn the_schema_refuses_a_document_that_breaks_the_contract() {
    let raw: serde_json::Value = serde_json::from_slice(&d1_document()).unwrap();
    let refused = |doc: &serde_json::Value| {
        let bytes = serde_json::to_vec(doc).unwrap();
        std::panic::catch_unwind(|| assert_valid(Schema::Report, &bytes, &["(edited)"])).is_err()
    };
    assert!(!refused(&raw), "the document as written is valid");
    let mut missing = raw.clone();
    missing.as_object_mut().unwrap().remove("format_version");
    assert!(refused(&missing), "a missing key");
    let mut renamed = raw.clone();
    let rmse = renamed["results"][0]["after"]["train"]
        .as_object_mut()
        .unwrap()
        .remove("rmse")
        .unwrap();
    renamed["results"][0]["after"]["train"]["rmse_mm"] = rmse;
    assert!(refused(&renamed), "a renamed key");
    let mut retyped = raw.clone();
    retyped["points"] = serde_json::json!("120");
    assert!(refused(&retyped), "a number written as text");
}

#[test]
fn compensate_json_is_the_csv_in_one_document() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let d1 = d1();
    let out = calibrate(&[d1.to_str().unwrap(), "--output", &path("cal.toml")]);
    assert!(out.status.success(), "{}", stderr(&out));
    std::fs::write(
        path("targets.csv"),
        "name,q1,q2,q3,q4,q5,q6\nhome,0,0,0,0,30,0\np 2,10,-20,15,5,40,-10\n",
    )
    .unwrap();
    let args = [
        "compensate",
        "--robot",
        &path("cal.toml"),
        &path("targets.csv"),
    ];
    let csv = calibrate(&[&args[..], &["--csv", &path("fixed.csv")]].concat());
    assert!(csv.status.success(), "{}", stderr(&csv));
    let json = calibrate(&[&args[..], &["--json"]].concat());
    assert!(json.status.success(), "{}", stderr(&json));
    let doc: cablecal_core::compensate::document::CompensationReport =
        serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(doc.setting.tool_source, "cable point");
    let fixed = std::fs::read_to_string(path("fixed.csv")).unwrap();
    let mut rows = csv::Reader::from_reader(fixed.as_bytes());
    let head = rows.headers().unwrap().clone();
    let col = |name: &str| head.iter().position(|h| h == name).unwrap();
    let rows: Vec<csv::StringRecord> = rows.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), doc.targets.len());
    for (row, t) in rows.iter().zip(&doc.targets) {
        assert_eq!(row[col("target")], t.name);
        assert_eq!(row[col("rapid_name")], t.rapid_name);
        let q1: f64 = row[col("q1_deg")].parse().unwrap();
        assert!(
            (q1 - t.corrected_deg[0]).abs() < 1e-8,
            "{q1} against {:?}",
            t.corrected_deg
        );
        let c: f64 = row[col("correction_mm")].parse().unwrap();
        assert!((c - t.correction_mm).abs() < 1e-5);
        assert_eq!(row[col("met")], t.met.to_string());
    }
    assert_eq!(doc.targets[1].rapid_name, "p_2");
    assert!(Path::new(&path("fixed.csv")).exists());
}

//! The plots of `calibrate --report DIR`, rendered to PNG by an independent SVG renderer
//! (resvg), for a cable calibration with held-out blocks, a synthetic cell whose "after"
//! is a thousand times smaller than its "before", and a pose tracker. Each plot must
//! parse, render to a picture that is not blank, and carry RMSE and MAX in the legends
//! that compare before and after. The PNGs are kept in `target/plot-check/` to be looked
//! at.

use crate::common::{calibrate, d1, stderr};
use std::path::{Path, PathBuf};

/// Renders the SVG `text` to a pixmap with the system's fonts (text is left out where
/// the machine has none; lines and marks are drawn either way).
fn render(text: &str) -> resvg::tiny_skia::Pixmap {
    let mut options = resvg::usvg::Options::default();
    let fonts = options.fontdb_mut();
    fonts.load_system_fonts();
    // "sans-serif" means Arial to the renderer; take a sans face the machine has.
    let family = fonts
        .faces()
        .flat_map(|f| f.families.iter().map(|(name, _)| name.clone()))
        .find(|name| name.contains("Sans") && !name.contains("Mono"));
    if let Some(family) = family {
        fonts.set_sans_serif_family(family);
    }
    let tree = resvg::usvg::Tree::from_str(text, &options).expect("the SVG parses");
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height()).unwrap();
    resvg::render(&tree, Default::default(), &mut pixmap.as_mut());
    pixmap
}

/// The share of pixels that are not white.
fn inked(p: &resvg::tiny_skia::Pixmap) -> f64 {
    let ink = p
        .pixels()
        .iter()
        .filter(|c| c.alpha() > 0 && (c.red() < 240 || c.green() < 240 || c.blue() < 240))
        .count();
    ink as f64 / p.pixels().len() as f64
}

/// Runs `calibrate args --report DIR` and checks every plot; returns the kept PNGs' folder.
fn check_report(case: &str, args: &[&str], expected: &[&str]) -> PathBuf {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let report_s = report.to_str().unwrap();
    let out = calibrate(&[args, &["--report", report_s, "-q"]].concat());
    assert!(out.status.success(), "{case}: {}", stderr(&out));
    let mut written: Vec<String> = std::fs::read_dir(&report)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    written.sort();
    let mut want: Vec<String> = expected.iter().map(|s| s.to_string()).collect();
    want.push("scene.mcap".into());
    want.sort();
    assert_eq!(written, want, "{case}");
    let keep = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("target/plot-check")
        .join(case);
    std::fs::create_dir_all(&keep).unwrap();
    for name in expected {
        let text = std::fs::read_to_string(report.join(name)).unwrap();
        let png = render(&text);
        let share = inked(&png);
        assert!(
            share > 0.01,
            "{case}/{name}: only {share:.4} of the picture is drawn"
        );
        png.save_png(keep.join(name.replace(".svg", ".png")))
            .unwrap();
        if ["residuals.svg", "histogram.svg", "joints.svg"].contains(name) {
            for word in ["before: RMSE", "MAX"] {
                assert!(
                    text.contains(word),
                    "{case}/{name}: no {word:?} in its legend"
                );
            }
        }
    }
    keep
}

const CABLE: &[&str] = &[
    "residuals.svg",
    "histogram.svg",
    "joints.svg",
    "groups.svg",
    "parameters.svg",
    "convergence.svg",
];

#[test]
fn a_cable_report_with_held_out_blocks_renders() {
    let d1 = d1();
    let args = [
        d1.to_str().unwrap(),
        "--split",
        "blocks",
        "--method",
        "lm,ekf-qibas",
    ];
    check_report("d1-blocks", &args, CABLE);
}

#[test]
fn a_synthetic_cell_report_renders_an_after_far_below_before() {
    let args = ["--synthetic", "300", "--noise-mm", "0.001", "--seed", "3"];
    check_report("synthetic", &args, CABLE);
}

#[test]
fn a_pose_tracker_report_renders_with_its_positions() {
    let owned = crate::common::ur10_series_b();
    let args: Vec<&str> = owned.iter().map(String::as_str).collect();
    let mut expected = CABLE.to_vec();
    expected.push("positions.svg");
    check_report("ur10-pose", &args, &expected);
}

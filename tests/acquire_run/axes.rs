//! A robot of more than six axes: the seventh travels as the first external axis (the
//! `jointtarget`'s `eax_a`, EGM's external joints), and every point carries all of the
//! robot file's joints, which `calibrate` reads back.

use super::{acquire_sim, log};
use crate::common::{calibrate, stderr};
use cablecal_daemon::acquire::config::SIM;
use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4};

/// A seventh, rotary axis after the IRB 120's sixth (`d_mm` its offset along the flange).
fn seventh(d_mm: f64, theta_deg: f64) -> String {
    format!(
        "\n[[joint]]\nalpha_deg = 0.0\na_mm = 0.0\nd_mm = {d_mm}\ntheta_deg = {theta_deg}\n\
         min_deg = -170.0\nmax_deg = 170.0\n"
    )
}

#[test]
fn a_seven_axis_arm_is_stepped_and_measured_with_every_joint() {
    let dir = tempfile::tempdir().unwrap();
    let robot = dir.path().join("seven.toml");
    let truth = dir.path().join("seven-true.toml");
    std::fs::write(&robot, format!("{IRB120_NOMINAL}{}", seventh(40.0, 0.0))).unwrap();
    std::fs::write(&truth, format!("{IRB120_TABLE4}{}", seventh(40.4, 0.05))).unwrap();
    let config = SIM
        .replace(
            "[acquire]\n",
            &format!(
                "[acquire]\nrobot_file = {:?}\n",
                robot.display().to_string()
            ),
        )
        .replace(
            "true_robot = \"table4\"",
            &format!("true_robot = {:?}", truth.display().to_string()),
        );
    let cfg = dir.path().join("cell.toml");
    std::fs::write(&cfg, config).unwrap();
    let file = dir.path().join("seven.mcap");
    acquire_sim(&cfg, 80, &file);
    let contents = log(&file, false);
    let points = &contents.points;
    assert_eq!(points.len(), 80);
    // Every point has seven joints, and the seventh moved from pose to pose.
    assert!(points.iter().all(|p| p.measured.joints_deg.len() == 7));
    let sevenths: Vec<f64> = points.iter().map(|p| p.measured.joints_deg[6]).collect();
    let spread = sevenths.iter().cloned().fold(f64::MIN, f64::max)
        - sevenths.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread > 30.0, "{sevenths:?}");
    // The calibration reads them with the seven-joint robot and fits the cell.
    let out = calibrate(&[
        file.to_str().unwrap(),
        "--robot",
        robot.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: cablecal_core::report::Report = serde_json::from_slice(&out.stdout).unwrap();
    let truth = doc.results[0]
        .truth
        .as_ref()
        .expect("a simulated log has its truth");
    assert!(
        truth.position_rmse_mm < 0.05 * truth.nominal_position_rmse_mm,
        "{truth:?}"
    );
    // Re-derived from the raw joint stream, the points have all seven joints too.
    let raw = log(&file, true);
    assert_eq!(raw.points.len(), points.len());
    assert!(raw.points.iter().all(|p| p.measured.joints_deg.len() == 7));
}

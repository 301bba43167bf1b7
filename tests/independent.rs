//! The robot drivers against independent implementations: abb_robot_client (PyPI, a widely
//! used PC-side EGM/RWS client) reads joints from the simulated controller over EGM and RWS
//! 1.0, and a robot-side sender built on that library's protobuf messages feeds the
//! project's EGM receiver; yourdfpy (PyPI) reads the exported URDFs and must agree with the
//! project's forward kinematics. Python and the packages are installed by the README's test
//! command (`tests/independent/requirements.txt`).

use crate::common::{free_udp_port, start_sim_robot, stderr};
use cablecal_model::kinematics::{flange_pose, links_of};
use cablecal_model::rng::Rng;
use cablecal_model::robot::{IRB120_NOMINAL, RobotFile};
use nalgebra::Vector3;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

fn script() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/independent/abb_robot_client_check.py")
}

#[test]
fn abb_robot_client_reads_the_simulator_over_egm_and_rws() {
    let egm = free_udp_port();
    let (_sim, rws) = start_sim_robot(egm);
    let out = Command::new(crate::common::python())
        .arg(script())
        .args(["client", &egm.to_string(), &rws])
        .output()
        .expect("python3 runs");
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("ok egm 50"));
}

#[test]
fn the_egm_receiver_reads_an_independent_robot_side_sender() {
    let port = free_udp_port();
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("acquire.toml");
    std::fs::write(
        &cfg,
        format!("[robot]\negm_bind = \"127.0.0.1:{port}\"\ncontroller = \"127.0.0.1\"\n"),
    )
    .unwrap();
    let reader = Command::new(crate::common::bin("acquire"))
        .args([
            "robot",
            "--config",
            cfg.to_str().unwrap(),
            "--count",
            "40",
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("acquire robot starts");
    // Wait until acquire has bound the port (binding it here then fails).
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    while std::net::UdpSocket::bind(("127.0.0.1", port)).is_ok() {
        assert!(
            std::time::Instant::now() < deadline,
            "acquire robot never listened"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let sender = Command::new(crate::common::python())
        .arg(script())
        .args(["robot", &port.to_string(), "40"])
        .output()
        .expect("python3 runs");
    assert!(sender.status.success(), "{}", stderr(&sender));
    let out = reader.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 40);
    for (k, l) in lines.iter().enumerate() {
        let seq = (k + 1) as u64;
        assert_eq!(l["seq"], seq);
        let q = l["joints_deg"].as_array().unwrap();
        assert_eq!(q[0].as_f64().unwrap(), 0.5 * seq as f64);
        assert_eq!(q[5].as_f64().unwrap(), 90.0);
        assert_eq!(
            l["robot_time_s"].as_f64().unwrap(),
            1_700_000_000.0 + seq as f64 + 0.25
        );
    }
}

/// The flange, cable point and anchor positions (metres) the project computes for `robot`.
fn project_positions(robot: &RobotFile, q: &[f64]) -> Vec<(&'static str, Vector3<f64>)> {
    let pose = flange_pose(&links_of(robot), q);
    let tool = Vector3::from(robot.cable.tool_mm);
    let mut out = vec![
        ("flange", pose.origin / 1000.0),
        ("cable_point", pose.transform(&tool) / 1000.0),
    ];
    if let Some(a) = robot.cable.anchor_mm {
        out.push(("cable_anchor", Vector3::from(a) / 1000.0));
    }
    let flange = out[0].1;
    out.push(("tool0", flange));
    out
}

/// yourdfpy's reading of `urdf` at `vectors` (see urdf_check.py).
fn urdf_reading(urdf: &Path, vectors: &[Vec<f64>], dir: &Path) -> serde_json::Value {
    let joints = dir.join("joints.json");
    std::fs::write(&joints, serde_json::to_string(vectors).unwrap()).unwrap();
    let out = Command::new(crate::common::python())
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/independent/urdf_check.py"))
        .args([urdf, &joints])
        .output()
        .expect("python3 runs");
    assert!(out.status.success(), "{}: {}", urdf.display(), stderr(&out));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Largest distance (m) between the project's frames and yourdfpy's reading of `urdf`
/// over `vectors`.
fn urdf_disagreement(robot: &RobotFile, urdf: &Path, vectors: &[Vec<f64>], dir: &Path) -> f64 {
    let doc = urdf_reading(urdf, vectors, dir);
    assert_eq!(
        doc["joints"][0].as_str(),
        robot.joint_names().first().map(String::as_str)
    );
    let mut worst: f64 = 0.0;
    for (q, theirs) in vectors.iter().zip(doc["positions"].as_array().unwrap()) {
        for (frame, ours) in project_positions(robot, q) {
            let p = &theirs[frame];
            let v = Vector3::new(
                p[0].as_f64().unwrap(),
                p[1].as_f64().unwrap(),
                p[2].as_f64().unwrap(),
            );
            worst = worst.max((v - ours).norm());
        }
    }
    worst
}

#[test]
fn yourdfpy_reads_the_nominal_and_calibrated_urdf_with_the_projects_kinematics() {
    let dir = tempfile::tempdir().unwrap();
    let (cal_toml, cal_urdf, nom_urdf) = (
        dir.path().join("cal.toml"),
        dir.path().join("cal.urdf"),
        dir.path().join("nominal.urdf"),
    );
    let out = crate::common::calibrate(&[
        "--synthetic",
        "300",
        "--json",
        "--output",
        cal_toml.to_str().unwrap(),
        "--output-urdf",
        cal_urdf.to_str().unwrap(),
        "--nominal-urdf",
        nom_urdf.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let calibrated = RobotFile::load(&cal_toml).unwrap();
    let nominal = RobotFile::parse(IRB120_NOMINAL, "nominal").unwrap();
    assert!(
        calibrated.cable.anchor_mm.is_some(),
        "the calibrated file has its anchor"
    );
    let mut rng = Rng::new(11);
    let vectors: Vec<Vec<f64>> = (0..50)
        .map(|_| {
            nominal
                .joints
                .iter()
                .map(|j| rng.range(j.min_deg, j.max_deg).to_radians())
                .collect()
        })
        .collect();
    // Another arm from its robot file alone: the UR10, joint names from the file.
    let ur10 =
        RobotFile::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/robots/ur10.toml"))
            .unwrap();
    let ur10_urdf = dir.path().join("ur10.urdf");
    std::fs::write(&ur10_urdf, cablecal_export::urdf::urdf(&ur10, "ur10")).unwrap();
    for (robot, urdf) in [
        (&nominal, &nom_urdf),
        (&calibrated, &cal_urdf),
        (&ur10, &ur10_urdf),
    ] {
        let worst = urdf_disagreement(robot, urdf, &vectors, dir.path());
        eprintln!("{}: largest disagreement {worst:e} m", urdf.display());
        assert!(worst < 1e-9, "{}: {worst} m apart", urdf.display());
    }
}

#[test]
fn the_forward_kinematics_of_the_irb120_and_ur10_agree_with_an_independent_implementation() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for file in [
        "config/robots/irb120.toml",
        "config/robots/irb120_table4.toml",
        "config/robots/ur10.toml",
    ] {
        let path = root.join(file);
        let robot = RobotFile::load(&path).unwrap();
        let links = links_of(&robot);
        let mut rng = Rng::new(17);
        let cases: Vec<serde_json::Value> = (0..200)
            .map(|_| {
                let q: Vec<f64> = robot.joints.iter().map(|j| rng.range(j.min_deg, j.max_deg).to_radians()).collect();
                let pose = flange_pose(&links, &q);
                let r = pose.rotation;
                let rows: Vec<Vec<f64>> = (0..3).map(|i| (0..3).map(|j| r[(i, j)]).collect()).collect();
                serde_json::json!({"q": q, "position": [pose.origin.x, pose.origin.y, pose.origin.z], "rotation": rows})
            })
            .collect();
        let cases_path = dir.path().join("cases.json");
        std::fs::write(&cases_path, serde_json::to_string(&cases).unwrap()).unwrap();
        let out = Command::new(crate::common::python())
            .arg(root.join("tests/independent/dh_check.py"))
            .args([&path, &cases_path])
            .output()
            .expect("python3 runs");
        assert!(out.status.success(), "{}", stderr(&out));
        let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let (p, r) = (
            doc["position_m"].as_f64().unwrap(),
            doc["rotation"].as_f64().unwrap(),
        );
        eprintln!(
            "{file}: {} cases, position {p:e} m, rotation {r:e}",
            doc["cases"]
        );
        assert!(p < 1e-9 && r < 1e-12, "{file}: {p} m, {r}");
    }
    // A published pose: the UR10 at all joints zero has its flange at x = a2 + a3,
    // y = -(d4 + d6), z = d1 - d5 (the arm stretched out along -x).
    let ur10 = RobotFile::load(&root.join("config/robots/ur10.toml")).unwrap();
    let zero = flange_pose(&links_of(&ur10), &[0.0; 6]).origin;
    let expect = Vector3::new(-612.0 - 572.3, -(163.941 + 92.2), 127.3 - 115.7);
    assert!((zero - expect).norm() < 1e-9, "{zero}");
    assert_eq!(ur10.joint_names()[0], "shoulder_pan_joint");
}

/// Robot names with every ASCII character (and the sequences XML forbids in comments) give
/// URDFs that yourdfpy loads, with the project's kinematics, a drawing of every link, the
/// robot file's limits, and ROS-Industrial's `base` and `tool0`.
#[test]
fn urdfs_of_any_robot_name_load_in_yourdfpy_with_visuals_limits_base_and_tool0() {
    let dir = tempfile::tempdir().unwrap();
    let every: String = (0u8..128).map(char::from).collect();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let ur10 = RobotFile::load(&root.join("config/robots/ur10.toml")).unwrap();
    let vectors = vec![vec![0.0; 6], vec![0.3, -0.7, 0.9, 1.2, -0.4, 2.0]];
    for (k, name) in [
        every.as_str(),
        "IRB --- 120",
        "<!-- a -->",
        "]]>",
        "a-",
        "--",
    ]
    .iter()
    .enumerate()
    {
        let mut robot = ur10.clone();
        robot.name = name.to_string();
        let path = dir.path().join(format!("r{k}.urdf"));
        std::fs::write(&path, cablecal_export::urdf::urdf(&robot, name)).unwrap();
        let worst = urdf_disagreement(&robot, &path, &vectors, dir.path());
        assert!(worst < 1e-9, "{name:?}: {worst} m apart");
        let doc = urdf_reading(&path, &vectors, dir.path());
        let links: Vec<&str> = doc["links"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        assert!(
            links.contains(&"base") && links.contains(&"tool0"),
            "{links:?}"
        );
        let drawn = doc["visual_links"].as_array().unwrap().len();
        assert_eq!(drawn, 7, "base_link and six links drawn: {doc}");
        let shoulder = &doc["limits"]["shoulder_pan_joint"];
        assert_eq!(shoulder[2].as_f64(), Some(330.0));
        assert!((shoulder[3].as_f64().unwrap() - 120f64.to_radians()).abs() < 1e-12);
    }
}

/// `fixtures/urdf/irb120-support-like.urdf`: an IRB 120 as a support package draws it
/// (link frames turned from the DH frames, meshes, a world link, an adapter link), made by
/// the generator of `crates/export/src/urdf_template.rs`'s tests.
#[test]
fn a_support_package_urdf_takes_the_calibration_and_yourdfpy_reads_it() {
    let dir = tempfile::tempdir().unwrap();
    let template = crate::common::fixture("urdf/irb120-support-like.urdf");
    let (cal_toml, out_urdf) = (dir.path().join("cal.toml"), dir.path().join("cal.urdf"));
    let out = crate::common::calibrate(&[
        "--synthetic",
        "300",
        "-q",
        "--output",
        cal_toml.to_str().unwrap(),
        "--output-urdf",
        out_urdf.to_str().unwrap(),
        "--urdf-template",
        template.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let calibrated = RobotFile::load(&cal_toml).unwrap();
    let links = links_of(&calibrated);
    let mut rng = Rng::new(23);
    let vectors: Vec<Vec<f64>> = (0..50)
        .map(|_| {
            let limits = calibrated.joints.iter();
            limits
                .map(|j| rng.range(j.min_deg, j.max_deg).to_radians())
                .collect()
        })
        .collect();
    let joints = dir.path().join("joints.json");
    std::fs::write(&joints, serde_json::to_string(&vectors).unwrap()).unwrap();
    let read = Command::new(crate::common::python())
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/independent/urdf_check.py"))
        .args([out_urdf.as_os_str(), joints.as_os_str(), "tool0".as_ref()])
        .output()
        .expect("python3 runs");
    assert!(read.status.success(), "{}", stderr(&read));
    let doc: serde_json::Value = serde_json::from_slice(&read.stdout).unwrap();
    let mut worst = 0.0f64;
    for (q, theirs) in vectors.iter().zip(doc["positions"].as_array().unwrap()) {
        let p = &theirs["tool0"];
        let v = Vector3::new(
            p[0].as_f64().unwrap(),
            p[1].as_f64().unwrap(),
            p[2].as_f64().unwrap(),
        );
        worst = worst.max((v - flange_pose(&links, q).origin / 1000.0).norm());
    }
    eprintln!("support-package template: tool0 {worst:e} m from the calibrated flange");
    assert!(worst < 1e-9, "{worst} m apart");
    assert!(
        doc["visual_links"].as_array().unwrap().len() >= 7,
        "the meshes are kept"
    );
    // The same template for another robot is refused, naming it.
    let ur10 = crate::common::robot_file("ur10.toml");
    let other = dir.path().join("ur10.urdf");
    let out = crate::common::calibrate(&[
        "--synthetic",
        "100",
        "--robot",
        &ur10,
        "--output-urdf",
        other.to_str().unwrap(),
        "--urdf-template",
        template.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains(
            "irb120-support-like.urdf: joint joint_2 of the template does not move as joint 2"
        ),
        "{}",
        stderr(&out)
    );
    assert!(!other.exists());
}

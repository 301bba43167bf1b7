//! Faults injected during a simulated run never reach a stored point; a run split by
//! duration gives self-describing files of one session.

use super::{acquire, acquire_sim, log, python_check, sim_config, test_rmse};
use crate::common::stderr;
use cablecal_log::reader::RawEvent;
use std::collections::BTreeSet;

#[test]
fn injected_faults_never_reach_a_stored_point() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = sim_config(
        dir.path(),
        &[
            ("indicator_vanish_at_s", "[1.5]"),
            ("indicator_vanish_for_s", "5"),
            ("egm_loss", "0.05"),
            ("rws_busy_every_s", "1.0"),
        ],
    );
    let file = dir.path().join("faults.mcap");
    acquire_sim(&cfg, 80, &file);
    let l = log(&file, true);
    assert_eq!(l.points.len(), 80);
    let faults: Vec<(u64, u64)> = l
        .raw
        .iter()
        .filter_map(|e| match e {
            RawEvent::Fault(f) => Some((f.from_mono_ns, f.to_mono_ns)),
            _ => None,
        })
        .collect();
    assert!(
        faults.len() > 5,
        "the port vanished: {} faults",
        faults.len()
    );
    let egm: Vec<(u64, u32, bool)> = l
        .raw
        .iter()
        .filter_map(|e| match e {
            RawEvent::Egm(m) => Some((m.t_mono_ns, m.seq, m.gap_before)),
            _ => None,
        })
        .collect();
    assert!(
        egm.iter().filter(|e| e.2).count() > 10,
        "EGM loss shows as gaps"
    );
    // The window logic's rule (`Measurer::poll`): a point's window overlaps no failed
    // poll, from its request to the moment the failure was told. It holds however late the
    // run loop runs: a window is a point only once the indicator has reported past its end.
    for p in &l.points {
        let m = &p.measured;
        assert!(
            !faults
                .iter()
                .any(|(a, b)| *a <= m.end_mono_ns && *b >= m.start_mono_ns),
            "point {} overlaps an indicator fault",
            p.index
        );
        let inside: Vec<&(u64, u32, bool)> = egm
            .iter()
            .filter(|e| e.0 >= m.start_mono_ns && e.0 <= m.end_mono_ns)
            .collect();
        assert_eq!(inside.len(), m.egm_samples);
        assert!(
            inside.iter().skip(1).all(|e| !e.2),
            "point {} has an EGM gap",
            p.index
        );
        assert_eq!(
            (m.last_seq - m.first_seq + 1) as usize,
            m.egm_samples,
            "point {}",
            p.index
        );
    }
    // Every fault was met, counted and survived.
    let d = serde_json::to_value(l.diagnostics.as_ref().expect("diagnostics")).unwrap();
    assert!(d["indicator"]["port_lost"].as_u64().unwrap() > 0, "{d}");
    assert!(d["indicator"]["reopens"].as_u64().unwrap() >= 1, "{d}");
    assert!(d["egm"]["lost"].as_u64().unwrap() > 0, "{d}");
    assert!(d["rws"]["busy_backoffs"].as_u64().unwrap() > 0, "{d}");
    assert!(d["remeasured"].as_u64().unwrap() > 0, "{d}");
    let (rmse, _) = test_rmse(&[file.to_str().unwrap()]);
    assert!(rmse < 0.015, "{rmse}");
}

#[test]
fn a_pose_file_run_split_by_duration_gives_self_describing_files_of_one_session() {
    let dir = tempfile::tempdir().unwrap();
    let poses = dir.path().join("poses.csv");
    let mut text = String::from("q1,q2,q3,q4,q5,q6\n");
    for k in 0..40 {
        let k = k as f64;
        text.push_str(&format!(
            "{},{},{},{},{},{}\n",
            -60.0 + 3.0 * k,
            -20.0 + k,
            10.0 - 0.5 * k,
            -30.0 + 1.5 * k,
            40.0 + 0.5 * k,
            20.0 - k
        ));
    }
    std::fs::write(&poses, text).unwrap();
    let cfg = sim_config(dir.path(), &[("split_duration_s", "0.8")]);
    let first = dir.path().join("split.mcap");
    let out = acquire(&[
        "--sim",
        "--config",
        cfg.to_str().unwrap(),
        "--poses",
        poses.to_str().unwrap(),
        "--points",
        "40",
        "--output",
        first.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let mut files = vec![first.clone()];
    for i in 1.. {
        let f = dir.path().join(format!("split-{i:03}.mcap"));
        if !f.exists() {
            break;
        }
        files.push(f);
    }
    assert!(files.len() >= 2, "split by duration: {files:?}");
    let mut poses_seen = Vec::new();
    let mut sessions = BTreeSet::new();
    for (i, f) in files.iter().enumerate() {
        let l = log(f, false);
        let run = l.run.as_ref().unwrap();
        assert_eq!(run.file_index as usize, i);
        assert_eq!(run.poses_deg.len(), 40);
        assert_eq!(run.poses_deg[7][0], -60.0 + 21.0);
        sessions.insert(run.session.clone());
        poses_seen.extend(l.points.iter().map(|p| p.pose_index));
        let py = python_check(&[f.to_str().unwrap()]);
        assert!(py["metadata"].as_array().unwrap().len() >= 3, "{py}");
        assert_eq!(py["problems"].as_array().unwrap().len(), 0, "{py}");
    }
    assert_eq!(sessions.len(), 1);
    assert_eq!(poses_seen, (0..40).collect::<Vec<_>>());
}

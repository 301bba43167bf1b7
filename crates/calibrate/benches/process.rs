//! Speed of the whole `calibrate` command as a user runs it (start, reading the file, the
//! calibration, the tables), release build: `cargo bench -p calibrate --bench process`.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::process::Command;

fn bench(c: &mut Criterion) {
    let mut process = c.benchmark_group("process");
    process.sample_size(20);
    let d1_path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/robotcali/RobotCali_Sheet1_120pts.csv"
    );
    let ur10 = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/robots/ur10.toml");
    let mapping = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/mappings/ipa-ur10-tracker.toml"
    );
    let tracker = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/ipa-ur10-tracker/measurements_joint_configurations.csv"
    );
    // A full pose calibration of the 1495 poses: default selection, 80/20 split.
    process.bench_function("calibrate_ur10_pose_default", |b| {
        b.iter(|| {
            let out = Command::new(env!("CARGO_BIN_EXE_calibrate"))
                .args(["--robot", ur10, "--mapping", mapping, tracker])
                .output()
                .expect("runs calibrate");
            assert!(out.status.success());
            black_box(out)
        })
    });
    // The default point calibration of each UR10 series (Series A: 11,910 grid poses).
    let series_a = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/ipa-ur10-tracker/series-a-grid/measurements_grid.csv"
    );
    for (name, file) in [("series_b", tracker), ("series_a", series_a)] {
        process.bench_function(format!("calibrate_ur10_{name}_point_default"), |b| {
            b.iter(|| {
                let out = Command::new(env!("CARGO_BIN_EXE_calibrate"))
                    .args([
                        "--robot",
                        ur10,
                        "--mapping",
                        mapping,
                        "--measurement",
                        "point",
                    ])
                    .arg(file)
                    .output()
                    .expect("runs calibrate");
                assert!(out.status.success());
                black_box(out)
            })
        });
    }
    process.bench_function("calibrate_d1_default", |b| {
        b.iter(|| {
            let out = Command::new(env!("CARGO_BIN_EXE_calibrate"))
                .arg(d1_path)
                .output()
                .expect("runs calibrate");
            assert!(out.status.success());
            black_box(out)
        })
    });
    process.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

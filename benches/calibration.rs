//! Speed of whole calibrations (identifiability, the model selection, the "before" fit and
//! the method), release build, every core the machine has (the folds run in parallel):
//! `cargo bench --bench calibration`. The whole `calibrate` command as a user runs it is
//! timed by its own package: `cargo bench -p calibrate --bench process`.

use cablecal_core::calib::method::Method;
use cablecal_core::calib::pipeline::{Settings, calibrate};
use cablecal_core::calib::split::Split;
use cablecal_core::calib::synth::{SynthSpec, synthesize};
use cablecal_core::input::parse_csv;
use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4, RobotFile};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

const D1: &str = include_str!("../fixtures/robotcali/RobotCali_Sheet1_120pts.csv");

fn bench(c: &mut Criterion) {
    let robot = RobotFile::parse(IRB120_NOMINAL, "irb120").unwrap();
    let d1 = parse_csv(D1, "D1", &[(-400.0, 400.0); 6], "1").unwrap();
    let mut group = c.benchmark_group("calibrate");
    group.sample_size(20);
    for method in [
        Method::Lm,
        Method::EkfQibas,
        Method::Ekf,
        Method::Qibas,
        Method::Bas,
    ] {
        let settings = Settings {
            methods: vec![method],
            ..Settings::default()
        };
        group.bench_function(format!("d1_96_train/{}", method.name()), |b| {
            b.iter(|| black_box(calibrate(&robot, &d1, &settings).unwrap()))
        });
    }
    let all = Settings {
        methods: Method::ALL.to_vec(),
        ..Settings::default()
    };
    group.bench_function("d1_96_train/all", |b| {
        b.iter(|| black_box(calibrate(&robot, &d1, &all).unwrap()))
    });

    let truth = RobotFile::parse(IRB120_TABLE4, "table4").unwrap();
    let spec = SynthSpec {
        points: 2000,
        offsets: vec![0.0, 2.5, -1.5],
        tool: [0.0, 3.0, 20.0],
        length_noise_mm: 0.01,
        joint_noise_deg: 0.001,
        ..SynthSpec::default()
    };
    let sim = synthesize(&truth, &robot, &spec);
    let lm_all = Settings {
        split: Split::None,
        cable_gain: false,
        ..Settings::default()
    };
    group.sample_size(10);
    group.bench_function("synthetic_2000_all_groups/lm", |b| {
        b.iter(|| black_box(calibrate(&robot, &sim, &lm_all).unwrap()))
    });
    group.finish();

    // Reading: D1's rows repeated, each its own pose group, at two sizes; the time per row
    // stays the same when the rows double (labels and line numbers are found in constant
    // time).
    let mut read = c.benchmark_group("read");
    read.sample_size(10);
    for rows in [20_000, 40_000] {
        let text = repeated_rows_with_groups(rows);
        read.bench_function(format!("csv_{rows}_rows_unique_groups"), |b| {
            b.iter(|| black_box(parse_csv(&text, "big", &[(-400.0, 400.0); 6], "1").unwrap()))
        });
    }
    read.finish();
}

/// D1's rows repeated to `rows`, each with a pose group of its own; each copy's joints
/// moved a little so no row repeats another.
fn repeated_rows_with_groups(rows: usize) -> String {
    let mut lines = D1.lines();
    let header = lines.next().unwrap_or_default().trim_end();
    let data: Vec<&str> = lines.filter(|l| !l.trim().is_empty()).collect();
    let mut text = format!("{header},group\n");
    for k in 0..rows {
        let cells: Vec<&str> = data[k % data.len()].trim_end().split(',').collect();
        let nudged = (k / data.len()) as f64 * 1e-4;
        let q1 = cells[3].parse::<f64>().unwrap_or(0.0) + nudged;
        let mut row: Vec<String> = cells.iter().map(|c| c.to_string()).collect();
        row[3] = format!("{q1:.4}");
        text.push_str(&format!("{},{k}\n", row.join(",")));
    }
    text
}

criterion_group!(benches, bench);
criterion_main!(benches);

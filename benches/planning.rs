//! Speed of planning and of the run's online calibration, release build:
//! `cargo bench --bench planning`. `plan/i_optimal_200_of_20000` is a whole generated plan
//! as `acquire plan` makes it (20,000 feasible random poses drawn, 200 chosen by the
//! I-criterion, ordered into tours); `plan/tour_2000` orders a 2000-pose spread plan;
//! `online/refit_500` is one refit of the run's online calibration at 500 points (what
//! the daemon's thread does every tenth of the points so far).

use cablecal_core::calib::synth::{SynthSpec, synthesize};
use cablecal_daemon::acquire::online::estimate;
use cablecal_daemon::acquire::plan::generate;
use cablecal_daemon::acquire::settings::PlanTable;
use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4, RobotFile};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let robot = RobotFile::parse(IRB120_NOMINAL, "irb120").unwrap();
    let (tool, anchor) = ([1.0, -1.5, 34.0], [400.0, -400.0, 0.0]);
    let table = PlanTable {
        cable_range_mm: [200.0, 1100.0],
        workspace_min_mm: [-650.0, -650.0, 80.0],
        workspace_max_mm: [650.0, 650.0, 850.0],
        ..PlanTable::default()
    };
    let mut plan = c.benchmark_group("plan");
    plan.sample_size(10);
    plan.bench_function("i_optimal_200_of_20000", |b| {
        b.iter(|| black_box(generate(&robot, &table, tool, anchor, 200).unwrap()))
    });
    let spread = PlanTable {
        design: "spread".into(),
        ..table.clone()
    };
    plan.bench_function("tour_2000", |b| {
        b.iter(|| black_box(generate(&robot, &spread, tool, anchor, 2000).unwrap()))
    });
    plan.finish();

    let truth = RobotFile::parse(IRB120_TABLE4, "table4").unwrap();
    let spec = SynthSpec {
        points: 500,
        ..SynthSpec::default()
    };
    let data = synthesize(&truth, &robot, &spec);
    let points: Vec<(Vec<f64>, f64)> = data
        .points
        .iter()
        .map(|p| {
            (
                p.q.iter().map(|v| v.to_degrees()).collect(),
                p.length().unwrap(),
            )
        })
        .collect();
    let mut guess = robot.clone();
    guess.cable.anchor_mm = Some(spec.anchor);
    let mut online = c.benchmark_group("online");
    online.sample_size(10);
    online.bench_function("refit_500", |b| {
        b.iter(|| black_box(estimate(&guess, &points, true).unwrap()))
    });
    online.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

use super::*;

const MS: u64 = 1_000_000;

fn opts() -> WindowOptions {
    WindowOptions {
        settle_spread_deg: 0.01,
        settle_window_ns: 20 * MS,
        window_ns: 40 * MS,
        max_length_std_mm: 0.05,
        max_stream_gap_ns: 15 * MS,
        min_egm_samples: 5,
        min_readings: 5,
        joints: 6,
        target_tolerance_deg: 0.0,
    }
}

/// Feeds EGM every 4 ms and a reading every 3 ms from `from` to `to` (ms), with joints and
/// length given by functions of time (ms); returns the first outcome.
struct Feed {
    m: Measurer,
    seq: u32,
}

impl Feed {
    fn new() -> Self {
        Feed {
            m: Measurer::new(opts()),
            seq: 0,
        }
    }

    fn run(
        &mut self,
        from: u64,
        to: u64,
        joints: impl Fn(u64) -> f64,
        length: impl Fn(u64) -> Option<f64>,
        lose: impl Fn(u32) -> bool,
    ) -> Vec<Outcome> {
        let mut out = Vec::new();
        let mut lost = false;
        for t in from..to {
            if t % 4 == 0 {
                self.seq += 1;
                if lose(self.seq) {
                    lost = true;
                } else {
                    self.m.push_egm(EgmSample {
                        mono_ns: t * MS,
                        seq: self.seq,
                        gap_before: lost,
                        joints_deg: vec![joints(t); 6],
                        robot_time_s: Some(t as f64 / 1000.0),
                    });
                    lost = false;
                }
            }
            if t % 3 == 0 {
                match length(t) {
                    Some(v) => self.m.push_length(LengthSample {
                        mono_ns: t * MS,
                        value: v,
                    }),
                    None => self.m.push_fault(t * MS, (t + 2) * MS, "timeout".into()),
                }
            }
            if let Some(o) = self.m.poll(t * MS) {
                out.push(o);
            }
        }
        out
    }
}

#[test]
fn a_still_robot_gives_one_point_with_the_window_means() {
    let mut f = Feed::new();
    f.m.begin(100 * MS);
    let out = f.run(
        100,
        300,
        |_| 12.5,
        |t| Some(500.0 + (t % 2) as f64 * 0.002),
        |_| false,
    );
    assert_eq!(out.len(), 1, "{out:?}");
    let Outcome::Point(p) = &out[0] else {
        panic!("{out:?}")
    };
    assert_eq!(p.joints_deg, vec![12.5; 6]);
    assert!((p.length - 500.001).abs() < 0.0005, "{}", p.length);
    assert!(p.egm_samples >= 10 && p.readings >= 13, "{p:?}");
    // Settle (20 ms) after the first sample at 100 ms, then a 40 ms window.
    assert!(p.start_mono_ns >= 120 * MS && p.end_mono_ns == p.start_mono_ns + 40 * MS);
    assert!(!f.m.busy());
}

#[test]
fn samples_from_before_done_and_during_motion_are_never_used() {
    let mut f = Feed::new();
    // The robot moves until 150 ms, then stands at 30 deg.
    let joints = |t: u64| if t < 150 { t as f64 * 0.2 } else { 30.0 };
    f.run(0, 100, joints, |_| Some(1.0), |_| false);
    f.m.begin(100 * MS);
    let out = f.run(
        100,
        400,
        joints,
        |t| Some(if t < 150 { 1.0 } else { 2.0 }),
        |_| false,
    );
    let Outcome::Point(p) = &out[0] else {
        panic!("{out:?}")
    };
    assert_eq!(p.joints_deg, vec![30.0; 6]);
    assert_eq!(p.length, 2.0);
    assert!(p.start_mono_ns >= 170 * MS, "{}", p.start_mono_ns / MS);
}

#[test]
fn an_egm_gap_or_an_indicator_fault_in_the_window_disturbs_it_and_it_is_measured_again() {
    let mut f = Feed::new();
    f.m.begin(0);
    // Sequence number 10 (t = 40 ms, inside the first window) is lost.
    let out = f.run(0, 400, |_| 1.0, |_| Some(5.0), |s| s == 10);
    assert!(
        matches!(out[0], Outcome::Disturbed(Disturbance::EgmGap { seq: 11 })),
        "{out:?}"
    );
    assert!(matches!(out[1], Outcome::Point(_)), "{out:?}");
    let Outcome::Point(p) = &out[1] else {
        unreachable!()
    };
    assert!(p.first_seq > 11);

    let mut f = Feed::new();
    f.m.begin(0);
    let out = f.run(0, 400, |_| 1.0, |t| (t != 45).then_some(5.0), |_| false);
    assert!(
        matches!(&out[0], Outcome::Disturbed(Disturbance::IndicatorFault { fault }) if fault == "timeout"),
        "{out:?}"
    );
    assert!(matches!(out[1], Outcome::Point(_)), "{out:?}");
}

#[test]
fn a_silent_indicator_or_noisy_length_never_gives_a_point() {
    let mut f = Feed::new();
    f.m.begin(0);
    // Readings stop at 50 ms and never come back: only stream gaps come out.
    let out = f.run(0, 300, |_| 1.0, |t| (t < 50).then_some(5.0), |_| false);
    assert!(!out.is_empty());
    assert!(
        out.iter().all(|o| matches!(
            o,
            Outcome::Disturbed(Disturbance::StreamGap {
                stream: "indicator",
                ..
            }) | Outcome::Disturbed(Disturbance::IndicatorFault { .. })
        )),
        "{out:?}"
    );

    let mut f = Feed::new();
    f.m.begin(0);
    let out = f.run(
        0,
        200,
        |_| 1.0,
        |t| Some(if t % 2 == 0 { 5.0 } else { 5.2 }),
        |_| false,
    );
    assert!(
        out.iter()
            .all(|o| matches!(o, Outcome::Disturbed(Disturbance::LengthSpread { .. })))
    );
}

#[test]
fn joint_motion_inside_the_window_is_refused() {
    let mut f = Feed::new();
    f.m.begin(0);
    // Creeps slowly enough to pass the settle test at first, then drifts.
    let out = f.run(
        0,
        120,
        |t| if t < 40 { 0.0 } else { (t - 40) as f64 * 0.001 },
        |_| Some(5.0),
        |_| false,
    );
    assert!(
        out.iter()
            .any(|o| matches!(o, Outcome::Disturbed(Disturbance::Motion { .. }))),
        "{out:?}"
    );
    assert!(!out.iter().any(|o| matches!(o, Outcome::Point(_))));
}

#[test]
fn standstill_before_done_counts_but_the_window_starts_after_done() {
    let mut f = Feed::new();
    // Still since t = 0; RAPID reports done at 100 ms.
    f.run(0, 100, |_| 3.0, |_| Some(9.0), |_| false);
    f.m.begin(100 * MS);
    let out = f.run(100, 200, |_| 3.0, |_| Some(9.0), |_| false);
    let Outcome::Point(p) = &out[0] else {
        panic!("{out:?}")
    };
    // No fresh 20 ms settle wait: the first EGM sample after done opens the window.
    assert_eq!(p.start_mono_ns, 100 * MS);
}

#[test]
fn samples_without_the_robots_joints_never_give_a_point() {
    // EGM messages with an empty joint list stand perfectly still; they are refused.
    let mut m = Measurer::new(opts());
    m.begin(0);
    let mut out = Vec::new();
    for t in 0..200u64 {
        if t % 4 == 0 {
            m.push_egm(EgmSample {
                mono_ns: t * MS,
                seq: t as u32 / 4,
                gap_before: false,
                joints_deg: Vec::new(),
                robot_time_s: None,
            });
        }
        if t % 3 == 0 {
            m.push_length(LengthSample {
                mono_ns: t * MS,
                value: 500.0,
            });
        }
        out.extend(m.poll(t * MS));
    }
    assert!(!out.is_empty());
    assert!(
        out.iter().all(|o| matches!(
            o,
            Outcome::Disturbed(Disturbance::WrongJointCount {
                expected: 6,
                found: 0
            })
        )),
        "{out:?}"
    );
}

#[test]
fn a_still_robot_away_from_the_commanded_target_is_refused() {
    let mut f = Feed::new();
    f.m = Measurer::new(WindowOptions {
        target_tolerance_deg: 0.2,
        ..opts()
    });
    // Standing at 12.5 deg on every joint; joint 3 was commanded to 13.0.
    f.m.set_target(&[12.5, 12.5, 13.0, 12.5, 12.5, 12.5]);
    f.m.begin(100 * MS);
    let out = f.run(100, 300, |_| 12.5, |_| Some(500.0), |_| false);
    assert!(
        matches!(&out[0], Outcome::Disturbed(Disturbance::OffTarget { joint: 3, deviation_deg }) if (deviation_deg - 0.5).abs() < 1e-9),
        "{out:?}"
    );
    // Within the tolerance it is a point.
    f.m.set_target(&[12.6; 6]);
    f.m.begin(300 * MS);
    let out = f.run(300, 500, |_| 12.5, |_| Some(500.0), |_| false);
    assert!(matches!(&out[0], Outcome::Point(_)), "{out:?}");
}

/// The rule the fault-injection test checks, whatever the load: no point's window overlaps
/// an indicator poll that failed, even one whose failure is told after the loop was due to
/// decide the window (a slow loop, a long poll timeout). A fresh clone on a loaded machine
/// once stored such a point: the window was decided "overdue" before the failure was told.
#[test]
fn a_poll_that_went_out_inside_the_window_and_failed_late_never_lets_it_be_a_point() {
    let mut f = Feed::new();
    f.m.begin(100 * MS);
    // Still robot, good readings: the window starts once settled.
    let out = f.run(100, 140, |_| 3.0, |_| Some(500.0), |_| false);
    assert!(out.is_empty(), "{out:?}");
    let Phase::Collecting { start, end } = f.m.phase else {
        panic!("not collecting")
    };
    // EGM keeps coming past the end; readings stop 2 ms before it, and the poll sent then
    // is still out when the loop is due (a stream gap after the end).
    let mut t = start / MS + 1;
    while t * MS <= end + 20 * MS {
        if t.is_multiple_of(4) {
            f.seq += 1;
            f.m.push_egm(EgmSample {
                mono_ns: t * MS,
                seq: f.seq,
                gap_before: false,
                joints_deg: vec![3.0; 6],
                robot_time_s: None,
            });
        }
        if t.is_multiple_of(3) && t * MS < end - 2 * MS {
            f.m.push_length(LengthSample {
                mono_ns: t * MS,
                value: 500.0,
            });
        }
        t += 1;
    }
    let due = end + opts().max_stream_gap_ns;
    let decided = f.m.poll(due);
    assert!(
        matches!(
            decided,
            Some(Outcome::Disturbed(Disturbance::StreamGap {
                stream: "indicator",
                ..
            }))
        ),
        "{decided:?}"
    );
    // Its failure, told now, falls on a window that was never a point.
    f.m.push_fault(end - 2 * MS, end + 30 * MS, "timeout".into());
    assert!(f.m.busy(), "measured again");
}

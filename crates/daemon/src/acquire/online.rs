//! The calibration as the points arrive: a refit of every point so far (the calibration
//! core's own least squares, one fixed model and a weak prior, so that a refit takes
//! milliseconds) gives the predicted position sigma of the calibrated robot over the
//! workspace, which `acquire --until-sigma` stops on. The refits run on their own thread
//! ([`Estimator`]); the run loop only hands points over and reads answers, so a refit never
//! delays a measurement window.

use cablecal_core::calib::method::Method;
use cablecal_core::calib::model_selection::Terms;
use cablecal_core::calib::pipeline::{PositionModel, PriorChoice, Settings, calibrate};
use cablecal_core::calib::prior::PriorSettings;
use cablecal_core::calib::split::Split;
use cablecal_model::point::{Dataset, Point, Reading};
use cablecal_model::robot::RobotFile;
use std::sync::mpsc;

/// The points of a run so far: joint angles (degrees) and cable length.
pub type Measured = Vec<(Vec<f64>, f64)>;

/// A refit's answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Points it was fitted to.
    pub points: usize,
    /// Parameters it identified.
    pub free: usize,
    /// The predicted RMS over random poses within the joint limits of the cable point's
    /// 3-D standard deviation, mm (`calibrate`'s `prediction.position_sigma_mm`).
    pub sigma_mm: f64,
}

/// The refit's settings: LM over every point, `dh` (with compliance when planned for),
/// a 10 mm / 1 degree prior.
fn settings(compliance: bool) -> Settings {
    Settings {
        terms: Some(Terms {
            compliance,
            harmonic: 0,
        }),
        prior: PriorChoice::Given(Some(PriorSettings {
            sigma_mm: 10.0,
            sigma_deg: 1.0,
            ..PriorSettings::default()
        })),
        methods: vec![Method::Lm],
        split: Split::None,
        position: PositionModel::Kinematic,
        ..Settings::default()
    }
}

/// The predicted sigma of a calibration of `points` (joints in degrees, cable length) by
/// `robot` (its cable point and anchor guesses set); `None` while too few points identify
/// its parameters.
pub fn estimate(
    robot: &RobotFile,
    points: &[(Vec<f64>, f64)],
    compliance: bool,
) -> Option<Estimate> {
    let mut data = Dataset::default();
    let session = data.session_index("run");
    let group = data.group_index("run");
    data.points = points
        .iter()
        .map(|(q, length)| Point {
            q: q.iter().map(|v| v.to_radians()).collect(),
            reading: Reading::Length(*length),
            session,
            xyz: None,
            group,
        })
        .collect();
    let cal = calibrate(robot, &data, &settings(compliance)).ok()?;
    let run = cal.folds.first()?.runs.first()?;
    let sigma_mm = run.prediction?.position_sigma_mm;
    Some(Estimate {
        points: points.len(),
        free: run.free.len(),
        sigma_mm,
    })
}

/// The refits' thread: points go in, estimates come out, one refit at a time.
pub struct Estimator {
    jobs: Option<mpsc::Sender<Measured>>,
    /// One answer per refit: `None` when its points could not be calibrated yet.
    answers: mpsc::Receiver<Option<Estimate>>,
    thread: Option<std::thread::JoinHandle<()>>,
    busy: bool,
}

impl Estimator {
    /// Starts the thread for `robot` (cable point and anchor guesses set).
    pub fn start(robot: RobotFile, compliance: bool) -> std::io::Result<Estimator> {
        let (jobs, inbox) = mpsc::channel::<Measured>();
        let (outbox, answers) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("online-fit".into())
            .spawn(move || {
                for points in inbox {
                    if outbox.send(estimate(&robot, &points, compliance)).is_err() {
                        return;
                    }
                }
            })?;
        Ok(Estimator {
            jobs: Some(jobs),
            answers,
            thread: Some(thread),
            busy: false,
        })
    }

    /// Hands `points` to a refit, unless one is still running (then nothing happens and
    /// `false` is returned).
    pub fn submit(&mut self, points: Measured) -> bool {
        if self.busy {
            return false;
        }
        let sent = self.jobs.as_ref().is_some_and(|j| j.send(points).is_ok());
        self.busy = sent;
        sent
    }

    /// The latest refit's estimate, if one came since the last call.
    pub fn poll(&mut self) -> Option<Estimate> {
        let mut latest = None;
        while let Ok(answer) = self.answers.try_recv() {
            latest = answer.or(latest);
            self.busy = false;
        }
        latest
    }
}

impl Drop for Estimator {
    fn drop(&mut self) {
        // Closing the job channel ends the thread after the refit in hand.
        self.jobs.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Points after which the next refit is due when `done` points have been stored: every
/// tenth of the points so far, at least every ten.
pub fn refit_due(done: usize, last_refit: usize) -> bool {
    done >= last_refit + (done / 10).max(10)
}

/// Points per identified parameter before a sigma is believed: with fewer, the linearised
/// covariance of a design that favours the workspace's extremes was optimistic on the
/// simulated cells (true error up to 1.5 times the sigma at 3 per parameter, 1.4 at 5).
pub const POINTS_PER_PARAMETER: usize = 5;

/// Whether a run whose latest estimate is `e` has reached `target_mm`: enough points
/// ([`POINTS_PER_PARAMETER`] per identified parameter), and the sigma at or below the
/// target.
pub fn reached(e: &Estimate, target_mm: f64) -> bool {
    e.points >= POINTS_PER_PARAMETER * e.free && e.sigma_mm <= target_mm
}

/// The robot time still needed to reach `target_mm` from `e`, s, at the run's pace so far
/// (`cell_time_s` for the `done` points stored, which may be more than the estimate's), if
/// the sigma keeps falling as one over the root of the points.
pub fn time_to_target(e: &Estimate, target_mm: f64, done: usize, cell_time_s: f64) -> f64 {
    if e.sigma_mm <= target_mm || e.points == 0 || done == 0 {
        return 0.0;
    }
    let needed = e.points as f64 * (e.sigma_mm / target_mm).powi(2);
    (needed - done as f64).max(0.0) * cell_time_s / done as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_core::calib::synth::{SynthSpec, synthesize};
    use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4};

    fn points(n: usize, seed: u64) -> (RobotFile, Vec<(Vec<f64>, f64)>) {
        let nominal = RobotFile::parse(IRB120_NOMINAL, "n").unwrap();
        let truth = RobotFile::parse(IRB120_TABLE4, "t").unwrap();
        let spec = SynthSpec {
            points: n,
            seed,
            ..SynthSpec::default()
        };
        let data = synthesize(&truth, &nominal, &spec);
        let mut robot = nominal;
        robot.cable.anchor_mm = Some(spec.anchor);
        let pts = data
            .points
            .iter()
            .map(|p| {
                (
                    p.q.iter().map(|v| v.to_degrees()).collect(),
                    p.length().unwrap(),
                )
            })
            .collect();
        (robot, pts)
    }

    #[test]
    fn the_sigma_falls_with_the_points_and_the_thread_answers() {
        let (robot, pts) = points(400, 5);
        let few = estimate(&robot, &pts[..100], false).unwrap();
        let many = estimate(&robot, &pts, false).unwrap();
        assert!(many.sigma_mm < 0.7 * few.sigma_mm, "{few:?} {many:?}");
        assert!(reached(&many, many.sigma_mm) && !reached(&many, 0.5 * many.sigma_mm));
        let left = time_to_target(&many, 0.5 * many.sigma_mm, 400, 400.0);
        assert!((left - 1200.0).abs() < 1e-6, "{left}");
        // Points stored since the estimate count as done, at the run's own pace.
        let left = time_to_target(&many, 0.5 * many.sigma_mm, 500, 1000.0);
        assert!((left - 2200.0).abs() < 1e-6, "{left}");
        let mut e = Estimator::start(robot, false).unwrap();
        assert!(e.submit(pts.clone()));
        assert!(!e.submit(pts), "one refit at a time");
        let answer = (0..2000).find_map(|_| {
            std::thread::sleep(std::time::Duration::from_millis(5));
            e.poll()
        });
        assert_eq!(answer.map(|a| a.points), Some(400));
        assert!(
            refit_due(20, 10) && !refit_due(19, 10) && refit_due(222, 200) && !refit_due(221, 200)
        );
    }
}

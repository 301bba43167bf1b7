//! Synthetic measurements from a "true" robot: wide random poses within the joint limits,
//! exact cable lengths from the true kinematics (with the joint errors its robot file
//! describes: gravity compliance, harmonics), anchor, tool and offsets, plus optional
//! Gaussian noise on the lengths and on the recorded joint angles; or, for a tracker, the
//! target's position (and orientation) in the frame of a hidden tracker setup per session.

use crate::calib::params::{Measurement, Placement};
use crate::calib::rotation::small_turn;
use crate::calib::truth::Truth;
use cablecal_model::cluster::wrist_groups;
use cablecal_model::joint_error::JointErrors;
use cablecal_model::kinematics::flange_pose;
use cablecal_model::kinematics::links_of;
use cablecal_model::point::{Dataset, Point, Reading, Target};
use cablecal_model::rng::Rng;
use cablecal_model::robot::{IRB120_TABLE4, RobotFile, RobotFileError};
use nalgebra::{Matrix3, Vector3};

/// What to synthesise.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthSpec {
    pub points: usize,
    pub anchor: [f64; 3],
    pub tool: [f64; 3],
    /// Cable offset of each session; points are spread evenly over them.
    pub offsets: Vec<f64>,
    /// Standard deviation of the cable-length noise, mm.
    pub length_noise_mm: f64,
    /// Standard deviation of the noise on the recorded joint angles, degrees.
    pub joint_noise_deg: f64,
    /// Fraction of each joint's range that poses are drawn from (centred).
    pub range_fraction: f64,
    pub seed: u64,
    /// A tracker's readings instead of cable lengths (`tool` is then the target point).
    pub tracker: Option<TrackerSynth>,
}

/// A hidden tracker cell: what a tracker calibration has to find besides the arm.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerSynth {
    /// `point` or `pose`.
    pub measurement: Measurement,
    /// Per session: the base-to-tracker rotation `Rz(c) Ry(b) Rx(a)` as (a, b, c) in
    /// degrees, and translation in mm. Points are spread evenly over the sessions.
    pub setups: Vec<([f64; 3], [f64; 3])>,
    /// The target's turn in the flange, the same angles, degrees.
    pub turn_deg: [f64; 3],
    /// Standard deviation of the position noise per axis, mm.
    pub position_noise_mm: f64,
    /// Standard deviation of the orientation noise per axis, degrees.
    pub orientation_noise_deg: f64,
}

impl TrackerSynth {
    /// A tracker about 3 m from the base, turned well away from the base frame, with a
    /// target turned in the flange: nothing about the cell lines up with the robot.
    pub fn standard(measurement: Measurement, sessions: usize) -> Self {
        TrackerSynth {
            measurement,
            setups: (0..sessions.max(1))
                .map(|s| {
                    let k = s as f64;
                    (
                        [-90.0 + 7.0 * k, 20.0 - 3.0 * k, 175.0 - 40.0 * k],
                        [400.0 * k - 200.0, -3100.0, 150.0],
                    )
                })
                .collect(),
            turn_deg: [12.0, -30.0, 95.0],
            position_noise_mm: 0.0,
            orientation_noise_deg: 0.0,
        }
    }

    fn turn(angles: [f64; 3]) -> Matrix3<f64> {
        small_turn(
            angles[0].to_radians(),
            angles[1].to_radians(),
            angles[2].to_radians(),
        )
        .0
    }

    /// The reading of the target at flange pose `pose` in session `s`.
    fn reading(
        &self,
        pose: &cablecal_model::kinematics::Pose,
        tool: &Vector3<f64>,
        s: usize,
        rng: &mut Rng,
    ) -> Target {
        let (angles, u) = self.setups[s % self.setups.len()];
        let r = Self::turn(angles);
        let n = self.position_noise_mm;
        let noise = Vector3::new(n * rng.normal(), n * rng.normal(), n * rng.normal());
        let position = r * pose.transform(tool) + Vector3::from(u) + noise;
        let o = self.orientation_noise_deg;
        let wobble = Self::turn([o * rng.normal(), o * rng.normal(), o * rng.normal()]);
        let y = wobble * r * pose.rotation * Self::turn(self.turn_deg);
        Target {
            position: position.into(),
            rotation: self
                .measurement
                .reads_turn()
                .then(|| std::array::from_fn(|a| std::array::from_fn(|b| y[(a, b)]))),
            sigma_mm: None,
            sigma_deg: None,
        }
    }
}

impl Default for SynthSpec {
    fn default() -> Self {
        SynthSpec {
            points: 200,
            anchor: [250.0, -450.0, 10.0],
            tool: [0.0, 0.0, 0.0],
            offsets: vec![0.0],
            length_noise_mm: 0.0,
            joint_noise_deg: 0.0,
            range_fraction: 0.8,
            seed: 7,
            tracker: None,
        }
    }
}

/// Standard deviations of [`perturbed`]: lengths, mm, and angles, degrees.
pub const PERTURBATION: (f64, f64) = (0.5, 0.05);

/// A "true" robot for a nominal one that has no published calibrated twin: every DH
/// length and angle of `nominal` moved by a seeded normal error of [`PERTURBATION`].
pub fn perturbed(nominal: &RobotFile, seed: u64) -> RobotFile {
    let mut rng = Rng::new(seed ^ 0x7e57);
    let (mm, deg) = PERTURBATION;
    let mut truth = nominal.clone();
    truth.name = format!("{} perturbed (seed {seed})", nominal.name);
    for j in &mut truth.joints {
        j.alpha_deg += deg * rng.normal();
        j.a_mm += mm * rng.normal();
        j.d_mm += mm * rng.normal();
        j.theta_deg += deg * rng.normal();
    }
    truth
}

/// Measurements of `truth` as specified. The `xyz` of each point is the flange position
/// that `controller` (the model the controller believes) computes at the true angles.
pub fn synthesize(truth: &RobotFile, controller: &RobotFile, spec: &SynthSpec) -> Dataset {
    let links = links_of(truth);
    let believed = links_of(controller);
    let errors = JointErrors::of_robot(truth);
    let mut rng = Rng::new(spec.seed);
    let anchor = Vector3::from(spec.anchor);
    let tool = Vector3::from(spec.tool);
    let sessions = match &spec.tracker {
        Some(t) => t.setups.len().max(1),
        None => spec.offsets.len().max(1),
    };
    let mut data = Dataset {
        points: Vec::with_capacity(spec.points),
        sessions: (0..sessions).map(|s| s.to_string()).collect(),
        groups: Default::default(),
        recordings: Vec::new(),
    };
    let mut true_q = Vec::with_capacity(spec.points);
    for i in 0..spec.points {
        let q = random_pose(truth, spec.range_fraction, &mut rng);
        let session = i * sessions / spec.points.max(1);
        let offset = spec.offsets.get(session).copied().unwrap_or(0.0);
        let moved = errors.apply(&believed, &q);
        let length = (flange_pose(&links, &moved).transform(&tool) - anchor).norm()
            + offset
            + spec.length_noise_mm * rng.normal();
        let xyz = flange_pose(&believed, &q).origin;
        let reading = match &spec.tracker {
            Some(t) => {
                Reading::Target(t.reading(&flange_pose(&links, &moved), &tool, session, &mut rng))
            }
            None => Reading::Length(length),
        };
        let recorded: Vec<f64> = q
            .iter()
            .map(|v| v + (spec.joint_noise_deg * rng.normal()).to_radians())
            .collect();
        data.points.push(Point {
            q: recorded,
            reading,
            session,
            xyz: Some([xyz.x, xyz.y, xyz.z]),
            group: 0,
        });
        true_q.push(q);
    }
    group_by_wrist(&mut data, truth, &true_q, spec.seed);
    data
}

/// Joint angles (radians) drawn uniformly over the middle `range_fraction` of each
/// joint's range (limited to ±180°).
fn random_pose(robot: &RobotFile, range_fraction: f64, rng: &mut Rng) -> Vec<f64> {
    robot
        .joints
        .iter()
        .map(|j| {
            let lo = j.min_deg.max(-180.0);
            let hi = j.max_deg.min(180.0);
            let mid = 0.5 * (lo + hi);
            let half = 0.5 * (hi - lo) * range_fraction;
            rng.range(mid - half, mid + half).to_radians()
        })
        .collect()
}

/// Gives the points of `data` their pose groups from the true angles `true_q`.
fn group_by_wrist(data: &mut Dataset, robot: &RobotFile, true_q: &[Vec<f64>], seed: u64) {
    let spans: Vec<f64> = robot
        .joints
        .iter()
        .map(|j| (j.max_deg.min(180.0) - j.min_deg.max(-180.0)).to_radians())
        .collect();
    let groups = wrist_groups(true_q, &spans, seed);
    for (p, g) in data.points.iter_mut().zip(groups) {
        p.group = g;
    }
    data.groups = (0..=data.points.iter().map(|p| p.group).max().unwrap_or(0))
        .map(|g| format!("synthetic:g{g}"))
        .collect();
}

/// What a synthetic cell measures and how noisily (`calibrate --synthetic`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellSpec {
    pub points: usize,
    pub measurement: Measurement,
    /// Noise of a length or of a tracker's position, mm.
    pub noise_mm: f64,
    /// Noise of a tracker's orientation, degrees.
    pub noise_deg: f64,
    /// Noise of the recorded joint angles, degrees.
    pub joint_noise_deg: f64,
    pub seed: u64,
}

/// The true arm of a synthetic cell whose robot file is `believed`: the built-in IRB 120
/// truly is Table IV; any other robot file gets a perturbed twin, so a synthetic run
/// never fits one arm's data with another's model.
pub fn true_arm(
    believed: &RobotFile,
    built_in: bool,
    seed: u64,
) -> Result<RobotFile, RobotFileError> {
    match built_in {
        true => RobotFile::parse(IRB120_TABLE4, "built-in Table IV"),
        false => Ok(perturbed(believed, seed)),
    }
}

/// A synthetic cell: the measurements of `truth` that a controller believing `believed`
/// records, and for a cable the truth to score the calibration against.
pub fn synthetic_cell(
    truth: RobotFile,
    believed: &RobotFile,
    c: &CellSpec,
) -> (Dataset, Option<Truth>) {
    let tracking = c.measurement.placement() == Placement::Setup;
    let tracker = tracking.then(|| TrackerSynth {
        position_noise_mm: c.noise_mm,
        orientation_noise_deg: c.noise_deg,
        ..TrackerSynth::standard(c.measurement, 1)
    });
    let spec = SynthSpec {
        points: c.points,
        length_noise_mm: c.noise_mm,
        joint_noise_deg: c.joint_noise_deg,
        seed: c.seed,
        tool: if tracking {
            [30.0, -20.0, 95.0]
        } else {
            [0.0; 3]
        },
        tracker,
        ..SynthSpec::default()
    };
    let data = synthesize(&truth, believed, &spec);
    let truth = (!tracking).then_some(Truth {
        robot: truth,
        tool_mm: spec.tool,
    });
    (data, truth)
}

/// Writes a dataset as RobotCali CSV (degrees, mm) with a `session` column.
pub fn to_csv(data: &Dataset) -> String {
    let joints = data.points.first().map_or(6, |p| p.q.len());
    let mut out = String::from("x,y,z");
    for j in 1..=joints {
        out.push_str(&format!(",q{j}"));
    }
    out.push_str(",L,session,group\n");
    for p in &data.points {
        let xyz = p.xyz.unwrap_or([0.0; 3]);
        out.push_str(&format!("{},{},{}", xyz[0], xyz[1], xyz[2]));
        for q in &p.q {
            out.push_str(&format!(",{}", q.to_degrees()));
        }
        let group = data.groups.get(p.group).map_or("0", String::as_str);
        let group = group.rsplit(':').next().unwrap_or(group);
        out.push_str(&format!(
            ",{},{},{group}\n",
            p.length().map_or_else(String::new, |l| l.to_string()),
            data.sessions[p.session]
        ));
    }
    out
}

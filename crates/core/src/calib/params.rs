//! The identified parameter vector: what each entry means, its group, its unit, and how it
//! maps to and from a robot file.
//!
//! Order: for each link alpha, a, d, theta (and beta for Hayati links); then the cable
//! anchor P0 (x, y, z), the tool point (x, y, z), one cable offset per session, the cable
//! gain, a gravity compliance per compliant joint and a sine and cosine harmonic per joint.
//! A tracker calibration (`point`, `pose`) holds the anchor, offsets and gain (they are
//! not modelled), reads the tool point as the target point on the flange, and appends
//! the target's turn in the flange (three small angles, modelled for `pose`) and one
//! base-to-tracker transform per session (translation x, y, z, then three small angles).
//! Internal units: millimetres and radians (compliance: radians per metre of lever arm).

pub use super::measurement::{AnchorPer, Measurement, Placement, ReadingKind, Zero};
use super::spec::Spec;
use cablecal_model::joint_error::{JointErrors, compliant_joints};
use cablecal_model::kinematics::{LINK_PARAMS, Link};
use cablecal_model::robot::{CableSpec, JointSpec, RobotFile};
use nalgebra::{Matrix3, Vector3};

/// Which kinematic parametrisation is used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelKind {
    /// Standard DH, 4 parameters per link (paper, equation 1).
    Dh,
    /// Standard DH plus a Hayati beta (rotation about y) on every link whose nominal twist is
    /// zero (parallel consecutive joint axes); that link's d is held at its nominal value.
    Hayati,
}

/// How a tracker's rows are weighed: the standard deviation of a position reading and of
/// an orientation reading that have none of their own in the file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerSigma {
    pub mm: f64,
    pub deg: f64,
}

impl Default for TrackerSigma {
    /// 0.1 mm and 0.01°: the size of what a geometric model leaves unexplained on an arm
    /// measured by a laser tracker, in both position and orientation.
    fn default() -> Self {
        TrackerSigma { mm: 0.1, deg: 0.01 }
    }
}

/// Parameter groups that `--fix` can pin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Group {
    Dh,
    P0,
    Tool,
    Offsets,
    /// The cable sensor's gain error (measured = (1 + gain) * true + offset).
    Gain,
    /// Joint deflection under gravity (`--model ...+compliance`).
    Compliance,
    /// Harmonic joint angle errors of one order (1-based): order 1 by `--model
    /// ...+harmonic`, orders 1..=N by `+harmonic:N`.
    Harmonic(u8),
    /// The base-to-tracker transform of every session (tracker measurements).
    Setup,
}

impl Group {
    pub fn parse(s: &str) -> Option<Group> {
        match s {
            "dh" => Some(Group::Dh),
            "p0" => Some(Group::P0),
            "tool" => Some(Group::Tool),
            "offsets" => Some(Group::Offsets),
            "gain" => Some(Group::Gain),
            "compliance" => Some(Group::Compliance),
            "harmonic" => Some(Group::Harmonic(1)),
            "setup" => Some(Group::Setup),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Group::Dh => "dh",
            Group::P0 => "p0",
            Group::Tool => "tool",
            Group::Offsets => "offsets",
            Group::Gain => "gain",
            Group::Compliance => "compliance",
            Group::Harmonic(_) => "harmonic",
            Group::Setup => "setup",
        }
    }
}

/// What one entry of the parameter vector is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Link parameter: link index, and 0..5 for alpha, a, d, theta, beta.
    Link(usize, usize),
    Anchor(usize),
    Tool(usize),
    Offset(usize),
    Gain,
    /// Gravity compliance of a joint (0-based).
    Compliance(usize),
    /// Harmonic error of a joint (0-based): `2 (h - 1)` for the sine and `2 (h - 1) + 1`
    /// for the cosine term of order h.
    Harmonic(usize, usize),
    /// The target's turn in the flange: a small angle about x, y or z.
    TargetTurn(usize),
    /// Base-to-tracker transform of a session: 0..3 translation, 3..6 small angles.
    Setup(usize, usize),
}

/// Description of one parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamInfo {
    pub kind: Kind,
    pub group: Group,
    pub is_angle: bool,
    pub name: String,
    /// False when the model itself holds the parameter (a Hayati link's d, any beta in DH).
    pub modelled: bool,
    /// Its unit, bound, prior role and priority.
    pub spec: Spec,
}

/// Layout of the full parameter vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    model: ModelKind,
    links: usize,
    sessions: usize,
    params: Vec<ParamInfo>,
    /// The anchor (recording) of every session.
    anchor_of: Vec<usize>,
    /// Index of the anchor of recording 1 (further recordings follow, three each).
    extra_anchor0: usize,
    /// Index in `params` of each link parameter (`links * LINK_PARAMS`).
    link_index: Vec<usize>,
    anchor0: usize,
    tool0: usize,
    offset0: usize,
    gain: usize,
    /// Joints that carry a gravity torque, with the index of their compliance parameter.
    compliance: Vec<(usize, usize)>,
    harmonic0: usize,
    /// The highest harmonic order the layout carries (1 unless `+harmonic:N` asks more).
    harmonic_order: usize,
    /// The nominal links the joint-error regressors are computed from.
    nominal: Vec<Link>,
    measurement: Measurement,
    /// The weights of a tracker's rows.
    sigma: TrackerSigma,
    /// Index of the target's turn angles and of the first session's transform (tracker
    /// measurements only; both `params.len()` for a cable).
    turn0: usize,
    setup0: usize,
    /// The rotation each session's small angles turn from (tracker to base, roughly), and
    /// the one the target's turn starts from: set from the data by the first guess, so
    /// the identified angles stay small and far from any gimbal lock.
    setup_frames: Vec<Matrix3<f64>>,
    target_frame: Matrix3<f64>,
}

const LINK_NAMES: [&str; LINK_PARAMS] = ["alpha", "a", "d", "theta", "beta"];

/// The link parameters of every joint, in order: α, a, d, θ, β, with d or β not modelled
/// (held) as the model kind says.
fn link_params(model: ModelKind, nominal: &[Link]) -> Vec<ParamInfo> {
    let n = nominal.len();
    let mut params = Vec::with_capacity(n * LINK_PARAMS);
    for (i, link) in nominal.iter().enumerate() {
        let hayati = model == ModelKind::Hayati && i + 1 < n && link.alpha.abs() < 1e-9;
        for (k, name) in LINK_NAMES.iter().enumerate() {
            let modelled = match k {
                2 => !hayati,
                4 => hayati,
                _ => true,
            };
            let is_angle = k == 0 || k >= 3;
            params.push(ParamInfo {
                kind: Kind::Link(i, k),
                group: Group::Dh,
                is_angle,
                name: format!("{name}{}", i + 1),
                modelled,
                spec: Spec::link(is_angle),
            });
        }
    }
    params
}

/// For a tracker measurement: holds the cable's own parameters (anchor, offsets, gain),
/// names the tool point the target, and appends the target's turn and each session's
/// transform. Returns their first indices (`params.len()` for a cable).
fn tracker_params(
    params: &mut Vec<ParamInfo>,
    measurement: Measurement,
    sessions: usize,
) -> (usize, usize) {
    if measurement.placement() == Placement::Anchor {
        return (params.len(), params.len());
    }
    for p in params.iter_mut() {
        match p.kind {
            Kind::Anchor(_) | Kind::Offset(_) | Kind::Gain => p.modelled = false,
            Kind::Tool(k) => {
                p.name = format!("target_{}", ["x", "y", "z"][k]);
                p.spec = Spec::target(false);
            }
            _ => {}
        }
    }
    let entry = |kind, group, is_angle, name: String, modelled, spec| ParamInfo {
        kind,
        group,
        is_angle,
        name,
        modelled,
        spec,
    };
    let turn0 = params.len();
    for (k, axis) in ["rx", "ry", "rz"].iter().enumerate() {
        let pose = measurement.reads_turn();
        params.push(entry(
            Kind::TargetTurn(k),
            Group::Tool,
            true,
            format!("target_{axis}"),
            pose,
            Spec::target(true),
        ));
    }
    let setup0 = params.len();
    for s in 0..sessions {
        for (k, axis) in ["x", "y", "z", "rx", "ry", "rz"].iter().enumerate() {
            let name = format!("setup_s{s}_{axis}");
            let spec = Spec::setup(k >= 3);
            params.push(entry(
                Kind::Setup(s, k),
                Group::Setup,
                k >= 3,
                name,
                true,
                spec,
            ));
        }
    }
    (turn0, setup0)
}

/// Joint `i`'s harmonic parameters of orders 1..=`order`: `q{i}_sin`, `q{i}_cos` for the
/// first, `q{i}_sin{h}`, `q{i}_cos{h}` for order h.
fn harmonic_params(i: usize, order: usize) -> impl Iterator<Item = ParamInfo> {
    (1..=order).flat_map(move |h| {
        let suffix = if h == 1 { String::new() } else { h.to_string() };
        ["sin", "cos"]
            .into_iter()
            .enumerate()
            .map(move |(k, name)| ParamInfo {
                kind: Kind::Harmonic(i, 2 * (h - 1) + k),
                group: Group::Harmonic(u8::try_from(h).unwrap_or(u8::MAX)),
                is_angle: true,
                name: format!("q{}_{name}{suffix}", i + 1),
                modelled: true,
                spec: Spec::harmonic(h),
            })
    })
}

/// The anchors of recordings 1 and up (`p0_r{r}_x/y/z`) for sessions of the recordings
/// `anchor_of`.
fn extra_anchors(anchor_of: &[usize]) -> Vec<ParamInfo> {
    let recordings = anchor_of.iter().max().map_or(1, |m| m + 1);
    (1..recordings)
        .flat_map(|r| {
            ["x", "y", "z"]
                .iter()
                .enumerate()
                .map(move |(k, axis)| ParamInfo {
                    kind: Kind::Anchor(k),
                    group: Group::P0,
                    is_angle: false,
                    name: format!("p0_r{r}_{axis}"),
                    modelled: true,
                    spec: Spec::anchor(),
                })
        })
        .collect()
}

/// An entry in millimetres (or a plain ratio) that the model uses.
fn plain(kind: Kind, group: Group, name: String, spec: Spec) -> ParamInfo {
    ParamInfo {
        kind,
        group,
        is_angle: false,
        name,
        modelled: true,
        spec,
    }
}

/// Appends the cable's block: the first anchor, the tool point, one offset per session
/// and the gain. Returns the index of each part's first entry.
fn cable_block(params: &mut Vec<ParamInfo>, sessions: usize) -> [usize; 4] {
    let anchor0 = params.len();
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        let name = format!("p0_{axis}");
        params.push(plain(Kind::Anchor(k), Group::P0, name, Spec::anchor()));
    }
    let tool0 = params.len();
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        let name = format!("tool_{axis}");
        params.push(plain(Kind::Tool(k), Group::Tool, name, Spec::tool()));
    }
    let offset0 = params.len();
    for s in 0..sessions {
        let name = format!("offset_s{s}");
        params.push(plain(Kind::Offset(s), Group::Offsets, name, Spec::offset()));
    }
    let gain = params.len();
    let name = "cable_gain".to_string();
    params.push(plain(Kind::Gain, Group::Gain, name, Spec::gain()));
    [anchor0, tool0, offset0, gain]
}

/// Appends the joint errors' block: a compliance per compliant joint, then every joint's
/// harmonics up to `order`. Returns the compliant joints with their entries' indices, and
/// the index of the first harmonic.
fn joint_error_block(
    params: &mut Vec<ParamInfo>,
    nominal: &[Link],
    order: usize,
) -> (Vec<(usize, usize)>, usize) {
    let compliance = compliant_joints(nominal)
        .into_iter()
        .map(|j| {
            let name = format!("compliance{}", j + 1);
            let spec = Spec::compliance();
            params.push(plain(Kind::Compliance(j), Group::Compliance, name, spec));
            (j, params.len() - 1)
        })
        .collect();
    let harmonic0 = params.len();
    for i in 0..nominal.len() {
        params.extend(harmonic_params(i, order));
    }
    (compliance, harmonic0)
}

impl Layout {
    /// Builds the layout of a cable calibration for a robot with nominal links `nominal`
    /// and `sessions` sessions.
    pub fn new(model: ModelKind, nominal: &[Link], sessions: usize) -> Self {
        Self::for_measurement(model, nominal, sessions, Measurement::default(), 1)
    }

    /// Builds the layout for `measurement`, with joint harmonics up to `harmonic_order`
    /// (at least 1).
    pub fn for_measurement(
        model: ModelKind,
        nominal: &[Link],
        sessions: usize,
        measurement: Measurement,
        harmonic_order: usize,
    ) -> Self {
        Self::for_recordings(model, nominal, sessions, measurement, harmonic_order, &[])
    }

    /// As [`Layout::for_measurement`], with a cable anchor per recording: `recording_of[s]`
    /// is the recording of session `s` (missing: recording 0). Recording 0's anchor is
    /// `p0_x/y/z`; recording r ≥ 1 adds `p0_r{r}_x/y/z` after every other parameter, so a
    /// single recording's layout is the same as without.
    pub fn for_recordings(
        model: ModelKind,
        nominal: &[Link],
        sessions: usize,
        measurement: Measurement,
        harmonic_order: usize,
        recording_of: &[usize],
    ) -> Self {
        let harmonic_order = harmonic_order.max(1);
        let n = nominal.len();
        let mut params = link_params(model, nominal);
        let link_index = (0..params.len()).collect();
        let [anchor0, tool0, offset0, gain] = cable_block(&mut params, sessions);
        if measurement.zero() == Zero::Known {
            // The readings are whole distances: no zero to fit.
            for p in &mut params[offset0..gain] {
                p.modelled = false;
            }
        }
        let (compliance, harmonic0) = joint_error_block(&mut params, nominal, harmonic_order);
        let (turn0, setup0) = tracker_params(&mut params, measurement, sessions);
        let anchor_of: Vec<usize> = (0..sessions)
            .map(|s| recording_of.get(s).copied().unwrap_or(0))
            .collect();
        let extra_anchor0 = params.len();
        params.extend(extra_anchors(&anchor_of));
        Layout {
            anchor_of,
            extra_anchor0,
            model,
            links: n,
            sessions,
            params,
            link_index,
            anchor0,
            tool0,
            offset0,
            gain,
            compliance,
            harmonic0,
            harmonic_order,
            nominal: nominal.to_vec(),
            measurement,
            sigma: TrackerSigma::default(),
            turn0,
            setup0,
            setup_frames: vec![Matrix3::identity(); sessions],
            target_frame: Matrix3::identity(),
        }
    }

    /// The kinematic parametrisation.
    pub fn model(&self) -> ModelKind {
        self.model
    }

    /// The number of links.
    pub fn links(&self) -> usize {
        self.links
    }

    /// The number of sessions.
    pub fn sessions(&self) -> usize {
        self.sessions
    }

    /// Every entry of the parameter vector, in order.
    pub fn params(&self) -> &[ParamInfo] {
        &self.params
    }

    /// What the layout's measurements are.
    pub fn measurement(&self) -> Measurement {
        self.measurement
    }

    /// Index of the target's turn angle `k` (tracker measurements).
    pub fn turn_index(&self, k: usize) -> usize {
        self.turn0 + k
    }

    /// Index of entry `k` (x, y, z, then three angles) of session `s`'s transform.
    pub fn setup_index(&self, s: usize, k: usize) -> usize {
        self.setup0 + 6 * s + k
    }

    /// The rotation session `s`'s small angles turn from.
    pub fn setup_frame(&self, s: usize) -> &Matrix3<f64> {
        &self.setup_frames[s]
    }

    /// The rotation the target's turn angles start from.
    pub fn target_frame(&self) -> &Matrix3<f64> {
        &self.target_frame
    }

    /// Session `s`'s base-to-tracker rotation and translation (mm) at `x` (trackers).
    pub fn setup_transform(&self, x: &[f64], s: usize) -> (Matrix3<f64>, Vector3<f64>) {
        let v = |k| x[self.setup_index(s, k)];
        let turn = super::rotation::small_turn(v(3), v(4), v(5)).0;
        (self.setup_frames[s] * turn, Vector3::new(v(0), v(1), v(2)))
    }

    /// The target's rotation in the flange at `x` (`pose`).
    pub fn target_rotation(&self, x: &[f64]) -> Matrix3<f64> {
        let t = |k| x[self.turn_index(k)];
        self.target_frame * super::rotation::small_turn(t(0), t(1), t(2)).0
    }

    /// The layout with the rotations the small angles turn from (from a first guess of
    /// the data): one per session, and the target's.
    pub fn with_frames(self, setup: Vec<Matrix3<f64>>, target: Matrix3<f64>) -> Layout {
        debug_assert_eq!(setup.len(), self.sessions);
        Layout {
            setup_frames: setup,
            target_frame: target,
            ..self
        }
    }

    /// The layout with the weights of a tracker's rows.
    pub fn with_sigma(self, sigma: TrackerSigma) -> Layout {
        Layout { sigma, ..self }
    }

    /// The weights of a tracker's rows.
    pub fn sigma(&self) -> TrackerSigma {
        self.sigma
    }

    /// The compliant joints (0-based) and the index of each one's compliance parameter.
    pub fn compliance(&self) -> &[(usize, usize)] {
        &self.compliance
    }

    /// Index of the sine (`k` = 2 (h - 1)) or cosine (`k` = 2 (h - 1) + 1) harmonic of
    /// order h of joint `i` (0-based).
    pub fn harmonic_index(&self, i: usize, k: usize) -> usize {
        self.harmonic0 + 2 * self.harmonic_order * i + k
    }

    /// The highest harmonic order of the layout.
    pub fn harmonic_order(&self) -> usize {
        self.harmonic_order
    }

    /// Joint `i`'s amplitudes of orders 2..=N in `x`, degrees (a robot file's
    /// `harmonics_deg`; empty when all of them are zero).
    fn higher_harmonics_deg(&self, x: &[f64], i: usize) -> Vec<[f64; 2]> {
        let h = self.harmonics_of(x, i);
        if h[1..].iter().flatten().all(|&v| v == 0.0) {
            return Vec::new();
        }
        h[1..].iter().map(|a| a.map(f64::to_degrees)).collect()
    }

    /// Joint `i`'s harmonic amplitudes `[sine, cosine]` of orders 1..=N in `x`.
    fn harmonics_of(&self, x: &[f64], i: usize) -> Vec<[f64; 2]> {
        (0..self.harmonic_order)
            .map(|h| {
                let k = 2 * h;
                [
                    x[self.harmonic_index(i, k)],
                    x[self.harmonic_index(i, k + 1)],
                ]
            })
            .collect()
    }

    /// The nominal links the layout was built from.
    pub fn nominal_links(&self) -> &[Link] {
        &self.nominal
    }

    /// Whether any joint-error parameter of `x` is non-zero.
    pub fn has_joint_errors(&self, x: &[f64]) -> bool {
        self.compliance.iter().any(|&(_, c)| x[c] != 0.0)
            || x[self.harmonic0..self.harmonic0 + 2 * self.harmonic_order * self.links]
                .iter()
                .any(|&v| v != 0.0)
    }

    /// The joint errors described by `x`.
    pub fn joint_errors(&self, x: &[f64]) -> JointErrors {
        JointErrors {
            compliance: self.compliance.iter().map(|&(j, c)| (j, x[c])).collect(),
            harmonic: (0..self.links).map(|i| self.harmonics_of(x, i)).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.params.len()
    }

    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    /// Index of link parameter `k` (alpha, a, d, theta, beta) of link `i`.
    pub fn link_param(&self, i: usize, k: usize) -> usize {
        self.link_index[LINK_PARAMS * i + k]
    }

    /// Index of the first recording's anchor.
    pub fn anchor_index(&self) -> usize {
        self.anchor0
    }

    /// How many anchors the layout carries (one per recording).
    pub fn anchors(&self) -> usize {
        self.anchor_of.iter().max().map_or(1, |m| m + 1)
    }

    /// The anchor (recording) of session `s`.
    pub fn anchor_of(&self, s: usize) -> usize {
        self.anchor_of.get(s).copied().unwrap_or(0)
    }

    /// Index of anchor `r`'s x (y and z follow).
    pub fn anchor_index_of(&self, r: usize) -> usize {
        match r {
            0 => self.anchor0,
            r => self.extra_anchor0 + 3 * (r - 1),
        }
    }

    /// Index of the x of the anchor of session `s`.
    pub fn session_anchor_index(&self, s: usize) -> usize {
        self.anchor_index_of(self.anchor_of(s))
    }

    /// Anchor `r`, mm.
    pub fn anchor_at(&self, x: &[f64], r: usize) -> Vector3<f64> {
        let i = self.anchor_index_of(r);
        Vector3::new(x[i], x[i + 1], x[i + 2])
    }

    pub fn tool_index(&self) -> usize {
        self.tool0
    }

    pub fn offset_index(&self, session: usize) -> usize {
        self.offset0 + session
    }

    /// Index of session `s`'s zero when the calibration fits it (not for a known zero, nor
    /// a tracker's, which has none).
    pub fn fitted_offset(&self, session: usize) -> Option<usize> {
        let j = self.offset_index(session);
        self.params[j].modelled.then_some(j)
    }

    /// Index of the cable gain error (dimensionless).
    pub fn gain_index(&self) -> usize {
        self.gain
    }

    /// The links described by a full parameter vector.
    pub fn links_from(&self, x: &[f64], out: &mut Vec<Link>) {
        out.clear();
        for i in 0..self.links {
            let v = |k| x[self.link_param(i, k)];
            out.push(Link {
                alpha: v(0),
                a: v(1),
                d: v(2),
                theta: v(3),
                beta: v(4),
            });
        }
    }

    pub fn anchor(&self, x: &[f64]) -> Vector3<f64> {
        Vector3::new(x[self.anchor0], x[self.anchor0 + 1], x[self.anchor0 + 2])
    }

    pub fn tool(&self, x: &[f64]) -> Vector3<f64> {
        Vector3::new(x[self.tool0], x[self.tool0 + 1], x[self.tool0 + 2])
    }

    /// Full parameter vector from a robot file, an anchor and per-session offsets.
    pub fn vector_from(
        &self,
        robot: &RobotFile,
        anchor: Vector3<f64>,
        offsets: &[f64],
    ) -> Vec<f64> {
        let mut x = vec![0.0; self.len()];
        for (i, j) in robot.joints.iter().enumerate() {
            let r = j.alpha_deg.to_radians();
            x[self.link_param(i, 0)] = r;
            x[self.link_param(i, 1)] = j.a_mm;
            x[self.link_param(i, 2)] = j.d_mm;
            x[self.link_param(i, 3)] = j.theta_deg.to_radians();
            x[self.link_param(i, 4)] = j.beta_deg.to_radians();
        }
        for k in 0..3 {
            for r in 0..self.anchors() {
                x[self.anchor_index_of(r) + k] = anchor[k];
            }
            x[self.tool0 + k] = robot.cable.tool_mm[k];
        }
        for s in 0..self.sessions {
            x[self.offset0 + s] = offsets.get(s).copied().unwrap_or(0.0);
        }
        for &(j, c) in &self.compliance {
            x[c] = robot.joints[j].compliance_mdeg_per_m / self.display_scale(c);
        }
        for (i, j) in robot.joints.iter().enumerate() {
            let orders = j.harmonic_amplitudes_deg().take(self.harmonic_order);
            for (h, amp) in orders.enumerate() {
                x[self.harmonic_index(i, 2 * h)] = amp[0].to_radians();
                x[self.harmonic_index(i, 2 * h + 1)] = amp[1].to_radians();
            }
        }
        x
    }

    /// Robot file carrying the parameters of `x` (joint limits and name from `template`;
    /// for a tracker calibration also the template's cable section).
    pub fn robot_file(&self, x: &[f64], template: &RobotFile, name: &str) -> RobotFile {
        let joints = template
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| JointSpec {
                name: j.name.clone(),
                alpha_deg: x[self.link_param(i, 0)].to_degrees(),
                a_mm: x[self.link_param(i, 1)],
                d_mm: x[self.link_param(i, 2)],
                theta_deg: x[self.link_param(i, 3)].to_degrees(),
                beta_deg: x[self.link_param(i, 4)].to_degrees(),
                min_deg: j.min_deg,
                max_deg: j.max_deg,
                compliance_mdeg_per_m: self
                    .compliance
                    .iter()
                    .find(|c| c.0 == i)
                    .map_or(0.0, |&(_, c)| self.display_value(c, x)),
                harmonic_sin_deg: x[self.harmonic_index(i, 0)].to_degrees(),
                harmonic_cos_deg: x[self.harmonic_index(i, 1)].to_degrees(),
                harmonics_deg: self.higher_harmonics_deg(x, i),
                max_speed_deg_s: j.max_speed_deg_s,
                max_effort_nm: j.max_effort_nm,
            })
            .collect();
        let a = self.anchor(x);
        let t = self.tool(x);
        // A tracker calibration identifies no cable: the template's cell stays as it was.
        let cable = match self.measurement.placement() {
            Placement::Setup => template.cable.clone(),
            Placement::Anchor => CableSpec {
                tool_mm: [t.x, t.y, t.z],
                anchor_mm: Some([a.x, a.y, a.z]),
                offsets_mm: (0..self.sessions).map(|s| x[self.offset0 + s]).collect(),
            },
        };
        RobotFile {
            name: name.to_string(),
            joints,
            cable,
            // The controller still computes its x, y, z with the table it had.
            controller: template.controller_table(),
        }
    }

    /// Value of parameter `j` in display units (degrees, millimetres, ppm, mdeg/m).
    pub fn display_value(&self, j: usize, x: &[f64]) -> f64 {
        self.display_scale(j) * x[j]
    }

    /// Solver units of each parameter `cols` (see [`super::spec::Unit::solver_scale`]).
    pub fn solver_scale(&self, cols: &[usize]) -> Vec<f64> {
        cols.iter()
            .map(|&j| self.params[j].spec.unit.solver_scale())
            .collect()
    }

    /// Internal units per SI unit of each parameter `cols`.
    pub fn si_scale(&self, cols: &[usize]) -> Vec<f64> {
        cols.iter()
            .map(|&j| self.params[j].spec.unit.si_scale())
            .collect()
    }

    /// Display units per internal unit of parameter `j`.
    pub fn display_scale(&self, j: usize) -> f64 {
        self.params[j].spec.unit.display_scale()
    }

    /// Display unit of parameter `j`.
    pub fn unit(&self, j: usize) -> &'static str {
        self.params[j].spec.unit.name()
    }
}

//! The arm half of every measurement model: the flange pose of each point at a parameter
//! vector, with the joint errors on its angles, and the joint errors' Jacobian columns.
//! What the arm is and where its points are never changes within a model; what changes
//! per evaluation is [`ArmAt`].

use crate::calib::params::Layout;
use cablecal_model::joint_error::{for_each_harmonic, gravity_lever, harmonic_error};
use cablecal_model::kinematics::{
    JointTrig, Link, LinkTrig, MAX_LINKS, Pose, flange_pose, flange_pose_trig,
};
use cablecal_model::point::Point;
use nalgebra::Vector3;

/// Compliance per compliant joint, then per joint the (sine, cosine) amplitudes of each
/// harmonic order.
type JointErrorParams = (Vec<f64>, Vec<Vec<[f64; 2]>>);

/// The points of a data set as the arm sees them.
#[derive(Debug, Clone)]
pub(super) struct Arm<'a> {
    pub(super) layout: &'a Layout,
    pub(super) points: &'a [Point],
    /// Per-point additive position correction (xyz-anchored variant), or empty.
    anchoring: Vec<Vector3<f64>>,
    /// Cosine and sine of every joint angle, `joints` per point.
    trig: Vec<JointTrig>,
    joints: usize,
    /// Gravity lever arm (m) of every compliant joint, `layout.compliance().len()` per point.
    levers: Vec<f64>,
}

/// The arm at one parameter vector: link trigonometry, tool point and joint errors.
pub(super) struct ArmAt {
    pub(super) links: [LinkTrig; MAX_LINKS],
    pub(super) n_links: usize,
    pub(super) tool: Vector3<f64>,
    /// The joint errors' parameters, when any is non-zero.
    joint_errors: Option<JointErrorParams>,
}

impl ArmAt {
    /// The links in use.
    pub(super) fn links(&self) -> &[LinkTrig] {
        &self.links[..self.n_links]
    }
}

fn joint_trig_of(points: &[Point]) -> (Vec<JointTrig>, usize) {
    let joints = points.first().map_or(0, |p| p.q.len());
    let trig = points
        .iter()
        .flat_map(|p| p.q.iter().map(|v| (v.cos(), v.sin())))
        .collect();
    (trig, joints)
}

fn levers_of(layout: &Layout, points: &[Point]) -> Vec<f64> {
    let nominal = layout.nominal_links();
    points
        .iter()
        .flat_map(|p| {
            layout
                .compliance()
                .iter()
                .map(|&(j, _)| gravity_lever(nominal, &p.q, j))
        })
        .collect()
}

impl<'a> Arm<'a> {
    pub(super) fn new(
        layout: &'a Layout,
        points: &'a [Point],
        anchoring: Vec<Vector3<f64>>,
    ) -> Self {
        let (trig, joints) = joint_trig_of(points);
        Arm {
            layout,
            points,
            anchoring,
            trig,
            joints,
            levers: levers_of(layout, points),
        }
    }

    /// The xyz-anchored corrections: the recorded x, y, z minus the `controller`'s flange
    /// position at each point.
    pub(super) fn anchoring(points: &[Point], controller: &[Link]) -> Vec<Vector3<f64>> {
        points
            .iter()
            .map(|p| {
                let xyz = p.xyz.unwrap_or([0.0; 3]);
                Vector3::new(xyz[0], xyz[1], xyz[2]) - flange_pose(controller, &p.q).origin
            })
            .collect()
    }

    /// The arm at `x`.
    pub(super) fn at(&self, x: &[f64]) -> ArmAt {
        let (links, n_links) = self.link_trig(x);
        ArmAt {
            links,
            n_links,
            tool: self.layout.tool(x),
            joint_errors: self.joint_error_params(x),
        }
    }

    /// The position correction of point `i` (zero unless xyz-anchored).
    pub(super) fn correction(&self, i: usize) -> Vector3<f64> {
        self.anchoring
            .get(i)
            .copied()
            .unwrap_or_else(Vector3::zeros)
    }

    fn point_trig(&self, i: usize) -> &[JointTrig] {
        &self.trig[i * self.joints..(i + 1) * self.joints]
    }

    fn point_levers(&self, i: usize) -> &[f64] {
        let n = self.layout.compliance().len();
        &self.levers[i * n..(i + 1) * n]
    }

    /// Trigonometry of the link angles of point `i`: the recorded joints plus the joint
    /// errors of `e`, if any.
    pub(super) fn link_angle_trig(&self, e: &ArmAt, i: usize) -> [JointTrig; MAX_LINKS] {
        let mut out = [(1.0, 0.0); MAX_LINKS];
        let recorded = self.point_trig(i);
        let n = recorded.len().min(MAX_LINKS);
        out[..n].copy_from_slice(&recorded[..n]);
        let Some((compliance, harmonic)) = &e.joint_errors else {
            return out;
        };
        let mut dq = [0.0; MAX_LINKS];
        for ((&(j, _), c), lever) in self
            .layout
            .compliance()
            .iter()
            .zip(compliance)
            .zip(self.point_levers(i))
        {
            dq[j] += c * lever;
        }
        for (k, (h, &(cq, sq))) in harmonic.iter().zip(recorded).enumerate().take(n) {
            dq[k] += harmonic_error(h, (sq, cq));
        }
        for k in 0..n {
            let (s, c) = (self.points[i].q[k] + dq[k]).sin_cos();
            out[k] = (c, s);
        }
        out
    }

    /// The flange pose of point `i`.
    pub(super) fn flange(&self, e: &ArmAt, i: usize) -> Pose {
        let trig = self.link_angle_trig(e, i);
        flange_pose_trig(e.links(), &trig[..e.n_links])
    }

    fn link_trig(&self, x: &[f64]) -> ([LinkTrig; MAX_LINKS], usize) {
        let layout = self.layout;
        let n = layout.links().min(MAX_LINKS);
        let mut out = [LinkTrig::default(); MAX_LINKS];
        for (l, t) in out.iter_mut().enumerate().take(n) {
            let v = |k| x[layout.link_param(l, k)];
            *t = LinkTrig::of(&Link {
                alpha: v(0),
                a: v(1),
                d: v(2),
                theta: v(3),
                beta: v(4),
            });
        }
        (out, n)
    }

    fn joint_error_params(&self, x: &[f64]) -> Option<JointErrorParams> {
        let layout = self.layout;
        if !layout.has_joint_errors(x) {
            return None;
        }
        let e = layout.joint_errors(x);
        Some((e.compliance.iter().map(|c| c.1).collect(), e.harmonic))
    }

    /// The joint-error columns from the θ columns already in `grad` (one entry, or one
    /// array of rows, per parameter).
    pub(super) fn joint_error_gradient<T: Scaled>(&self, i: usize, grad: &mut [T]) {
        let layout = self.layout;
        for (&(j, c), lever) in layout.compliance().iter().zip(self.point_levers(i)) {
            grad[c] = grad[layout.link_param(j, 3)].times(*lever);
        }
        for (k, &(cq, sq)) in self.point_trig(i).iter().enumerate().take(layout.links()) {
            let d_theta = grad[layout.link_param(k, 3)];
            for_each_harmonic(layout.harmonic_order(), (sq, cq), |h, s, c| {
                grad[layout.harmonic_index(k, 2 * h)] = d_theta.times(s);
                grad[layout.harmonic_index(k, 2 * h + 1)] = d_theta.times(c);
            });
        }
    }
}

/// A gradient entry that can be scaled: one row's value, or the rows of a point (the
/// first row given, the others zero).
pub(super) trait Scaled: Copy {
    fn times(self, k: f64) -> Self;
    /// The entry of a point whose only row has derivative `v`.
    fn first_row(v: f64) -> Self;
}

impl Scaled for f64 {
    fn times(self, k: f64) -> Self {
        self * k
    }
    fn first_row(v: f64) -> Self {
        v
    }
}

impl Scaled for [f64; 6] {
    fn times(self, k: f64) -> Self {
        self.map(|v| v * k)
    }
    fn first_row(v: f64) -> Self {
        [v, 0.0, 0.0, 0.0, 0.0, 0.0]
    }
}

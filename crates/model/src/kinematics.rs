//! Forward kinematics of a serial chain in standard DH (paper, equations 1–2), with the
//! optional Hayati rotation, and the analytic derivative of the flange point with respect
//! to every link parameter.
//!
//! Link i maps frame i-1 to frame i by `Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i) Ry(beta_i)`;
//! beta is zero except in the Hayati variant. Angles in radians, lengths in millimetres.

use nalgebra::{Matrix3, Vector3};

/// Geometry of one link in internal units (radians, millimetres).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Link {
    pub alpha: f64,
    pub a: f64,
    pub d: f64,
    pub theta: f64,
    pub beta: f64,
}

impl Link {
    /// A link from the robot file's units: angles in degrees, lengths in millimetres.
    pub fn of_degrees(alpha_deg: f64, a_mm: f64, d_mm: f64, theta_deg: f64, beta_deg: f64) -> Self {
        Link {
            alpha: alpha_deg.to_radians(),
            a: a_mm,
            d: d_mm,
            theta: theta_deg.to_radians(),
            beta: beta_deg.to_radians(),
        }
    }
}

/// Number of parameters of one link in the derivative output (alpha, a, d, theta, beta).
pub const LINK_PARAMS: usize = 5;

/// Flange pose: rotation and origin of the last frame in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub rotation: Matrix3<f64>,
    pub origin: Vector3<f64>,
}

impl Pose {
    /// Maps a point given in the flange frame to the base frame.
    pub fn transform(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.origin
    }
}

/// Link geometry with its sines and cosines taken once per parameter vector.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinkTrig {
    pub a: f64,
    pub d: f64,
    pub cos_theta: f64,
    pub sin_theta: f64,
    pub cos_alpha: f64,
    pub sin_alpha: f64,
    pub cos_beta: f64,
    pub sin_beta: f64,
    pub has_beta: bool,
}

impl LinkTrig {
    pub fn of(link: &Link) -> Self {
        let (sin_theta, cos_theta) = link.theta.sin_cos();
        let (sin_alpha, cos_alpha) = link.alpha.sin_cos();
        let (sin_beta, cos_beta) = link.beta.sin_cos();
        LinkTrig {
            a: link.a,
            d: link.d,
            cos_theta,
            sin_theta,
            cos_alpha,
            sin_alpha,
            cos_beta,
            sin_beta,
            has_beta: link.beta != 0.0,
        }
    }
}

/// Cosine and sine of one joint angle (taken once per measurement point).
pub type JointTrig = (f64, f64);

/// Cosines and sines of joint angles.
pub fn joint_trig(q: &[f64]) -> Vec<JointTrig> {
    q.iter().map(|v| (v.cos(), v.sin())).collect()
}

/// A frame as its three axis columns and origin; rotations about its own axes act on two
/// columns only.
#[derive(Clone, Copy)]
struct Frame {
    x: Vector3<f64>,
    y: Vector3<f64>,
    z: Vector3<f64>,
    o: Vector3<f64>,
}

impl Frame {
    fn identity() -> Self {
        Frame {
            x: Vector3::x(),
            y: Vector3::y(),
            z: Vector3::z(),
            o: Vector3::zeros(),
        }
    }

    fn rotate_z(&mut self, c: f64, s: f64) {
        let (x, y) = (self.x, self.y);
        self.x = x * c + y * s;
        self.y = y * c - x * s;
    }

    fn rotate_x(&mut self, c: f64, s: f64) {
        let (y, z) = (self.y, self.z);
        self.y = y * c + z * s;
        self.z = z * c - y * s;
    }

    fn rotate_y(&mut self, c: f64, s: f64) {
        let (x, z) = (self.x, self.z);
        self.x = x * c - z * s;
        self.z = z * c + x * s;
    }

    /// Applies one link: `Rz(theta + q) Tz(d) Tx(a) Rx(alpha) Ry(beta)`.
    fn apply(&mut self, l: &LinkTrig, (cq, sq): JointTrig) -> (Vector3<f64>, Vector3<f64>) {
        let c = l.cos_theta * cq - l.sin_theta * sq;
        let s = l.sin_theta * cq + l.cos_theta * sq;
        self.o += self.z * l.d;
        self.rotate_z(c, s);
        let x_mid = self.x;
        self.o += self.x * l.a;
        self.rotate_x(l.cos_alpha, l.sin_alpha);
        let y_mid = self.y;
        if l.has_beta {
            self.rotate_y(l.cos_beta, l.sin_beta);
        }
        (x_mid, y_mid)
    }

    fn pose(&self) -> Pose {
        Pose {
            rotation: Matrix3::from_columns(&[self.x, self.y, self.z]),
            origin: self.o,
        }
    }
}

/// Per-link axes remembered by the forward pass for the derivative pass.
#[derive(Clone, Copy)]
struct LinkFrames {
    z_prev: Vector3<f64>,
    o_prev: Vector3<f64>,
    x_mid: Vector3<f64>,
    y_mid: Vector3<f64>,
    origin: Vector3<f64>,
}

/// Flange pose for joint angles `q` (radians).
pub fn flange_pose(links: &[Link], q: &[f64]) -> Pose {
    let trig: Vec<LinkTrig> = links.iter().map(LinkTrig::of).collect();
    flange_pose_trig(&trig, &joint_trig(q))
}

/// Flange pose from precomputed link and joint trigonometry.
pub fn flange_pose_trig(links: &[LinkTrig], q: &[JointTrig]) -> Pose {
    let mut f = Frame::identity();
    for (l, &jq) in links.iter().zip(q) {
        f.apply(l, jq);
    }
    f.pose()
}

/// Position of `tool` (flange frame) and its derivative with respect to every link
/// parameter, written to `d_point[LINK_PARAMS * i + k]` for link i and parameter k in the
/// order alpha, a, d, theta, beta. Returns the pose of the flange as well.
pub fn tool_point_with_derivatives(
    links: &[Link],
    q: &[f64],
    tool: &Vector3<f64>,
    d_point: &mut [Vector3<f64>],
) -> (Vector3<f64>, Pose) {
    let trig: Vec<LinkTrig> = links.iter().map(LinkTrig::of).collect();
    tool_point_with_derivatives_trig(&trig, &joint_trig(q), tool, d_point)
}

/// As [`tool_point_with_derivatives`], from precomputed trigonometry.
pub fn tool_point_with_derivatives_trig(
    links: &[LinkTrig],
    q: &[JointTrig],
    tool: &Vector3<f64>,
    d_point: &mut [Vector3<f64>],
) -> (Vector3<f64>, Pose) {
    tool_derivatives(links, q, tool, d_point, None)
}

/// As [`tool_point_with_derivatives_trig`], with the rotation axis (base frame) of every
/// link parameter in `d_axis`, in the same order: a change `dp` of parameter k turns the
/// flange by `d_axis[k] * dp` radians (zero for the lengths a and d). With it, the
/// derivative of the flange rotation R is `[d_axis[k]]x R`.
pub fn tool_pose_with_derivatives_trig(
    links: &[LinkTrig],
    q: &[JointTrig],
    tool: &Vector3<f64>,
    d_point: &mut [Vector3<f64>],
    d_axis: &mut [Vector3<f64>],
) -> (Vector3<f64>, Pose) {
    tool_derivatives(links, q, tool, d_point, Some(d_axis))
}

fn tool_derivatives(
    links: &[LinkTrig],
    q: &[JointTrig],
    tool: &Vector3<f64>,
    d_point: &mut [Vector3<f64>],
    mut d_axis: Option<&mut [Vector3<f64>]>,
) -> (Vector3<f64>, Pose) {
    let n = links.len().min(MAX_LINKS);
    debug_assert!(d_point.len() >= LINK_PARAMS * n);
    let zero = Vector3::zeros();
    let mut frames = [LinkFrames {
        z_prev: zero,
        o_prev: zero,
        x_mid: zero,
        y_mid: zero,
        origin: zero,
    }; MAX_LINKS];
    let mut f = Frame::identity();
    for (i, (l, &jq)) in links.iter().zip(q).take(n).enumerate() {
        let (z_prev, o_prev) = (f.z, f.o);
        let (x_mid, y_mid) = f.apply(l, jq);
        frames[i] = LinkFrames {
            z_prev,
            o_prev,
            x_mid,
            y_mid,
            origin: f.o,
        };
    }
    let pose = f.pose();
    let p = pose.transform(tool);
    for (i, fr) in frames.iter().take(n).enumerate() {
        let base = LINK_PARAMS * i;
        let lever = p - fr.origin;
        d_point[base] = fr.x_mid.cross(&lever);
        d_point[base + 1] = fr.x_mid;
        d_point[base + 2] = fr.z_prev;
        d_point[base + 3] = fr.z_prev.cross(&(p - fr.o_prev));
        d_point[base + 4] = fr.y_mid.cross(&lever);
        if let Some(axes) = d_axis.as_deref_mut() {
            axes[base] = fr.x_mid;
            axes[base + 1] = zero;
            axes[base + 2] = zero;
            axes[base + 3] = fr.z_prev;
            axes[base + 4] = fr.y_mid;
        }
    }
    (p, pose)
}

/// Axis and origin of every joint (the z axis and origin of frame i-1 for joint i), then
/// the origin of every frame after it (frame i for link i), in the base frame at `q`.
pub fn joint_frames(links: &[Link], q: &[f64]) -> Vec<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> {
    let mut f = Frame::identity();
    links
        .iter()
        .zip(joint_trig(q))
        .map(|(l, jq)| {
            let (axis, origin) = (f.z, f.o);
            f.apply(&LinkTrig::of(l), jq);
            (axis, origin, f.o)
        })
        .collect()
}

/// Longest chain the derivative pass supports.
pub const MAX_LINKS: usize = 16;

/// Links of a robot file in internal units.
pub fn links_of(robot: &crate::robot::RobotFile) -> Vec<Link> {
    robot
        .joints
        .iter()
        .map(|j| Link::of_degrees(j.alpha_deg, j.a_mm, j.d_mm, j.theta_deg, j.beta_deg))
        .collect()
}

/// The links the robot's controller computes its own flange position with (see
/// [`crate::robot::RobotFile::controller_table`]).
pub fn controller_links_of(robot: &crate::robot::RobotFile) -> Vec<Link> {
    robot
        .controller_table()
        .iter()
        .map(|j| Link::of_degrees(j.alpha_deg, j.a_mm, j.d_mm, j.theta_deg, j.beta_deg))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn irb120() -> Vec<Link> {
        let deg = std::f64::consts::PI / 180.0;
        [
            (-90.0, 0.0, 290.0, 0.0),
            (0.0, 270.0, 0.0, -90.0),
            (-90.0, 70.0, 0.0, 0.0),
            (90.0, 0.0, 302.0, 0.0),
            (-90.0, 0.0, 0.0, 0.0),
            (0.0, 0.0, 72.0, 0.0),
        ]
        .iter()
        .map(|&(al, a, d, th)| Link {
            alpha: al * deg,
            a,
            d,
            theta: th * deg,
            beta: 0.0,
        })
        .collect()
    }

    #[test]
    fn rotation_axes_match_finite_differences_of_the_flange_rotation() {
        let mut links = irb120();
        links[1].beta = 0.01;
        let q = [0.3, -0.4, 0.5, 0.7, -0.6, 0.2];
        let trig = joint_trig(&q);
        let lt: Vec<LinkTrig> = links.iter().map(LinkTrig::of).collect();
        let mut dp = [Vector3::zeros(); LINK_PARAMS * 6];
        let mut da = [Vector3::zeros(); LINK_PARAMS * 6];
        let (_, pose) =
            tool_pose_with_derivatives_trig(&lt, &trig, &Vector3::zeros(), &mut dp, &mut da);
        for i in 0..6 {
            for k in 0..LINK_PARAMS {
                let shifted = |h: f64| {
                    let mut l = links.clone();
                    let link = &mut l[i];
                    match k {
                        0 => link.alpha += h,
                        1 => link.a += h,
                        2 => link.d += h,
                        3 => link.theta += h,
                        _ => link.beta += h,
                    }
                    flange_pose(&l, &q).rotation
                };
                let h = 1e-7;
                let fd = (shifted(h) - shifted(-h)) / (2.0 * h);
                let w = da[LINK_PARAMS * i + k];
                let analytic = w.cross_matrix() * pose.rotation;
                assert!((fd - analytic).norm() < 1e-6, "link {i} param {k}");
            }
        }
    }

    #[test]
    fn zero_pose_matches_hand_computation() {
        // ABB's home position of the IRB 120: tool0 at x = d4 + d6 = 374 mm,
        // z = d1 + a2 + a3 = 630 mm, flange pointing along base x.
        let pose = flange_pose(&irb120(), &[0.0; 6]);
        let o = pose.origin;
        assert!((o - Vector3::new(374.0, 0.0, 630.0)).norm() < 1e-9, "{o}");
        assert!((pose.rotation.column(2) - Vector3::x()).norm() < 1e-9);
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let base = irb120();
        let q = [0.3, -0.4, 0.5, 0.7, -0.9, 1.1];
        let tool = Vector3::new(3.0, -2.0, 15.0);
        let mut links = base.clone();
        links[1].beta = 0.01;
        let mut d = vec![Vector3::zeros(); LINK_PARAMS * 6];
        let (p, _) = tool_point_with_derivatives(&links, &q, &tool, &mut d);
        let h = 1e-6;
        for i in 0..6 {
            for k in 0..LINK_PARAMS {
                let mut plus = links.clone();
                let mut minus = links.clone();
                fn field(l: &mut Link, k: usize) -> &mut f64 {
                    match k {
                        0 => &mut l.alpha,
                        1 => &mut l.a,
                        2 => &mut l.d,
                        3 => &mut l.theta,
                        _ => &mut l.beta,
                    }
                }
                *field(&mut plus[i], k) += h;
                *field(&mut minus[i], k) -= h;
                let fp = flange_pose(&plus, &q).transform(&tool);
                let fm = flange_pose(&minus, &q).transform(&tool);
                let fd = (fp - fm) / (2.0 * h);
                let err = (fd - d[LINK_PARAMS * i + k]).norm();
                assert!(
                    err < 1e-5,
                    "link {i} param {k}: fd {fd} analytic {}",
                    d[5 * i + k]
                );
            }
        }
        assert!((p - flange_pose(&links, &q).transform(&tool)).norm() < 1e-12);
    }
}

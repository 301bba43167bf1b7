//! The cable: a drawstring's length from a fixed anchor to the tool point on the flange.
//!
//! For point i in session s: `r_i = (1 + g) |T(q_i + Δq_i) * tool + a_i - P0| + c_s - L_i`,
//! where g is the sensor's gain error (held at zero unless freed), `Δq_i` the joint errors
//! of [`cablecal_model::joint_error`] (zero unless their parameters are freed), and `a_i` is
//! zero except in the xyz-anchored variant, where it is the controller's flange position
//! minus the nominal model's (so the model becomes "controller FK + correction"). Each
//! recording has its anchor; each session its offset.

use super::arm::{Arm, Scaled};
use super::observation::{Dirs, Observation, PointAt, Rows};
use cablecal_model::kinematics::{LINK_PARAMS, MAX_LINKS, tool_point_with_derivatives_trig};
use cablecal_model::point::Point;
use nalgebra::Vector3;

/// The cable measurement: one row per point.
#[derive(Debug, Clone)]
pub(super) struct Cable;

/// The anchors and gain of one parameter vector.
pub(super) struct CableAt {
    /// The anchor of every recording.
    anchors: Vec<Vector3<f64>>,
    gain: f64,
}

type At<'m, 'a> = PointAt<'m, 'a, CableAt>;

/// Cable vector (attachment minus anchor) of the point, with an extra position offset.
fn cable(p: &At<'_, '_>, extra: Vector3<f64>) -> Vector3<f64> {
    let arm = p.arm;
    arm.flange(p.e, p.i).transform(&p.e.tool) + arm.correction(p.i) + extra
        - p.at.anchors[arm.layout.anchor_of(arm.points[p.i].session)]
}

/// The point's residual given its cable vector.
fn residual_of_cable(p: &At<'_, '_>, cable: &Vector3<f64>) -> f64 {
    let point = &p.arm.points[p.i];
    p.at.gain * cable.norm() + p.x[p.arm.layout.offset_index(point.session)] - measured(point)
}

/// The point's measured length: NaN, so that no fit can use it, for a reading that is no
/// length (the pipeline refuses such a point before it builds a cable model).
fn measured(point: &Point) -> f64 {
    point.length().unwrap_or(f64::NAN)
}

fn one_row(v: f64) -> Rows {
    [v, 0.0, 0.0, 0.0, 0.0, 0.0]
}

/// The point's residual and its gradient in `grad`, as one value or one row's column per
/// parameter.
fn gradient_into<T: Scaled>(p: &At<'_, '_>, grad: &mut [T]) -> f64 {
    let (arm, x, i) = (p.arm, p.x, p.i);
    let layout = arm.layout;
    let n_links = p.e.n_links;
    let point = &arm.points[i];
    let tool = layout.tool(x);
    let mut d_point = [Vector3::zeros(); LINK_PARAMS * MAX_LINKS];
    let trig = arm.link_angle_trig(p.e, i);
    let (pos, pose) =
        tool_point_with_derivatives_trig(p.e.links(), &trig[..n_links], &tool, &mut d_point);
    let a0 = layout.session_anchor_index(point.session);
    let diff = pos + arm.correction(i) - Vector3::new(x[a0], x[a0 + 1], x[a0 + 2]);
    let dist = diff.norm();
    let gain = 1.0 + x[layout.gain_index()];
    let u = if dist > 0.0 {
        diff * (gain / dist)
    } else {
        Vector3::zeros()
    };
    grad.iter_mut().for_each(|g| *g = T::first_row(0.0));
    for l in 0..n_links {
        for k in 0..LINK_PARAMS {
            grad[layout.link_param(l, k)] = T::first_row(u.dot(&d_point[LINK_PARAMS * l + k]));
        }
    }
    let t0 = layout.tool_index();
    let ut = pose.rotation.transpose() * u;
    for k in 0..3 {
        grad[a0 + k] = T::first_row(-u[k]);
        grad[t0 + k] = T::first_row(ut[k]);
    }
    let oi = layout.offset_index(point.session);
    grad[oi] = T::first_row(1.0);
    grad[layout.gain_index()] = T::first_row(dist);
    arm.joint_error_gradient(i, grad);
    gain * dist + x[oi] - measured(point)
}

impl Observation for Cable {
    type At = CableAt;

    fn rows(&self) -> usize {
        1
    }

    fn at(&self, arm: &Arm<'_>, x: &[f64]) -> CableAt {
        let layout = arm.layout;
        CableAt {
            anchors: (0..layout.anchors())
                .map(|r| layout.anchor_at(x, r))
                .collect(),
            gain: 1.0 + x[layout.gain_index()],
        }
    }

    fn point_rows(&self, p: &At<'_, '_>) -> Rows {
        one_row(residual_of_cable(p, &cable(p, Vector3::zeros())))
    }

    /// The unit vector from the anchor to the attachment times the gain.
    fn point_directions(&self, p: &At<'_, '_>, extra: Vector3<f64>) -> (Rows, Dirs) {
        let cable = cable(p, extra);
        let dist = cable.norm();
        let mut dirs = [Vector3::zeros(); 6];
        if dist > 0.0 {
            dirs[0] = cable * (p.at.gain / dist);
        }
        (one_row(residual_of_cable(p, &cable)), dirs)
    }

    fn point_gradient(&self, p: &At<'_, '_>, grad: &mut [Rows]) -> Rows {
        one_row(gradient_into(p, grad))
    }

    fn row_gradient(&self, p: &At<'_, '_>, _row: usize, grad: &mut [f64]) -> f64 {
        gradient_into(p, grad)
    }
}

//! Small turns from a fixed rotation, `E(a, b, c) = Rz(c) Ry(b) Rx(a)`, with their
//! derivatives: how the layout turns a setup or a target by its angle parameters, and what
//! the tracker rows differentiate. Plain maths, below both.

use nalgebra::{Matrix3, Vector3};

/// `Rz(c) Ry(b) Rx(a)` and its derivatives with respect to a, b and c.
pub fn small_turn(a: f64, b: f64, c: f64) -> (Matrix3<f64>, [Matrix3<f64>; 3]) {
    let (rx, ry, rz) = (rot(0, a), rot(1, b), rot(2, c));
    let (dx, dy, dz) = (d_rot(0, a), d_rot(1, b), d_rot(2, c));
    (rz * ry * rx, [rz * ry * dx, rz * dy * rx, dz * ry * rx])
}

/// Rotation about axis `k` by `angle`.
fn rot(k: usize, angle: f64) -> Matrix3<f64> {
    nalgebra::Rotation3::from_axis_angle(&Vector3::ith_axis(k), angle).into_inner()
}

/// Derivative of [`rot`] with respect to its angle.
fn d_rot(k: usize, angle: f64) -> Matrix3<f64> {
    Vector3::ith(k, 1.0).cross_matrix() * rot(k, angle)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_turn_derivatives_match_finite_differences() {
        let (a, b, c) = (0.3, -0.2, 0.7);
        let (_, d) = small_turn(a, b, c);
        let h = 1e-7;
        let fd = [
            (small_turn(a + h, b, c).0 - small_turn(a - h, b, c).0) / (2.0 * h),
            (small_turn(a, b + h, c).0 - small_turn(a, b - h, c).0) / (2.0 * h),
            (small_turn(a, b, c + h).0 - small_turn(a, b, c - h).0) / (2.0 * h),
        ];
        for k in 0..3 {
            assert!((fd[k] - d[k]).norm() < 1e-7, "{k}");
        }
    }
}

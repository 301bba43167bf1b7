//! A closed-form first guess of the cable anchor P0 by linear trilateration, so that the
//! nonlinear fits start inside the right basin without any configured guess.

use nalgebra::{Matrix4, Vector3, Vector4};

/// Least-squares anchor from flange positions `p` and cable lengths `l` (mm), from
/// `|p - P0|^2 = l^2` linearised as `2 p.P0 - |P0|^2 = |p|^2 - l^2` with `|P0|^2` treated as a
/// fourth unknown. `None` when the positions do not span space (fewer than 4 or coplanar).
pub fn trilaterate(p: &[Vector3<f64>], l: &[f64]) -> Option<Vector3<f64>> {
    if p.len() < 4 {
        return None;
    }
    let mut ata = Matrix4::zeros();
    let mut atb = Vector4::zeros();
    // Centre the positions for conditioning; the anchor is shifted back at the end.
    let c = p.iter().sum::<Vector3<f64>>() / p.len() as f64;
    for (pi, &li) in p.iter().zip(l) {
        let q = pi - c;
        let row = Vector4::new(2.0 * q.x, 2.0 * q.y, 2.0 * q.z, -1.0);
        let rhs = q.norm_squared() - li * li;
        ata += row * row.transpose();
        atb += row * rhs;
    }
    let sol = ata.try_inverse()? * atb;
    let anchor = Vector3::new(sol[0], sol[1], sol[2]) + c;
    anchor.iter().all(|v| v.is_finite()).then_some(anchor)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_an_exact_anchor() {
        let anchor = Vector3::new(240.0, -450.0, 20.0);
        let p: Vec<Vector3<f64>> = (0..20)
            .map(|i| {
                let t = i as f64;
                Vector3::new(
                    300.0 * (0.7 * t).sin(),
                    200.0 * (1.3 * t).cos(),
                    400.0 + 50.0 * (0.4 * t).sin(),
                )
            })
            .collect();
        let l: Vec<f64> = p.iter().map(|q| (q - anchor).norm()).collect();
        let got = trilaterate(&p, &l).unwrap();
        assert!((got - anchor).norm() < 1e-6, "{got}");
        assert!(trilaterate(&p[..3], &l[..3]).is_none());
    }
}

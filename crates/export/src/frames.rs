//! The URDF chain (`urdf`) as named transforms at given joints: what a `/tf` message of
//! the arm holds, for any frame prefix.

use crate::urdf::{chain_origins, turned};
use cablecal_model::kinematics::Link;
use nalgebra::{Matrix4, Rotation3, UnitQuaternion};

/// One edge of the frame tree: `child` at `transform` (mm) in `parent`.
#[derive(Debug, Clone, PartialEq)]
pub struct Edge {
    pub parent: String,
    pub child: String,
    pub transform: Matrix4<f64>,
}

/// `base → prefix link_1 → … → prefix link_N → prefix flange` at joints `q` (rad), the
/// link frames named as the URDF names them, each after `prefix`.
pub fn chain_edges(links: &[Link], q: &[f64], base: &str, prefix: &str) -> Vec<Edge> {
    let (origins, flange) = chain_origins(links);
    let mut edges = Vec::with_capacity(origins.len() + 1);
    let mut parent = base.to_string();
    for (i, (o, q)) in origins.iter().zip(q).enumerate() {
        let child = format!("{prefix}link_{}", i + 1);
        edges.push(Edge {
            parent: parent.clone(),
            child: child.clone(),
            transform: turned(o, *q),
        });
        parent = child;
    }
    edges.push(Edge {
        parent,
        child: format!("{prefix}flange"),
        transform: flange,
    });
    edges
}

/// The translation (mm) and the rotation as a unit quaternion `[x, y, z, w]` of `t`.
pub fn translation_quaternion(t: &Matrix4<f64>) -> ([f64; 3], [f64; 4]) {
    let r = Rotation3::from_matrix_unchecked(t.fixed_view::<3, 3>(0, 0).into_owned());
    let q = UnitQuaternion::from_rotation_matrix(&r);
    ([t[(0, 3)], t[(1, 3)], t[(2, 3)]], [q.i, q.j, q.k, q.w])
}

/// The origins in `base` of every frame of [`chain_edges`], in order (mm): the arm drawn
/// as a line through its joints.
pub fn joint_positions(edges: &[Edge]) -> Vec<[f64; 3]> {
    let mut t = Matrix4::identity();
    edges
        .iter()
        .map(|e| {
            t *= e.transform;
            [t[(0, 3)], t[(1, 3)], t[(2, 3)]]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_model::kinematics::{flange_pose, links_of};
    use cablecal_model::robot::{IRB120_NOMINAL, RobotFile};

    #[test]
    fn the_edges_chain_to_the_forward_kinematics() {
        let robot = RobotFile::parse(IRB120_NOMINAL, "n").unwrap();
        let links = links_of(&robot);
        let q = [0.3, -0.5, 0.7, 1.1, -0.4, 2.0];
        let edges = chain_edges(&links, &q, "base", "calibrated/");
        assert_eq!(edges[0].parent, "base");
        assert_eq!(edges[6].child, "calibrated/flange");
        let last = *joint_positions(&edges).last().unwrap();
        let fk = flange_pose(&links, &q).origin;
        assert!((nalgebra::Vector3::from(last) - fk).norm() < 1e-9);
        let (_, quat) = translation_quaternion(&edges[1].transform);
        let norm: f64 = quat.iter().map(|v| v * v).sum();
        assert!((norm - 1.0).abs() < 1e-12);
    }
}

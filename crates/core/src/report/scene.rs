//! `scene.mcap` of `--report DIR`: the calibration as Foxglove draws it, one held-out point
//! every 0.2 s of log time. At each point the nominal arm (grey) and the calibrated arm
//! (orange) stand at the point's joints, as frame trees on `/tf` (`nominal/…`,
//! `calibrated/…`) and as lines on `/scene`; a cable runs from its anchor to the
//! calibrated cable point; and every
//! point shown so far keeps a sphere at its calibrated point, coloured by the calibrated
//! robot's error there (blue none, red the largest). `/residual` carries the same errors
//! as numbers for a Plot panel. The Foxglove layout `config/foxglove/layout.json` opens it.

use super::held_out::{HeldOut, held_out};
use crate::calib::params::Placement;
use crate::calib::pipeline::Calibration;
use cablecal_export::frames::{Edge, chain_edges, joint_positions, translation_quaternion};
use cablecal_log::foxglove::{
    Color, FRAME_TRANSFORMS_SCHEMA, FrameTransform, FrameTransforms, LinePrimitive, Pose,
    Quaternion, SCENE_UPDATE_SCHEMA, SceneEntity, SceneUpdate, SpherePrimitive, Time, Vector3,
};
use cablecal_log::scene_file::{SceneFile, SceneFileError};
use cablecal_model::kinematics::links_of;
use cablecal_model::point::Dataset;
use cablecal_model::robot::RobotFile;
use schemars::JsonSchema;
use serde::Serialize;

/// The root frame of both arms (the log's URDF root too, so one layout serves both).
const BASE: &str = "base_link";
/// Log time of the first point, and the step between points, ns.
const START_NS: u64 = 1_000_000_000;
const STEP_NS: u64 = 200_000_000;

const NOMINAL: Color = Color {
    r: 0.6,
    g: 0.6,
    b: 0.6,
    a: 0.8,
};
const CALIBRATED: Color = Color {
    r: 0.93,
    g: 0.45,
    b: 0.1,
    a: 1.0,
};
const CABLE: Color = Color {
    r: 0.1,
    g: 0.4,
    b: 0.9,
    a: 1.0,
};

/// One message of `/residual`.
#[derive(Debug, Clone, Serialize, JsonSchema)]
struct ResidualMsg {
    /// Index of the point in the inputs.
    point: usize,
    /// The calibrated robot's error there, mm (signed for a cable, 3-D for a tracker).
    error_mm: f64,
    /// The nominal robot's, mm.
    before_mm: f64,
}

/// What the scene is drawn from.
struct Arms {
    nominal: Vec<cablecal_model::kinematics::Link>,
    calibrated: Vec<cablecal_model::kinematics::Link>,
    tool_mm: [f64; 3],
    anchor_mm: Option<[f64; 3]>,
}

fn point(p: [f64; 3]) -> Vector3 {
    Vector3::from_mm(p)
}

fn pose_at(p: [f64; 3]) -> Pose {
    Pose {
        position: point(p),
        orientation: Quaternion::IDENTITY,
    }
}

/// A line strip through `points` (mm) in the base frame.
fn line(points: Vec<[f64; 3]>, color: Color, thickness_px: f64) -> LinePrimitive {
    LinePrimitive {
        kind: 0,
        pose: pose_at([0.0; 3]),
        thickness: thickness_px,
        scale_invariant: true,
        points: points.into_iter().map(point).collect(),
        color,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// A sphere of `diameter_mm` at `p`.
fn sphere(p: [f64; 3], diameter_mm: f64, color: Color) -> SpherePrimitive {
    let d = diameter_mm / 1000.0;
    SpherePrimitive {
        pose: pose_at(p),
        size: Vector3 { x: d, y: d, z: d },
        color,
    }
}

fn transform(timestamp: Time, e: &Edge) -> FrameTransform {
    let (t, q) = translation_quaternion(&e.transform);
    FrameTransform {
        timestamp,
        parent_frame_id: e.parent.clone(),
        child_frame_id: e.child.clone(),
        translation: point(t),
        rotation: Quaternion {
            x: q[0],
            y: q[1],
            z: q[2],
            w: q[3],
        },
    }
}

/// Blue (no error) to red (`max`), the plots' scale.
fn heat(e: f64, max: f64) -> Color {
    let [r, g, b] = super::heat::heat(e, max).map(|c| f64::from(c) / 255.0);
    Color { r, g, b, a: 1.0 }
}

/// Both arms' frame trees at one point's joints: nominal, then calibrated.
struct Poses {
    nominal: Vec<Edge>,
    calibrated: Vec<Edge>,
}

impl Poses {
    fn at(arms: &Arms, q: &[f64]) -> Poses {
        Poses {
            nominal: chain_edges(&arms.nominal, q, BASE, "nominal/"),
            calibrated: chain_edges(&arms.calibrated, q, BASE, "calibrated/"),
        }
    }
}

/// `/tf`: both arms, each with its measured point under its flange.
fn frames(arms: &Arms, timestamp: Time, poses: &Poses) -> FrameTransforms {
    let mut transforms = Vec::new();
    for (edges, prefix) in [
        (&poses.nominal, "nominal/"),
        (&poses.calibrated, "calibrated/"),
    ] {
        transforms.extend(edges.iter().map(|e| transform(timestamp, e)));
        let tool = Edge {
            parent: format!("{prefix}flange"),
            child: format!("{prefix}point"),
            transform: nalgebra::Matrix4::new_translation(&nalgebra::Vector3::from(arms.tool_mm)),
        };
        transforms.push(transform(timestamp, &tool));
    }
    FrameTransforms { transforms }
}

/// The calibrated measured point, mm: the end of its frame tree, then the tool.
fn tool_point(arms: &Arms, poses: &Poses) -> [f64; 3] {
    let flange = poses
        .calibrated
        .iter()
        .fold(nalgebra::Matrix4::identity(), |t, e| t * e.transform);
    let p = flange.transform_point(&nalgebra::Point3::from(arms.tool_mm));
    [p.x, p.y, p.z]
}

/// `/scene` at point `k` (input index `i`, calibrated error `error`).
fn entities(
    arms: &Arms,
    timestamp: Time,
    poses: &Poses,
    (k, i, error, max): (usize, usize, f64, f64),
) -> SceneUpdate {
    let mut out = Vec::new();
    for (edges, id, color) in [
        (&poses.nominal, "nominal_arm", NOMINAL),
        (&poses.calibrated, "calibrated_arm", CALIBRATED),
    ] {
        let mut through = vec![[0.0; 3]];
        through.extend(joint_positions(edges));
        let mut e = SceneEntity::new(timestamp, BASE, id);
        e.lines.push(line(through, color, 6.0));
        out.push(e);
    }
    let at = tool_point(arms, poses);
    if let Some(anchor) = arms.anchor_mm {
        let mut e = SceneEntity::new(timestamp, BASE, "cable");
        e.lines.push(line(vec![anchor, at], CABLE, 2.0));
        e.spheres.push(sphere(anchor, 20.0, CABLE));
        out.push(e);
    }
    let mut e = SceneEntity::new(timestamp, BASE, &format!("residual_{k}"));
    e.spheres.push(sphere(at, 12.0, heat(error, max)));
    e.metadata.push(cablecal_log::foxglove::KeyValuePair {
        key: "point".into(),
        value: i.to_string(),
    });
    e.metadata.push(cablecal_log::foxglove::KeyValuePair {
        key: "error_mm".into(),
        value: format!("{error:.4}"),
    });
    out.push(e);
    SceneUpdate {
        deletions: [],
        entities: out,
    }
}

/// The bytes of `scene.mcap` for `cal` over `data`, `nominal` being the robot it started
/// from.
pub fn render_scene(
    cal: &Calibration,
    data: &Dataset,
    nominal: &RobotFile,
) -> Result<Vec<u8>, SceneFileError> {
    let run = &cal.folds[0].runs[0];
    let calibrated = cal.layout.robot_file(&run.x, nominal, &nominal.name);
    let arms = Arms {
        nominal: links_of(nominal),
        calibrated: links_of(&calibrated),
        tool_mm: calibrated.cable.tool_mm,
        anchor_mm: (cal.layout.measurement().placement() == Placement::Anchor)
            .then_some(calibrated.cable.anchor_mm)
            .flatten(),
    };
    let held: HeldOut = held_out(cal);
    let (before, after) = (held.before(), held.first());
    let max = after.errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    let residual_schema = crate::schema::schema_of::<ResidualMsg>("cablecal.Residual").to_string();
    let mut file = SceneFile::new()?;
    for (k, &i) in held.points.iter().enumerate() {
        let t_ns = START_NS + STEP_NS * k as u64;
        let timestamp = Time::from_ns(t_ns);
        let poses = Poses::at(&arms, &data.points[i].q);
        let error = after.errors[k];
        file.write(
            "/tf",
            ("foxglove.FrameTransforms", FRAME_TRANSFORMS_SCHEMA),
            t_ns,
            &frames(&arms, timestamp, &poses),
        )?;
        let scene = entities(&arms, timestamp, &poses, (k, i, error, max));
        file.write(
            "/scene",
            ("foxglove.SceneUpdate", SCENE_UPDATE_SCHEMA),
            t_ns,
            &scene,
        )?;
        let msg = ResidualMsg {
            point: i,
            error_mm: error,
            before_mm: before.errors[k],
        };
        file.write(
            "/residual",
            ("cablecal.Residual", &residual_schema),
            t_ns,
            &msg,
        )?;
    }
    file.finish()
}

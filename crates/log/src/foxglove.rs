//! Foxglove's own message types, for the channels Foxglove shows without any setup: the
//! 3-D panel draws the robot from `/robot_description` and `/tf` (or `/joint_states`), the
//! cable and the plan from `/scene`, and the Log panel lists `/log`.
//!
//! The schemas are Foxglove's published JSON Schemas, unchanged (`schemas/foxglove`, with
//! their source in `SOURCE.md`); the types here serialise to messages they accept (JSON,
//! lengths in metres, angles in radians, times as seconds and nanoseconds). Only the parts
//! of a scene this project draws are filled; every field the schema requires is present.

use base64::Engine as _;
use serde::Serialize;

/// `foxglove.JointStates`.
pub const JOINT_STATES_SCHEMA: &str = include_str!("../schemas/foxglove/JointStates.json");
/// `foxglove.FrameTransforms`.
pub const FRAME_TRANSFORMS_SCHEMA: &str = include_str!("../schemas/foxglove/FrameTransforms.json");
/// `foxglove.SceneUpdate`.
pub const SCENE_UPDATE_SCHEMA: &str = include_str!("../schemas/foxglove/SceneUpdate.json");
/// `foxglove.Log`.
pub const LOG_SCHEMA: &str = include_str!("../schemas/foxglove/Log.json");
/// `foxglove.RobotDescription`.
pub const ROBOT_DESCRIPTION_SCHEMA: &str =
    include_str!("../schemas/foxglove/RobotDescription.json");

/// A time as Foxglove writes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Time {
    pub sec: u32,
    pub nsec: u32,
}

impl Time {
    /// From nanoseconds since the Unix epoch.
    pub fn from_ns(ns: u64) -> Time {
        Time {
            sec: u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX),
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// A duration; zero means "until replaced".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct Duration {
    pub sec: i32,
    pub nsec: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Vector3 {
    /// From millimetres (the project's unit) to metres (Foxglove's).
    pub fn from_mm(p: [f64; 3]) -> Vector3 {
        Vector3 {
            x: p[0] / 1000.0,
            y: p[1] / 1000.0,
            z: p[2] / 1000.0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    pub const IDENTITY: Quaternion = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

/// One joint of `foxglove.JointStates`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointState {
    pub name: String,
    /// Radians.
    pub position: f64,
}

/// `foxglove.JointStates`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointStates {
    pub timestamp: Time,
    pub joints: Vec<JointState>,
}

/// One transform of `foxglove.FrameTransforms`: the child frame's origin and orientation
/// in the parent frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransform {
    pub timestamp: Time,
    pub parent_frame_id: String,
    pub child_frame_id: String,
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `foxglove.FrameTransforms`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransforms {
    pub transforms: Vec<FrameTransform>,
}

/// A sphere of a scene entity.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpherePrimitive {
    pub pose: Pose,
    /// Diameters along x, y, z, metres.
    pub size: Vector3,
    pub color: Color,
}

/// A polyline of a scene entity (`type` 0: a strip through `points`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinePrimitive {
    #[serde(rename = "type")]
    pub kind: u8,
    pub pose: Pose,
    /// Metres (or pixels when `scale_invariant`).
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Vector3>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

/// A key and value of an entity's metadata.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

/// `foxglove.SceneEntity`, with spheres and lines (the other primitive lists empty).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntity {
    pub timestamp: Time,
    pub frame_id: String,
    pub id: String,
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    pub arrows: [(); 0],
    pub cubes: [(); 0],
    pub spheres: Vec<SpherePrimitive>,
    pub cylinders: [(); 0],
    pub lines: Vec<LinePrimitive>,
    pub triangles: [(); 0],
    pub texts: [(); 0],
    pub models: [(); 0],
}

impl SceneEntity {
    /// An entity `id` in `frame_id` with nothing in it yet.
    pub fn new(timestamp: Time, frame_id: &str, id: &str) -> SceneEntity {
        SceneEntity {
            timestamp,
            frame_id: frame_id.into(),
            id: id.into(),
            lifetime: Duration::default(),
            frame_locked: false,
            metadata: Vec::new(),
            arrows: [],
            cubes: [],
            spheres: Vec::new(),
            cylinders: [],
            lines: Vec::new(),
            triangles: [],
            texts: [],
            models: [],
        }
    }
}

/// `foxglove.SceneUpdate`: entities replace earlier ones of the same id.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneUpdate {
    pub deletions: [(); 0],
    pub entities: Vec<SceneEntity>,
}

/// Levels of `foxglove.Log`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogLevel {
    Info = 2,
    Warning = 3,
    Error = 4,
}

/// `foxglove.Log`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Log {
    pub timestamp: Time,
    pub level: u8,
    pub message: String,
    /// The process that logged it.
    pub name: String,
    /// Where in the source (empty: not told).
    pub file: String,
    pub line: u32,
}

impl Log {
    pub fn new(wall_ns: u64, level: LogLevel, message: impl Into<String>) -> Log {
        Log {
            timestamp: Time::from_ns(wall_ns),
            level: level as u8,
            message: message.into(),
            name: "acquire".into(),
            file: String::new(),
            line: 0,
        }
    }
}

/// `foxglove.RobotDescription` with an embedded URDF.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotDescription {
    pub url: String,
    pub format: String,
    /// The URDF text, base64.
    pub data: String,
}

impl RobotDescription {
    pub fn urdf(text: &str) -> RobotDescription {
        RobotDescription {
            url: String::new(),
            format: "urdf".into(),
            data: base64::engine::general_purpose::STANDARD.encode(text.as_bytes()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_published_schemas_are_embedded_under_their_names() {
        for (schema, title) in [
            (JOINT_STATES_SCHEMA, "foxglove.JointStates"),
            (FRAME_TRANSFORMS_SCHEMA, "foxglove.FrameTransforms"),
            (SCENE_UPDATE_SCHEMA, "foxglove.SceneUpdate"),
            (LOG_SCHEMA, "foxglove.Log"),
            (ROBOT_DESCRIPTION_SCHEMA, "foxglove.RobotDescription"),
        ] {
            let v: serde_json::Value = serde_json::from_str(schema).unwrap();
            assert_eq!(v["title"], title);
        }
    }

    #[test]
    fn messages_carry_every_required_field() {
        let e = SceneEntity::new(Time::from_ns(1_500_000_000), "base_link", "cable");
        let v = serde_json::to_value(SceneUpdate {
            deletions: [],
            entities: vec![e],
        })
        .unwrap();
        let schema: serde_json::Value = serde_json::from_str(SCENE_UPDATE_SCHEMA).unwrap();
        let required = schema["properties"]["entities"]["items"]["required"]
            .as_array()
            .unwrap();
        for key in required {
            assert!(
                v["entities"][0].get(key.as_str().unwrap()).is_some(),
                "{key}"
            );
        }
        assert_eq!(v["entities"][0]["timestamp"]["nsec"], 500_000_000);
        let d = serde_json::to_value(RobotDescription::urdf("<robot/>")).unwrap();
        assert_eq!(d["data"], "PHJvYm90Lz4=");
        let l = serde_json::to_value(Log::new(0, LogLevel::Warning, "x")).unwrap();
        assert_eq!(l["level"], 3);
    }
}

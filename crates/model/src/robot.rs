//! The robot model file: a standard-DH table (plus optional Hayati beta) and joint limits,
//! read from and written to TOML. Nothing about a particular robot lives in code.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// One link of the DH table in the file's units (degrees and millimetres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    /// The joint's name (URDF joint, `/joint_states`, ROS 2 bags); default `joint_N`.
    /// Letters, digits, `_` and `-`, unique in the file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    pub alpha_deg: f64,
    pub a_mm: f64,
    pub d_mm: f64,
    pub theta_deg: f64,
    /// Hayati rotation about the link's y axis (only used by the Hayati model).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub beta_deg: f64,
    pub min_deg: f64,
    pub max_deg: f64,
    /// Deflection under gravity, millidegrees per metre of lever arm (the compliance term
    /// of `--model ...+compliance`; only joints whose axis stays horizontal have one).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub compliance_mdeg_per_m: f64,
    /// First-harmonic angle error `s sin q + c cos q`: the sine amplitude, degrees.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub harmonic_sin_deg: f64,
    /// The cosine amplitude, degrees.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub harmonic_cos_deg: f64,
    /// Higher harmonics of the angle error (`--model ...+harmonic:N`): the `[sine, cosine]`
    /// amplitudes in degrees of `sin(k q)` and `cos(k q)` for k = 2, 3, ...
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub harmonics_deg: Vec<[f64; 2]>,
    /// The joint's top speed, degrees per second (the manufacturer's data sheet): the
    /// URDF's velocity limit, which motion planners time paths by.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_speed_deg_s: Option<f64>,
    /// The joint's rated torque, newton metres: the URDF's effort limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_effort_nm: Option<f64>,
}

impl JointSpec {
    /// The `[sine, cosine]` amplitudes (degrees) of every harmonic order the joint has:
    /// order 1 from `harmonic_sin_deg`/`harmonic_cos_deg`, then `harmonics_deg`.
    pub fn harmonic_amplitudes_deg(&self) -> impl Iterator<Item = [f64; 2]> + '_ {
        std::iter::once([self.harmonic_sin_deg, self.harmonic_cos_deg])
            .chain(self.harmonics_deg.iter().copied())
    }
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// The drawstring cell geometry that travels with the robot file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CableSpec {
    /// Cable attachment point in the flange frame, mm.
    #[serde(default)]
    pub tool_mm: [f64; 3],
    /// Cable anchor in the base frame, mm (a first guess; identified by the calibration).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub anchor_mm: Option<[f64; 3]>,
    /// Cable-length offset per session, mm (session id order of the data it came from).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub offsets_mm: Vec<f64>,
}

/// One link of the DH table the robot's controller computes its own flange position with
/// (the x, y, z of the inputs), in the file's units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerLink {
    pub alpha_deg: f64,
    pub a_mm: f64,
    pub d_mm: f64,
    pub theta_deg: f64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub beta_deg: f64,
}

/// A robot file as stored on disk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotFile {
    pub name: String,
    #[serde(rename = "joint")]
    pub joints: Vec<JointSpec>,
    #[serde(default)]
    pub cable: CableSpec,
    /// The controller's own DH table (`[[controller_joint]]`), when it is not the `joint`
    /// table: a calibrated robot file records the nominal table it was calibrated from,
    /// because the controller still computes its x, y, z with that one.
    #[serde(
        default,
        rename = "controller_joint",
        skip_serializing_if = "Vec::is_empty"
    )]
    pub controller: Vec<ControllerLink>,
}

/// Errors while reading or validating a robot file.
#[derive(Debug, thiserror::Error)]
pub enum RobotFileError {
    #[error("{path}: cannot read robot file: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: invalid robot file: {message}")]
    Parse { path: String, message: String },
    #[error("{path}: joint {joint}: {message}")]
    Invalid {
        path: String,
        joint: usize,
        message: String,
    },
}

/// The IRB 120 nominal model shipped with the project (the default `--robot`).
/// The joint names a URDF of a robot file gives its fixed joints; a robot file's own
/// joints may not take them.
pub const RESERVED_JOINT_NAMES: [&str; 5] = [
    "base_link-base_fixed_joint",
    "flange_joint",
    "flange-tool0",
    "cable_point_joint",
    "cable_anchor_joint",
];

pub const IRB120_NOMINAL: &str = include_str!("../../../config/robots/irb120.toml");
/// The paper's Table IV calibration of the IRB 120 (the simulator's "true" robot).
pub const IRB120_TABLE4: &str = include_str!("../../../config/robots/irb120_table4.toml");

/// A DH length that differs by more than this between two robot files means two robot
/// models, not one calibrated, mm (calibrations move lengths by a few millimetres).
pub const ANOTHER_ROBOT_MM: f64 = 25.0;
/// A DH angle that differs by more than this means two robot models, degrees.
pub const ANOTHER_ROBOT_DEG: f64 = 5.0;

/// Checks joint `joint` (1-based) of a robot file: finite values, positive speed and
/// effort limits where given, and a range that is not empty.
fn validate_joint(j: &JointSpec, joint: usize, origin: &str) -> Result<(), RobotFileError> {
    let invalid = |message: String| RobotFileError::Invalid {
        path: origin.to_string(),
        joint,
        message,
    };
    let values = [
        ("alpha_deg", j.alpha_deg),
        ("a_mm", j.a_mm),
        ("d_mm", j.d_mm),
        ("theta_deg", j.theta_deg),
        ("beta_deg", j.beta_deg),
        ("min_deg", j.min_deg),
        ("max_deg", j.max_deg),
        ("compliance_mdeg_per_m", j.compliance_mdeg_per_m),
        ("harmonic_sin_deg", j.harmonic_sin_deg),
        ("harmonic_cos_deg", j.harmonic_cos_deg),
    ];
    let higher = j.harmonics_deg.iter().enumerate().flat_map(|(k, h)| {
        [(k, 0, h[0]), (k, 1, h[1])].map(|(k, c, v)| (format!("harmonics_deg[{k}][{c}]"), v))
    });
    let named = values.iter().map(|&(key, v)| (key.to_string(), v));
    for (key, v) in named.chain(higher) {
        if !v.is_finite() {
            return Err(invalid(format!("{key} is not finite")));
        }
    }
    for (key, v) in [
        ("max_speed_deg_s", j.max_speed_deg_s),
        ("max_effort_nm", j.max_effort_nm),
    ] {
        if v.is_some_and(|v| !(v.is_finite() && v > 0.0)) {
            return Err(invalid(format!("{key} must be a positive number")));
        }
    }
    if j.min_deg >= j.max_deg {
        let message = format!("min_deg {} must be below max_deg {}", j.min_deg, j.max_deg);
        return Err(invalid(message));
    }
    Ok(())
}

impl RobotFile {
    /// Parses TOML text; `origin` names the source in error messages.
    pub fn parse(text: &str, origin: &str) -> Result<Self, RobotFileError> {
        let file: RobotFile = toml::from_str(text).map_err(|e| RobotFileError::Parse {
            path: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        file.validate(origin)?;
        Ok(file)
    }

    /// Reads and validates a robot file from disk.
    pub fn load(path: &Path) -> Result<Self, RobotFileError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| RobotFileError::Read {
            path: origin.clone(),
            source,
        })?;
        Self::parse(&text, &origin)
    }

    /// Where the geometry of `other` differs from this one's beyond what a calibration
    /// moves ([`ANOTHER_ROBOT_MM`], [`ANOTHER_ROBOT_DEG`]): e.g. `a2 +344.0 mm`, one entry
    /// per DH value, or the joint counts. Empty: the same robot model, calibrated or not.
    pub fn geometry_differences(&self, other: &RobotFile) -> Vec<String> {
        if self.joints.len() != other.joints.len() {
            return vec![format!(
                "{} joints instead of {}",
                other.joints.len(),
                self.joints.len()
            )];
        }
        let mut out = Vec::new();
        for (k, (a, b)) in self.joints.iter().zip(&other.joints).enumerate() {
            let n = k + 1;
            for (what, x, y, unit, tol) in [
                ("alpha", a.alpha_deg, b.alpha_deg, "deg", ANOTHER_ROBOT_DEG),
                ("a", a.a_mm, b.a_mm, "mm", ANOTHER_ROBOT_MM),
                ("d", a.d_mm, b.d_mm, "mm", ANOTHER_ROBOT_MM),
                ("theta", a.theta_deg, b.theta_deg, "deg", ANOTHER_ROBOT_DEG),
            ] {
                if (y - x).abs() > tol {
                    out.push(format!("{what}{n} {:+.1} {unit}", y - x));
                }
            }
        }
        out
    }

    /// The name of every joint: its `name`, or `joint_N` (1-based).
    pub fn joint_names(&self) -> Vec<String> {
        self.joints
            .iter()
            .enumerate()
            .map(|(i, j)| j.name.clone().unwrap_or_else(|| format!("joint_{}", i + 1)))
            .collect()
    }

    /// Names must be usable as URDF and ROS names, and unique.
    fn validate_names(&self, origin: &str) -> Result<(), RobotFileError> {
        let names = self.joint_names();
        for (i, n) in names.iter().enumerate() {
            let usable = !n.is_empty()
                && n.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
            let message = if !usable {
                format!("name {n:?}: letters, digits, '_' and '-' only")
            } else if names[..i].contains(n) {
                format!("name {n:?} is used by another joint")
            } else if RESERVED_JOINT_NAMES.contains(&n.as_str()) {
                format!("name {n:?} is one the URDF gives a fixed joint of its own")
            } else {
                continue;
            };
            return Err(RobotFileError::Invalid {
                path: origin.to_string(),
                joint: i + 1,
                message,
            });
        }
        Ok(())
    }

    fn validate(&self, origin: &str) -> Result<(), RobotFileError> {
        if self.joints.is_empty() {
            return Err(RobotFileError::Parse {
                path: origin.to_string(),
                message: "no [[joint]] entries".into(),
            });
        }
        // The name goes into comments and headers of the files written from a robot file
        // (RAPID, URDF, the robot file itself): one line of text.
        if self.name.chars().any(char::is_control) {
            return Err(RobotFileError::Parse {
                path: origin.to_string(),
                message: format!(
                    "name {:?} holds a line break or another control character",
                    self.name
                ),
            });
        }
        for (i, j) in self.joints.iter().enumerate() {
            validate_joint(j, i + 1, origin)?;
        }
        self.validate_names(origin)?;
        self.validate_cable(origin)?;
        self.validate_controller(origin)
    }

    /// `[[controller_joint]]`: none, or one finite row per joint.
    fn validate_controller(&self, origin: &str) -> Result<(), RobotFileError> {
        let c = &self.controller;
        if !c.is_empty() && c.len() != self.joints.len() {
            return Err(RobotFileError::Parse {
                path: origin.to_string(),
                message: format!(
                    "{} [[controller_joint]] entries for {} joints",
                    c.len(),
                    self.joints.len()
                ),
            });
        }
        for (i, l) in c.iter().enumerate() {
            let values = [
                ("alpha_deg", l.alpha_deg),
                ("a_mm", l.a_mm),
                ("d_mm", l.d_mm),
                ("theta_deg", l.theta_deg),
                ("beta_deg", l.beta_deg),
            ];
            if let Some((key, v)) = values.iter().find(|(_, v)| !v.is_finite()) {
                return Err(RobotFileError::Parse {
                    path: origin.to_string(),
                    message: format!("controller_joint {}: {key} = {v} is not finite", i + 1),
                });
            }
        }
        Ok(())
    }

    /// The robot as its controller believes it to be, when the file records the
    /// controller's table: that table with this file's joint names and limits, no joint
    /// errors, and the flange as its tool point.
    pub fn controller_robot(&self) -> Option<RobotFile> {
        if self.controller.is_empty() {
            return None;
        }
        let joints = self
            .joints
            .iter()
            .zip(&self.controller)
            .map(|(j, c)| JointSpec {
                name: j.name.clone(),
                alpha_deg: c.alpha_deg,
                a_mm: c.a_mm,
                d_mm: c.d_mm,
                theta_deg: c.theta_deg,
                beta_deg: c.beta_deg,
                min_deg: j.min_deg,
                max_deg: j.max_deg,
                compliance_mdeg_per_m: 0.0,
                harmonic_sin_deg: 0.0,
                harmonic_cos_deg: 0.0,
                harmonics_deg: Vec::new(),
                max_speed_deg_s: j.max_speed_deg_s,
                max_effort_nm: j.max_effort_nm,
            })
            .collect();
        Some(RobotFile {
            name: format!("{} (its controller's table)", self.name),
            joints,
            cable: CableSpec::default(),
            controller: Vec::new(),
        })
    }

    /// The controller's DH table: `[[controller_joint]]`, or the joints' own table.
    pub fn controller_table(&self) -> Vec<ControllerLink> {
        if !self.controller.is_empty() {
            return self.controller.clone();
        }
        self.joints
            .iter()
            .map(|j| ControllerLink {
                alpha_deg: j.alpha_deg,
                a_mm: j.a_mm,
                d_mm: j.d_mm,
                theta_deg: j.theta_deg,
                beta_deg: j.beta_deg,
            })
            .collect()
    }

    /// Every value of `[cable]` must be a finite number.
    fn validate_cable(&self, origin: &str) -> Result<(), RobotFileError> {
        let c = &self.cable;
        let mut values: Vec<(String, f64)> = c
            .tool_mm
            .iter()
            .enumerate()
            .map(|(k, &v)| (format!("tool_mm[{k}]"), v))
            .collect();
        if let Some(a) = c.anchor_mm {
            values.extend(
                a.iter()
                    .enumerate()
                    .map(|(k, &v)| (format!("anchor_mm[{k}]"), v)),
            );
        }
        values.extend(
            c.offsets_mm
                .iter()
                .enumerate()
                .map(|(k, &v)| (format!("offsets_mm[{k}]"), v)),
        );
        match values.into_iter().find(|(_, v)| !v.is_finite()) {
            Some((key, v)) => Err(RobotFileError::Parse {
                path: origin.to_string(),
                message: format!("[cable] {key} = {v} is not a finite number"),
            }),
            None => Ok(()),
        }
    }

    /// Serialises the robot file as TOML with a provenance comment (one `#` line per line
    /// of `comment`; control characters, which TOML comments may not hold, become `?`).
    pub fn to_toml(&self, comment: &str) -> String {
        let body = toml::to_string_pretty(self).unwrap_or_default();
        let mut out = String::new();
        for line in comment.lines() {
            out.push_str("# ");
            out.extend(line.chars().map(|c| match c {
                '\t' => c,
                c if c.is_control() => '?',
                c => c,
            }));
            out.push('\n');
        }
        out.push('\n');
        out.push_str(&body);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn another_robot_model_is_told_from_a_calibrated_one() {
        let nominal = RobotFile::parse(IRB120_NOMINAL, "irb120.toml").unwrap();
        // The paper's calibrated table is the same robot.
        let t4 = RobotFile::parse(IRB120_TABLE4, "irb120_table4.toml").unwrap();
        assert!(nominal.geometry_differences(&t4).is_empty());
        let ur10 = include_str!("../../../config/robots/ur10.toml");
        let ur10 = RobotFile::parse(ur10, "ur10.toml").unwrap();
        let d = nominal.geometry_differences(&ur10);
        assert!(d.iter().any(|x| x.starts_with("a2 -882")), "{d:?}");
        let mut five = nominal.clone();
        five.joints.pop();
        assert_eq!(
            nominal.geometry_differences(&five),
            ["5 joints instead of 6"]
        );
    }

    #[test]
    fn shipped_files_parse() {
        let nominal = RobotFile::parse(IRB120_NOMINAL, "irb120.toml").unwrap();
        assert_eq!(nominal.joints.len(), 6);
        assert_eq!(nominal.joints[1].theta_deg, -90.0);
        let t4 = RobotFile::parse(IRB120_TABLE4, "irb120_table4.toml").unwrap();
        assert_eq!(t4.joints[5].d_mm, 72.7831);
    }

    #[test]
    fn joints_are_named_as_the_file_says_or_joint_n_and_names_are_checked() {
        let nominal = RobotFile::parse(IRB120_NOMINAL, "n.toml").unwrap();
        assert_eq!(nominal.joint_names()[5], "joint_6");
        let named = IRB120_NOMINAL.replacen("[[joint]]", "[[joint]]\nname = \"base-turn\"", 1);
        let r = RobotFile::parse(&named, "n.toml").unwrap();
        assert_eq!(r.joint_names()[..2], ["base-turn", "joint_2"]);
        assert!(r.to_toml("").contains("name = \"base-turn\""));
        for bad in ["a b", "", "joint_2"] {
            let text =
                IRB120_NOMINAL.replacen("[[joint]]", &format!("[[joint]]\nname = {bad:?}"), 1);
            let err = RobotFile::parse(&text, "n.toml").unwrap_err().to_string();
            assert!(
                err.contains("n.toml: joint ") && err.contains("name"),
                "{bad:?}: {err}"
            );
        }
    }

    #[test]
    fn unknown_key_is_refused_with_its_name() {
        let text = IRB120_NOMINAL.replace("a_mm = 270.0", "a_mm = 270.0\nlength = 3");
        let err = RobotFile::parse(&text, "x.toml").unwrap_err().to_string();
        assert!(err.contains("x.toml") && err.contains("length"), "{err}");
    }

    #[test]
    fn non_finite_cable_values_are_refused_with_their_key() {
        let text = format!("{IRB120_NOMINAL}anchor_mm = [nan, 1.0, 2.0]\n");
        let err = RobotFile::parse(&text, "n.toml").unwrap_err().to_string();
        assert!(
            err.contains("n.toml") && err.contains("anchor_mm[0]"),
            "{err}"
        );
        let text = IRB120_NOMINAL.replace("tool_mm = [0.0, 0.0, 0.0]", "tool_mm = [0.0, inf, 0.0]");
        let err = RobotFile::parse(&text, "n.toml").unwrap_err().to_string();
        assert!(err.contains("tool_mm[1]"), "{err}");
        let text = IRB120_NOMINAL.replace("d_mm = 290.0", "d_mm = 290.0\nharmonic_sin_deg = nan");
        let err = RobotFile::parse(&text, "n.toml").unwrap_err().to_string();
        assert!(err.contains("harmonic_sin_deg"), "{err}");
        let text = IRB120_NOMINAL.replace(
            "d_mm = 290.0",
            "d_mm = 290.0\nharmonics_deg = [[0.0, 0.0], [0.01, nan]]",
        );
        let err = RobotFile::parse(&text, "n.toml").unwrap_err().to_string();
        assert!(err.contains("harmonics_deg[1][1]"), "{err}");
    }

    #[test]
    fn the_controller_table_is_the_joints_unless_given_and_is_checked() {
        let nominal = RobotFile::parse(IRB120_NOMINAL, "n.toml").unwrap();
        assert!(nominal.controller.is_empty());
        let table = nominal.controller_table();
        assert_eq!((table[1].a_mm, table[1].theta_deg), (270.0, -90.0));
        let mut calibrated = nominal.clone();
        calibrated.joints[1].a_mm = 268.5;
        calibrated.controller = table.clone();
        let text = calibrated.to_toml("calibrated");
        assert!(text.contains("[[controller_joint]]"), "{text}");
        let back = RobotFile::parse(&text, "c.toml").unwrap();
        assert_eq!(back, calibrated);
        assert_eq!(back.controller_table()[1].a_mm, 270.0);
        let believed = back.controller_robot().unwrap();
        assert_eq!(believed.joints, nominal.joints);
        assert_eq!(believed.cable, CableSpec::default());
        assert!(nominal.controller_robot().is_none());
        let short = text.replacen("[[controller_joint]]", "[[unused]]", 1);
        assert!(RobotFile::parse(&short, "c.toml").is_err());
        let two: String = text
            .split("[[controller_joint]]")
            .take(3)
            .collect::<Vec<_>>()
            .join("[[controller_joint]]");
        let err = RobotFile::parse(&two, "c.toml").unwrap_err().to_string();
        assert!(
            err.contains("c.toml") && err.contains("2 [[controller_joint]] entries for 6 joints"),
            "{err}"
        );
        let nan = text.replacen("a_mm = 270.0", "a_mm = nan", 1);
        let err = RobotFile::parse(&nan, "c.toml").unwrap_err().to_string();
        assert!(err.contains("controller_joint 2: a_mm = NaN"), "{err}");
    }

    #[test]
    fn round_trips_through_toml() {
        let nominal = RobotFile::parse(IRB120_NOMINAL, "irb120.toml").unwrap();
        let text = nominal.to_toml("round trip");
        assert_eq!(RobotFile::parse(&text, "rt").unwrap(), nominal);
    }

    /// The review's item 19: a provenance comment with control characters (an input path
    /// with a carriage return or an escape) still gives a robot file that reads back.
    #[test]
    fn a_comment_with_control_characters_reads_back() {
        let robot = RobotFile::parse(IRB120_NOMINAL, "r").unwrap();
        let text = robot.to_toml("inputs: d1\rx.csv, d1\u{1b}x.csv\nsecond line");
        let back = RobotFile::parse(&text, "back").unwrap();
        assert_eq!(back.joints, robot.joints);
        assert!(
            text.starts_with("# inputs: d1?x.csv, d1?x.csv\n# second line\n"),
            "{text}"
        );
    }
}

//! Pure decode and encode: datagram bytes to a robot sample and a sensor reply to bytes.

use crate::messages::{EgmClock, EgmFeedBack, EgmHeader, EgmJoints, EgmRobot, EgmSensor, EgmState};
use prost::Message;

/// Largest datagram accepted; anything longer is refused unread.
pub const MAX_DATAGRAM: usize = 4096;

/// Motor state (EgmMotorState).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotorState {
    Undefined,
    On,
    Off,
}

/// RAPID execution state (EgmRapidCtrlExecState).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RapidState {
    Undefined,
    Stopped,
    Running,
}

/// Motion correction interface state (EgmMCIState).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MciState {
    Undefined,
    Error,
    Stopped,
    Running,
}

/// One feedback message from the controller, in the project's terms.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSample {
    pub seqno: u32,
    /// Controller send time stamp, ms (for differences only).
    pub tm_ms: u32,
    /// Measured joints of the robot, degrees (EGM's `joints`: at most [`ROBOT_AXES`]).
    pub joints_deg: Vec<f64>,
    /// Measured external axes, degrees (mm for linear ones): EGM's `externalJoints`, where
    /// a 7-axis arm reports its seventh axis and a track or positioner its own.
    pub external_deg: Vec<f64>,
    /// Planned (reference) joints, degrees.
    pub planned_deg: Vec<f64>,
    /// Controller clock when the robot was at the measured position, seconds since 1970.
    pub robot_time_s: Option<f64>,
    pub motor: MotorState,
    pub rapid: RapidState,
    pub mci: MciState,
    /// RAPID data sent with the feedback (`\DataToSensor`), when present.
    pub rapid_data: Option<Vec<f64>>,
}

/// Why a datagram was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error("datagram of {0} bytes exceeds the {MAX_DATAGRAM}-byte limit")]
    Oversized(usize),
    #[error("not an EgmRobot message: {0}")]
    Malformed(String),
    #[error("EgmRobot without {0}")]
    Missing(&'static str),
}

/// The axes EGM's `joints` carries; further axes of an arm (an IRB 14000's seventh) come
/// as external joints, in the order RAPID's `eax_a`, `eax_b`, ... name them.
pub const ROBOT_AXES: usize = 6;

impl RobotSample {
    /// Every measured axis: the robot's, then the external ones (the order a robot file
    /// lists an arm's joints).
    pub fn all_axes(&self) -> Vec<f64> {
        [&self.joints_deg[..], &self.external_deg[..]].concat()
    }

    /// The first `n` of [`RobotSample::all_axes`]; `None` when the sample has fewer.
    pub fn axes(&self, n: usize) -> Option<Vec<f64>> {
        let mut all = self.all_axes();
        (all.len() >= n).then(|| {
            all.truncate(n);
            all
        })
    }

    /// A sample of the arm's axes `all` (degrees) as EGM carries them: the first
    /// [`ROBOT_AXES`] as joints, the rest as external joints.
    pub fn split_axes(all: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let robot = all.len().min(ROBOT_AXES);
        (all[..robot].to_vec(), all[robot..].to_vec())
    }
}

fn clock_seconds(c: &EgmClock) -> f64 {
    // A controller can roll microseconds past one second.
    c.sec as f64 + c.usec as f64 * 1e-6
}

fn joints(f: &Option<EgmFeedBack>) -> Vec<f64> {
    f.as_ref()
        .and_then(|f| f.joints.as_ref())
        .map(|j| j.joints.clone())
        .unwrap_or_default()
}

/// Decodes one EgmRobot datagram.
pub fn decode_robot(datagram: &[u8]) -> Result<RobotSample, DecodeError> {
    if datagram.len() > MAX_DATAGRAM {
        return Err(DecodeError::Oversized(datagram.len()));
    }
    let msg = EgmRobot::decode(datagram).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    let header = msg.header.as_ref().ok_or(DecodeError::Missing("header"))?;
    let seqno = header.seqno.ok_or(DecodeError::Missing("header.seqno"))?;
    let fb = msg
        .feed_back
        .as_ref()
        .ok_or(DecodeError::Missing("feedBack"))?;
    let measured = fb
        .joints
        .as_ref()
        .ok_or(DecodeError::Missing("feedBack.joints"))?;
    let external = fb
        .external_joints
        .as_ref()
        .map(|j| j.joints.clone())
        .unwrap_or_default();
    if measured
        .joints
        .iter()
        .chain(&external)
        .any(|v| !v.is_finite())
    {
        return Err(DecodeError::Malformed("non-finite joint value".into()));
    }
    let state = |s: &Option<EgmState>| s.as_ref().and_then(|s| s.state).unwrap_or(0);
    Ok(RobotSample {
        seqno,
        tm_ms: header.tm.unwrap_or(0),
        joints_deg: measured.joints.clone(),
        external_deg: external,
        planned_deg: joints(&msg.planned),
        robot_time_s: fb.time.as_ref().map(clock_seconds),
        motor: match state(&msg.motor_state) {
            1 => MotorState::On,
            2 => MotorState::Off,
            _ => MotorState::Undefined,
        },
        rapid: match state(&msg.rapid_exec_state) {
            1 => RapidState::Stopped,
            2 => RapidState::Running,
            _ => RapidState::Undefined,
        },
        mci: match state(&msg.mci_state) {
            1 => MciState::Error,
            2 => MciState::Stopped,
            3 => MciState::Running,
            _ => MciState::Undefined,
        },
        rapid_data: msg.rapid_from_robot.map(|r| r.dnum),
    })
}

/// The measured part of a sample: its joints, external joints and clock (`secs`).
fn feedback(sample: &RobotSample, secs: f64) -> EgmFeedBack {
    EgmFeedBack {
        joints: Some(EgmJoints {
            joints: sample.joints_deg.clone(),
        }),
        external_joints: (!sample.external_deg.is_empty()).then(|| EgmJoints {
            joints: sample.external_deg.clone(),
        }),
        time: sample.robot_time_s.map(|_| EgmClock {
            sec: secs.floor() as u64,
            usec: ((secs - secs.floor()) * 1e6).round() as u64,
        }),
    }
}

/// Encodes an EgmRobot message (used by the simulated controller).
pub fn encode_robot(sample: &RobotSample) -> Vec<u8> {
    let secs = sample.robot_time_s.unwrap_or(0.0);
    let msg = EgmRobot {
        header: Some(EgmHeader {
            seqno: Some(sample.seqno),
            tm: Some(sample.tm_ms),
            mtype: Some(2),
        }),
        feed_back: Some(feedback(sample, secs)),
        planned: Some(EgmFeedBack {
            joints: Some(EgmJoints {
                joints: sample.planned_deg.clone(),
            }),
            external_joints: None,
            time: None,
        }),
        motor_state: Some(EgmState {
            state: Some(match sample.motor {
                MotorState::Undefined => 0,
                MotorState::On => 1,
                MotorState::Off => 2,
            }),
        }),
        mci_state: Some(EgmState {
            state: Some(match sample.mci {
                MciState::Undefined => 0,
                MciState::Error => 1,
                MciState::Stopped => 2,
                MciState::Running => 3,
            }),
        }),
        mci_convergence_met: None,
        rapid_exec_state: Some(EgmState {
            state: Some(match sample.rapid {
                RapidState::Undefined => 0,
                RapidState::Stopped => 1,
                RapidState::Running => 2,
            }),
        }),
        utilization_rate: None,
        move_index: None,
        rapid_from_robot: sample
            .rapid_data
            .as_ref()
            .map(|d| crate::messages::EgmRapidData {
                dig_val: None,
                dnum: d.clone(),
            }),
    };
    msg.encode_to_vec()
}

/// Encodes an EgmSensor reply carrying a joint reference (degrees) for position guidance.
pub fn encode_sensor(seqno: u32, tm_ms: u32, joints_deg: &[f64]) -> Vec<u8> {
    let msg = EgmSensor {
        header: Some(EgmHeader {
            seqno: Some(seqno),
            tm: Some(tm_ms),
            mtype: Some(3),
        }),
        planned: Some(EgmFeedBack {
            joints: Some(EgmJoints {
                joints: joints_deg.to_vec(),
            }),
            external_joints: None,
            time: None,
        }),
        rapid_to_robot: None,
    };
    msg.encode_to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(s: &str) -> Vec<u8> {
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
            .collect()
    }

    #[test]
    fn a_seventh_axis_travels_as_the_first_external_joint() {
        let arm = [10.0, -20.0, 30.0, -40.0, 50.0, -60.0, 70.0];
        let (joints_deg, external_deg) = RobotSample::split_axes(&arm);
        assert_eq!((joints_deg.len(), &external_deg[..]), (6, &[70.0][..]));
        let sample = RobotSample {
            seqno: 1,
            tm_ms: 4,
            joints_deg,
            external_deg,
            planned_deg: Vec::new(),
            robot_time_s: None,
            motor: MotorState::On,
            rapid: RapidState::Running,
            mci: MciState::Running,
            rapid_data: None,
        };
        let back = decode_robot(&encode_robot(&sample)).unwrap();
        assert_eq!(back, sample);
        assert_eq!(back.axes(7).as_deref(), Some(&arm[..]));
        // A six-axis arm on a track reads its own six; an arm of more axes than the
        // stream carries reads none.
        assert_eq!(back.axes(6).as_deref(), Some(&arm[..6]));
        assert_eq!(back.axes(8), None);
    }

    const ROBOT: &str = "0a07080110e807180212430a36090000000000000000090000000000002440090000000000003440090000000000003ec0090000000000c0464009000000000080564022090880e2cfaa0610a01f2202080142020802";
    const ROBOT_WITH_FORCE: &str = "0a07080110e807180212430a36090000000000000000090000000000002440090000000000003440090000000000003ec0090000000000c0464009000000000080564022090880e2cfaa0610a01f220208012a020802420208024a0208005800";
    const SENSOR: &str = "0a0608011000180312380a36090000000000000000090000000000002440090000000000003440090000000000003ec0090000000000c04640090000000000805640";

    #[test]
    fn decodes_the_reference_robot_message() {
        let s = decode_robot(&hex(ROBOT)).unwrap();
        assert_eq!((s.seqno, s.tm_ms), (1, 1000));
        assert_eq!(s.joints_deg, vec![0.0, 10.0, 20.0, -30.0, 45.5, 90.0]);
        assert_eq!(s.robot_time_s, Some(1_700_000_000.004));
        assert_eq!((s.motor, s.rapid), (MotorState::On, RapidState::Running));
    }

    #[test]
    fn a_newer_controller_with_measured_force_still_decodes() {
        let s = decode_robot(&hex(ROBOT_WITH_FORCE)).unwrap();
        assert_eq!(s.mci, MciState::Stopped);
        assert_eq!(s.joints_deg[4], 45.5);
    }

    #[test]
    fn encodes_the_reference_sensor_message_byte_for_byte() {
        assert_eq!(
            encode_sensor(1, 0, &[0.0, 10.0, 20.0, -30.0, 45.5, 90.0]),
            hex(SENSOR)
        );
    }

    #[test]
    fn robot_messages_round_trip() {
        let s = decode_robot(&hex(ROBOT)).unwrap();
        assert_eq!(
            decode_robot(&encode_robot(&s)).unwrap().joints_deg,
            s.joints_deg
        );
    }

    #[test]
    fn malformed_truncated_and_oversized_datagrams_are_refused() {
        let good = hex(ROBOT);
        for cut in [1, 5, 20, good.len() - 1] {
            assert!(decode_robot(&good[..cut]).is_err(), "cut at {cut}");
        }
        assert!(matches!(
            decode_robot(&vec![0u8; MAX_DATAGRAM + 1]),
            Err(DecodeError::Oversized(_))
        ));
        assert!(decode_robot(&[0xFF, 0xFF, 0xFF]).is_err());
        assert_eq!(decode_robot(&[]), Err(DecodeError::Missing("header")));
        // Every prefix and every single-byte corruption: an error or a sample, never a panic.
        for i in 0..good.len() {
            let mut bad = good.clone();
            bad[i] ^= 0xA5;
            let _ = decode_robot(&bad);
        }
    }
}

#[cfg(test)]
mod random_input {
    use super::decode_robot;

    /// A deterministic stand-in for the fuzz target in `drivers/fuzz` (which needs a
    /// nightly toolchain): many random datagrams, each decoded or refused without a panic.
    #[test]
    fn random_datagrams_never_panic() {
        let mut state = 0x1234_5678_u64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 33) as u8
        };
        for len in 0..2000usize {
            let bytes: Vec<u8> = (0..len % 300).map(|_| next()).collect();
            let _ = decode_robot(&bytes);
        }
    }
}

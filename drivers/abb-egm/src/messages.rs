//! EGM protocol messages (package `abb.egm`, proto2), written by hand with prost's derive so
//! that no protoc and no build script are needed. Field numbers follow ABB's `egm.proto`.
//!
//! `EgmRobot` field 9 (`measuredForce`) is deliberately not declared: its layout changed
//! between RobotWare versions, and a declared field with the wrong wire type makes the whole
//! datagram fail to decode; undeclared, it is skipped like any unknown field. Repeated
//! doubles are unpacked, as ABB's own encoders write them.

/// Header of every message.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmHeader {
    /// Sequence number, +1 per message from each sender.
    #[prost(uint32, optional, tag = "1")]
    pub seqno: Option<u32>,
    /// Sender's time stamp, ms.
    #[prost(uint32, optional, tag = "2")]
    pub tm: Option<u32>,
    /// 2 = DATA (robot), 3 = CORRECTION (sensor), 4 = PATH_CORRECTION.
    #[prost(int32, optional, tag = "3")]
    pub mtype: Option<i32>,
}

/// Controller wall clock at the measurement.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmClock {
    #[prost(uint64, required, tag = "1")]
    pub sec: u64,
    #[prost(uint64, required, tag = "2")]
    pub usec: u64,
}

/// Joint values: degrees (mm for linear axes).
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmJoints {
    #[prost(double, repeated, packed = "false", tag = "1")]
    pub joints: Vec<f64>,
}

/// Measured (feedback) or planned position.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmFeedBack {
    #[prost(message, optional, tag = "1")]
    pub joints: Option<EgmJoints>,
    #[prost(message, optional, tag = "3")]
    pub external_joints: Option<EgmJoints>,
    #[prost(message, optional, tag = "4")]
    pub time: Option<EgmClock>,
}

/// A state enumeration wrapped in a message (motor, MCI or RAPID execution state).
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmState {
    #[prost(int32, optional, tag = "1")]
    pub state: Option<i32>,
}

/// RAPID data passed with the stream (`RAPIDfromRobot` / `RAPIDtoRobot`).
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmRapidData {
    #[prost(bool, optional, tag = "1")]
    pub dig_val: Option<bool>,
    #[prost(double, repeated, packed = "false", tag = "2")]
    pub dnum: Vec<f64>,
}

/// Controller to sensor, every cycle.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmRobot {
    #[prost(message, optional, tag = "1")]
    pub header: Option<EgmHeader>,
    #[prost(message, optional, tag = "2")]
    pub feed_back: Option<EgmFeedBack>,
    #[prost(message, optional, tag = "3")]
    pub planned: Option<EgmFeedBack>,
    #[prost(message, optional, tag = "4")]
    pub motor_state: Option<EgmState>,
    #[prost(message, optional, tag = "5")]
    pub mci_state: Option<EgmState>,
    #[prost(bool, optional, tag = "6")]
    pub mci_convergence_met: Option<bool>,
    #[prost(message, optional, tag = "8")]
    pub rapid_exec_state: Option<EgmState>,
    #[prost(double, optional, tag = "10")]
    pub utilization_rate: Option<f64>,
    #[prost(uint32, optional, tag = "11")]
    pub move_index: Option<u32>,
    #[prost(message, optional, tag = "13")]
    pub rapid_from_robot: Option<EgmRapidData>,
}

/// Sensor to controller (position guidance).
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmSensor {
    #[prost(message, optional, tag = "1")]
    pub header: Option<EgmHeader>,
    #[prost(message, optional, tag = "2")]
    pub planned: Option<EgmFeedBack>,
    #[prost(message, optional, tag = "4")]
    pub rapid_to_robot: Option<EgmRapidData>,
}

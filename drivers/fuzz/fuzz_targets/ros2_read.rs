#![no_main]
//! Any bytes as a ROS 2 bag or a CDR payload: read or refused, never a panic or an abort;
//! and any bytes as a log to export.
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    use cablecal_log::ros2;
    let _ = ros2::decode_joint_state(data);
    let _ = ros2::decode_float64(data);
    let mut file = b"\x89MCAP0\r\n".to_vec();
    file.extend_from_slice(data);
    for bytes in [data, &file[..]] {
        if ros2::is_ros2_bag(bytes) {
            let names = ["joint_1".to_string(), "joint_2".to_string()];
            let _ = ros2::read_bag(bytes, ros2::JOINT_TOPIC, ros2::LENGTH_TOPIC, &names);
            let _ = cablecal_log::ros2_static::bag_run(bytes);
        }
        let _ = ros2::export(bytes, &["joint_1".to_string()]);
    }
});

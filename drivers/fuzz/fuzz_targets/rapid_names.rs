#![no_main]
//! Hostile names and RAPID text. Any bytes, cut at NUL bytes into names, become target,
//! module, routine and comment names of a written module: the module is of the written
//! form (`check_module`), holds no PROC but its own, and reads back to the same names and
//! numbers. The same bytes as a RAPID file (UTF-8 or ISO 8859-1) are read or refused,
//! never a panic.
use cablecal_export::rapid::{
    JointTarget, RapidName, Visit, check_module, decode_text, module, parse_joint_targets,
    unique_names,
};

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = parse_joint_targets(&decode_text(data.to_vec()), "fuzz.mod");
    let text = String::from_utf8_lossy(data);
    let raw: Vec<&str> = text.split('\0').take(64).collect();
    let names = unique_names(&raw);
    let targets: Vec<JointTarget> = names
        .iter()
        .enumerate()
        .map(|(k, name)| JointTarget {
            name: name.clone(),
            joints_deg: vec![k as f64, -0.5, 1e-6, 179.999999, -9e8, 0.25],
            external: Vec::new(),
            line: 0,
            note: Some(raw[k].to_string()),
        })
        .collect();
    let id = |s: &str| RapidName::sanitised(s);
    let visit = Visit {
        routine: id(raw[0]),
        speed: id("v200"),
        zone: id("fine"),
        tool: id(raw[raw.len() - 1]),
    };
    let header: Vec<String> = raw.iter().map(|s| s.to_string()).collect();
    let written = module(&id(raw[0]), &header, &targets, Some(&visit)).expect("unique names");
    check_module(&written).expect("the written form");
    let back = parse_joint_targets(&written, "written.mod").expect("reads back");
    assert_eq!(back.len(), targets.len());
    for (a, b) in targets.iter().zip(&back) {
        assert_eq!(a.name, b.name);
        for (x, y) in a.joints_deg.iter().zip(&b.joints_deg) {
            assert!((x - y).abs() <= 5e-7, "{x} vs {y}");
        }
    }
});

#![no_main]
//! Any bytes as a cable CSV (RobotCali's layout, or any columns named q1..q6 and L), with
//! every delimiter and decimal convention: read or refused with a message, never a panic;
//! and what is read holds only finite numbers within the robot's joint limits.
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    use cablecal_core::input::{CsvFormat, parse_csv_with};
    let text = String::from_utf8_lossy(data);
    let limits = [
        (-165.0, 165.0),
        (-110.0, 110.0),
        (-110.0, 70.0),
        (-160.0, 160.0),
        (-120.0, 120.0),
        (-400.0, 400.0),
    ];
    for format in [
        CsvFormat::default(),
        CsvFormat {
            delimiter: Some(b';'),
            decimal_comma: Some(true),
        },
        CsvFormat {
            delimiter: Some(b','),
            decimal_comma: Some(false),
        },
    ] {
        let Ok(set) = parse_csv_with(&text, "fuzz.csv", &limits, "1", format) else {
            continue;
        };
        for p in &set.points {
            assert!(p.length.is_finite(), "length {}", p.length);
            for (q, (lo, hi)) in p.q.iter().zip(limits) {
                let deg = q.to_degrees();
                assert!(
                    deg.is_finite() && deg >= lo - 1e-9 && deg <= hi + 1e-9,
                    "joint {deg}"
                );
            }
            assert!(p.xyz.iter().flatten().all(|v| v.is_finite()));
            assert!(p.session < set.sessions.len() && p.group < set.groups.len().max(1));
        }
    }
    let _ = cablecal_export::joints_csv::joint_rows(&text, true);
});

//! The daemon's MCAP logs as calibration input: their stored points, or points re-derived
//! from the raw streams (the log format itself is `cablecal-log`).

use super::{Dataset, InputError, Loaded, Point};
use cablecal_log::measure::Measured;
use cablecal_log::reader::{read_log, rederive};

/// The points of a log file as a dataset; notes (a cut-off file) and the log's guess of the
/// cable attachment point are returned beside it.
pub fn load(path: &str, rederived: bool) -> Result<Loaded, InputError> {
    let bytes =
        std::fs::read(path).map_err(|e| InputError::file(path, format!("cannot read: {e}")))?;
    let log = read_log(&bytes, rederived).map_err(|e| InputError::file(path, e.to_string()))?;
    let mut notes = Vec::new();
    if let Some(why) = &log.cut_off {
        notes.push(format!(
            "{path}: the file ends early ({why}); using its {} complete points",
            log.points.len()
        ));
    }
    let session = log
        .run
        .as_ref()
        .map(|r| r.session.clone())
        .unwrap_or_default();
    let tool = log.run.as_ref().and_then(|r| r.tool_mm);
    let mut data = Dataset::default();
    let measured: Vec<(String, Measured)> = if rederived {
        rederive(&log)
            .into_iter()
            .map(|(_, m)| (session.clone(), m))
            .collect()
    } else {
        log.points
            .into_iter()
            .map(|p| (p.session, p.measured))
            .collect()
    };
    for (label, m) in measured {
        let session = data.session_index(&label);
        data.points.push(Point {
            q: m.joints_deg.iter().map(|v| v.to_radians()).collect(),
            length: m.length,
            session,
            xyz: None,
            group: 0,
        });
    }
    Ok(Loaded {
        data,
        notes,
        tool_mm: tool,
    })
}

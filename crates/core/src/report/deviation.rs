//! How far each free parameter of a fit moved from nominal, in display units, with its
//! standard deviation: the figures behind `deviation_from_nominal`, `sigma` and the
//! parameter plot.

use crate::calib::params::Layout;
use crate::calib::pipeline::MethodRun;

/// One free parameter's move.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Deviation {
    /// The parameter's name (`a2`, `theta3`, ...).
    pub(crate) name: String,
    /// `mm` or `deg`.
    pub(crate) unit: &'static str,
    /// Calibrated minus nominal, in `unit`.
    pub(crate) value: f64,
    /// Its standard deviation in `unit`, where the fit has a covariance.
    pub(crate) sigma: Option<f64>,
    /// Whether it belongs to the cell (anchor, zero offsets, gain, tracker setups) rather
    /// than to the arm.
    pub(crate) cell: bool,
}

impl Deviation {
    /// `NAME_UNIT`, the key of the JSON maps.
    pub(crate) fn key(&self) -> String {
        format!("{}_{}", self.name, self.unit)
    }
}

/// The moves of `free` from `nominal` to `x`.
pub(crate) fn deviations(
    layout: &Layout,
    nominal: &[f64],
    x: &[f64],
    free: &[usize],
) -> Vec<Deviation> {
    free.iter()
        .map(|&j| Deviation {
            name: layout.params()[j].name.clone(),
            unit: layout.unit(j),
            value: layout.display_value(j, x) - layout.display_value(j, nominal),
            sigma: None,
            cell: layout.params()[j].spec.cell,
        })
        .collect()
}

/// The moves of a method's run, with the standard deviations of its uncertainty.
pub(crate) fn run_deviations(layout: &Layout, nominal: &[f64], run: &MethodRun) -> Vec<Deviation> {
    let mut out = deviations(layout, nominal, &run.x, &run.free);
    if let Some(u) = &run.uncertainty {
        for (d, &j) in out.iter_mut().zip(&run.free) {
            d.sigma = u
                .free
                .iter()
                .position(|&f| f == j)
                .map(|k| u.sigma[k] * layout.display_scale(j));
        }
    }
    out
}

//! Typed value parsers of the options whose values are more than a word: each turns the
//! text into the setting it stands for, or says what was expected (clap then exits 2
//! naming the option).

use cablecal_core::calib::method::PriorSettings;
use cablecal_core::calib::params::{Group, Measurement, TrackerSigma};
use cablecal_core::calib::pipeline::PriorChoice;
use clap::builder::{PossibleValuesParser, TypedValueParser};

/// `--measurement`: the kinds by their contract names (listed in `--help`).
pub(crate) fn measurement() -> impl TypedValueParser<Value = Measurement> {
    PossibleValuesParser::new(Measurement::ALL.map(Measurement::name))
        .try_map(|s| Measurement::parse(&s).ok_or_else(|| format!("unknown measurement {s:?}")))
}

/// `--fix`: the parameter groups a user may pin.
pub(crate) fn fixed_group() -> impl TypedValueParser<Value = Group> {
    PossibleValuesParser::new(["dh", "p0", "tool", "offsets"])
        .try_map(|s| Group::parse(&s).ok_or_else(|| format!("unknown group {s:?}")))
}

/// `--prior`: `auto`, `none` or `SIGMA_MM,SIGMA_DEG`.
pub(crate) fn prior(text: &str) -> Result<PriorChoice, String> {
    match text {
        "auto" => return Ok(PriorChoice::Auto),
        "none" => return Ok(PriorChoice::Given(None)),
        _ => {}
    }
    match two_positive(text) {
        Some(Ok((sigma_mm, sigma_deg))) => Ok(PriorChoice::Given(Some(PriorSettings {
            sigma_mm,
            sigma_deg,
            ..PriorSettings::default()
        }))),
        Some(Err(())) => Err("expected two positive numbers, auto or none".into()),
        None => Err("expected SIGMA_MM,SIGMA_DEG, auto or none".into()),
    }
}

/// `--sigma MM,DEG`.
pub(crate) fn sigma(text: &str) -> Result<TrackerSigma, String> {
    match two_positive(text) {
        Some(Ok((mm, deg))) => Ok(TrackerSigma { mm, deg }),
        Some(Err(())) => Err("expected two positive numbers".into()),
        None => Err("expected MM,DEG".into()),
    }
}

/// `A,B` as two positive finite numbers: `None` when it is not two comma-separated
/// fields, `Some(Err(()))` when a field is not such a number.
fn two_positive(text: &str) -> Option<Result<(f64, f64), ()>> {
    let parse = |s: &str| {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v > 0.0)
    };
    match text.split(',').collect::<Vec<_>>().as_slice() {
        [a, b] => Some(parse(a).zip(parse(b)).ok_or(())),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_prior_is_auto_none_or_two_positive_spreads() {
        assert_eq!(prior("auto"), Ok(PriorChoice::Auto));
        assert_eq!(prior("none"), Ok(PriorChoice::Given(None)));
        let Ok(PriorChoice::Given(Some(p))) = prior("10, 1") else {
            panic!("10,1 is a prior");
        };
        assert_eq!((p.sigma_mm, p.sigma_deg), (10.0, 1.0));
        for wrong in ["0,1", "10,-1", "10,NaN", "10,inf", "a,b"] {
            assert!(prior(wrong).unwrap_err().contains("positive"), "{wrong}");
        }
        for wrong in ["10", "1,2,3", ""] {
            assert!(prior(wrong).unwrap_err().contains("SIGMA_MM"), "{wrong}");
        }
    }

    #[test]
    fn a_sigma_is_two_positive_numbers() {
        assert_eq!(
            sigma("0.05,0.02"),
            Ok(TrackerSigma {
                mm: 0.05,
                deg: 0.02
            })
        );
        assert!(sigma("0,1").unwrap_err().contains("positive"));
        assert!(sigma("0.1").unwrap_err().contains("MM,DEG"));
    }

    #[test]
    fn kinds_and_groups_parse_to_their_types() {
        let cmd = clap::Command::new("t");
        let m = measurement()
            .parse_ref(&cmd, None, "pose".as_ref())
            .unwrap();
        assert_eq!(m, Measurement::Pose);
        assert!(
            measurement()
                .parse_ref(&cmd, None, "laser".as_ref())
                .is_err()
        );
        let g = fixed_group().parse_ref(&cmd, None, "p0".as_ref()).unwrap();
        assert_eq!(g, Group::P0);
        assert!(
            fixed_group()
                .parse_ref(&cmd, None, "gain".as_ref())
                .is_err()
        );
    }
}

//! Physical dimensions and units: every quantity in a study is normalised to
//! SI (m, N, Pa, rad) when it is checked.
//!
//! Units with a power-of-ten factor are applied to the decimal literal
//! *before* it is rounded to a float, so `25.055 mm` and `0.025055 m` give the
//! same bits (and hit the same cache entry).

use serde::{Deserialize, Serialize};
use std::fmt;

/// A physical dimension as exponents of length, force and angle.
///
/// Pressure is force / length², area is length², so the algebra of claims
/// (`peak / peak`, `force / area`) is checked by adding exponents.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
pub struct Dimension {
    /// Exponent of length.
    pub length: i8,
    /// Exponent of force.
    pub force: i8,
    /// Exponent of angle.
    pub angle: i8,
}

impl Dimension {
    /// A pure number.
    pub const NONE: Dimension = Dimension::new(0, 0, 0);
    /// Length (m).
    pub const LENGTH: Dimension = Dimension::new(1, 0, 0);
    /// Area (m²).
    pub const AREA: Dimension = Dimension::new(2, 0, 0);
    /// Force (N).
    pub const FORCE: Dimension = Dimension::new(0, 1, 0);
    /// Pressure or modulus (Pa).
    pub const PRESSURE: Dimension = Dimension::new(-2, 1, 0);
    /// Plane angle (rad).
    pub const ANGLE: Dimension = Dimension::new(0, 0, 1);
    /// Stiffness (N/m).
    pub const STIFFNESS: Dimension = Dimension::new(-1, 1, 0);
    /// A contact penalty: pressure per unit penetration (Pa/m).
    pub const PENALTY: Dimension = Dimension::new(-3, 1, 0);

    /// A dimension from its exponents.
    pub const fn new(length: i8, force: i8, angle: i8) -> Self {
        Dimension {
            length,
            force,
            angle,
        }
    }

    /// The dimension of a product.
    pub fn times(self, o: Dimension) -> Dimension {
        Dimension::new(
            self.length + o.length,
            self.force + o.force,
            self.angle + o.angle,
        )
    }

    /// The dimension of a quotient.
    pub fn per(self, o: Dimension) -> Dimension {
        Dimension::new(
            self.length - o.length,
            self.force - o.force,
            self.angle - o.angle,
        )
    }

    /// A word for the dimension, for messages.
    pub fn name(self) -> String {
        match self {
            Dimension::NONE => "a pure number".into(),
            Dimension::LENGTH => "a length".into(),
            Dimension::AREA => "an area".into(),
            Dimension::FORCE => "a force".into(),
            Dimension::PRESSURE => "a pressure".into(),
            Dimension::ANGLE => "an angle".into(),
            Dimension::STIFFNESS => "a stiffness".into(),
            Dimension::PENALTY => "a contact penalty (pressure per length)".into(),
            d => format!("m^{} N^{} rad^{}", d.length, d.force, d.angle),
        }
    }

    /// Units a user may write for this dimension, for hints.
    pub fn example_units(self) -> &'static str {
        match self {
            Dimension::NONE => "no unit, or %",
            Dimension::LENGTH => "mm, cm, m, um",
            Dimension::AREA => "mm2, cm2, m2",
            Dimension::FORCE => "N, kN, %BW",
            Dimension::PRESSURE => "Pa, kPa, MPa, GPa",
            Dimension::ANGLE => "deg, rad",
            Dimension::PENALTY => "MPa/mm, N/mm3, Pa/m",
            _ => "SI units",
        }
    }

    /// The unit in which values of this dimension are shown in tables.
    pub fn display_unit(self) -> (&'static str, f64) {
        match self {
            Dimension::LENGTH => ("mm", 1e3),
            Dimension::AREA => ("mm2", 1e6),
            Dimension::FORCE => ("N", 1.0),
            Dimension::PRESSURE => ("MPa", 1e-6),
            Dimension::ANGLE => ("deg", 180.0 / std::f64::consts::PI),
            Dimension::STIFFNESS => ("N/mm", 1e-3),
            Dimension::PENALTY => ("MPa/mm", 1e-9),
            _ => ("", 1.0),
        }
    }
}

impl fmt::Display for Dimension {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}

/// How a unit turns a written number into SI.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Scale {
    /// Multiply by 10^k, applied in decimal before rounding.
    Pow10(i32),
    /// Multiply by a factor (angles).
    Factor(f64),
    /// Percent of the specimen's body weight.
    BodyWeight,
}

const UNITS: &[(&str, Dimension, Scale)] = &[
    ("m", Dimension::LENGTH, Scale::Pow10(0)),
    ("cm", Dimension::LENGTH, Scale::Pow10(-2)),
    ("mm", Dimension::LENGTH, Scale::Pow10(-3)),
    ("um", Dimension::LENGTH, Scale::Pow10(-6)),
    ("m2", Dimension::AREA, Scale::Pow10(0)),
    ("m^2", Dimension::AREA, Scale::Pow10(0)),
    ("cm2", Dimension::AREA, Scale::Pow10(-4)),
    ("cm^2", Dimension::AREA, Scale::Pow10(-4)),
    ("mm2", Dimension::AREA, Scale::Pow10(-6)),
    ("mm^2", Dimension::AREA, Scale::Pow10(-6)),
    ("N", Dimension::FORCE, Scale::Pow10(0)),
    ("kN", Dimension::FORCE, Scale::Pow10(3)),
    ("Pa", Dimension::PRESSURE, Scale::Pow10(0)),
    ("kPa", Dimension::PRESSURE, Scale::Pow10(3)),
    ("MPa", Dimension::PRESSURE, Scale::Pow10(6)),
    ("GPa", Dimension::PRESSURE, Scale::Pow10(9)),
    ("rad", Dimension::ANGLE, Scale::Factor(1.0)),
    (
        "deg",
        Dimension::ANGLE,
        Scale::Factor(std::f64::consts::PI / 180.0),
    ),
    ("Pa/m", Dimension::PENALTY, Scale::Pow10(0)),
    ("MPa/mm", Dimension::PENALTY, Scale::Pow10(9)),
    ("N/mm3", Dimension::PENALTY, Scale::Pow10(9)),
    ("N/mm^3", Dimension::PENALTY, Scale::Pow10(9)),
    ("%", Dimension::NONE, Scale::Pow10(-2)),
    ("%BW", Dimension::FORCE, Scale::BodyWeight),
];

/// Every unit name the language knows, for "did you mean".
pub fn unit_names() -> impl Iterator<Item = &'static str> {
    UNITS.iter().map(|u| u.0)
}

/// The dimension of a unit, if the unit exists.
pub fn unit_dimension(unit: &str) -> Option<Dimension> {
    UNITS.iter().find(|u| u.0 == unit).map(|u| u.1)
}

/// Why a number could not be converted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UnitError {
    /// The unit is not known.
    #[error("unknown unit `{0}`")]
    UnknownUnit(String),
    /// `%BW` used where no body weight is defined.
    #[error("`%BW` needs a body weight")]
    NoBodyWeight,
    /// The number text is not a finite number.
    #[error("`{0}` is not a finite number")]
    BadNumber(String),
}

/// Convert a written number and unit to an SI value and its dimension.
///
/// `body_weight` (N) is needed only for `%BW`.
pub fn to_si(
    number: &str,
    unit: Option<&str>,
    body_weight: Option<f64>,
) -> Result<(f64, Dimension), UnitError> {
    let Some(unit) = unit else {
        return Ok((parse_decimal(number, 0)?, Dimension::NONE));
    };
    let (_, dim, scale) = UNITS
        .iter()
        .find(|u| u.0 == unit)
        .ok_or_else(|| UnitError::UnknownUnit(unit.to_string()))?;
    let value = match scale {
        Scale::Pow10(k) => parse_decimal(number, *k)?,
        Scale::Factor(f) => parse_decimal(number, 0)? * f,
        Scale::BodyWeight => {
            parse_decimal(number, -2)? * body_weight.ok_or(UnitError::NoBodyWeight)?
        }
    };
    Ok((value, *dim))
}

/// Parse a decimal literal times 10^shift with a single correct rounding.
fn parse_decimal(text: &str, shift: i32) -> Result<f64, UnitError> {
    let bad = || UnitError::BadNumber(text.to_string());
    let (mantissa, exp) = match text.find(['e', 'E']) {
        Some(i) => (&text[..i], text[i + 1..].parse::<i32>().map_err(|_| bad())?),
        None => (text, 0),
    };
    let total = exp.checked_add(shift).ok_or_else(bad)?;
    let v: f64 = format!("{mantissa}e{total}").parse().map_err(|_| bad())?;
    if v.is_finite() { Ok(v) } else { Err(bad()) }
}

/// Format an SI value in the display unit of its dimension, e.g. `13.6 MPa`.
pub fn format_si(value: f64, dim: Dimension) -> String {
    let (unit, factor) = dim.display_unit();
    let v = value * factor;
    let text = format_number(v);
    if unit.is_empty() {
        text
    } else {
        format!("{text} {unit}")
    }
}

/// A compact number: up to 6 significant digits, no trailing zeros.
pub fn format_number(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let mag = v.abs();
    if !(1e-3..1e6).contains(&mag) {
        return format!("{v:.3e}");
    }
    let decimals = (5 - mag.log10().floor() as i32).clamp(0, 8) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_length_in_other_units_has_the_same_bits() {
        let (a, _) = to_si("25.055", Some("mm"), None).unwrap();
        let (b, _) = to_si("0.025055", Some("m"), None).unwrap();
        let (c, _) = to_si("2.5055", Some("cm"), None).unwrap();
        assert_eq!(a.to_bits(), b.to_bits());
        assert_eq!(a.to_bits(), c.to_bits());
        let (d, _) = to_si("1000", Some("mm"), None).unwrap();
        assert_eq!(d, 1.0);
        let (e, _) = to_si("13.6", Some("MPa"), None).unwrap();
        assert_eq!(e, 13.6e6);
        let (f, _) = to_si("2.5e-2", Some("GPa"), None).unwrap();
        assert_eq!(f, 25e6);
    }

    #[test]
    fn body_weight_and_angles() {
        let (f, d) = to_si("250", Some("%BW"), Some(800.0)).unwrap();
        assert_eq!((f, d), (2000.0, Dimension::FORCE));
        assert_eq!(to_si("1", Some("%BW"), None), Err(UnitError::NoBodyWeight));
        let (a, d) = to_si("180", Some("deg"), None).unwrap();
        assert!((a - std::f64::consts::PI).abs() < 1e-15 && d == Dimension::ANGLE);
        assert!(matches!(
            to_si("1", Some("furlong"), None),
            Err(UnitError::UnknownUnit(_))
        ));
        assert!(matches!(
            to_si("1e999", None, None),
            Err(UnitError::BadNumber(_))
        ));
    }

    #[test]
    fn dimension_algebra() {
        assert_eq!(Dimension::FORCE.per(Dimension::AREA), Dimension::PRESSURE);
        assert_eq!(
            Dimension::PRESSURE.per(Dimension::PRESSURE),
            Dimension::NONE
        );
        assert_eq!(format_si(13.6e6, Dimension::PRESSURE), "13.6 MPa");
        assert_eq!(format_si(0.025055, Dimension::LENGTH), "25.055 mm");
    }
}

/// The solver's units — mm, N, MPa, and degrees for the geometry's angles —
/// and the one conversion between them and the study's SI (m, N, Pa, rad).
/// The typed study model ([`super::typed`]) converts every input with it;
/// stages convert their metrics back with it.
pub mod solver {
    /// Millimetres per metre.
    pub const MM_PER_M: f64 = 1e3;

    /// A length: m → mm.
    pub fn length(m: f64) -> f64 {
        m * MM_PER_M
    }

    /// A pressure or modulus: Pa → MPa.
    pub fn pressure(pa: f64) -> f64 {
        pa * 1e-6
    }

    /// A contact penalty: Pa/m → MPa/mm.
    pub fn penalty(pa_per_m: f64) -> f64 {
        pa_per_m / 1e9
    }

    /// An angle: rad → deg.
    pub fn degrees(rad: f64) -> f64 {
        rad.to_degrees()
    }

    /// A length back to SI: mm → m.
    pub fn length_si(mm: f64) -> f64 {
        mm / MM_PER_M
    }

    /// A position on the knee's sensor plane back to SI: mm → m, as the
    /// factor 1e-3 (which can differ from [`length_si`]'s division in the
    /// last bit; the film's sensel layout is built on it).
    pub fn position_si(mm: f64) -> f64 {
        mm * 1e-3
    }

    /// A pressure back to SI: MPa → Pa.
    pub fn pressure_si(mpa: f64) -> f64 {
        mpa * 1e6
    }

    /// An area back to SI: mm² → m².
    pub fn area_si(mm2: f64) -> f64 {
        mm2 * 1e-6
    }
}

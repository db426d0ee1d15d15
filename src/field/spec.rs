//! User specifications of the field, as given on the command line.
//!
//! - direction: `boundary` | `boundary-nearest` | `global` | `global:UX,UY,UZ,VX,VY,VZ` |
//!   `cylindrical` | `cylindrical:PX,PY,PZ,AX,AY,AZ` (axis point, direction;
//!   the bare form uses the z axis through the origin).
//! - size grade: `X0,Y0,Z0=D0;X1,Y1,Z1=D1`: edge length D0 at the first
//!   point, D1 at the second, linear in between along the line through them.

use glam::DVec3;
use std::str::FromStr;

/// Why a field specification could not be parsed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SpecError {
    #[error(
        "unknown directionality '{0}' (expected boundary, boundary-nearest, global[:UX,UY,UZ,VX,VY,VZ] or cylindrical[:PX,PY,PZ,AX,AY,AZ])"
    )]
    UnknownDirection(String),
    #[error("'{text}': expected {expected} comma-separated numbers, found {found}")]
    Count { text: String, expected: usize, found: usize },
    #[error("'{0}' is not a finite number")]
    Number(String),
    #[error("{0}")]
    Invalid(String),
}

/// How the directionality is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DirectionSpec {
    /// Section 5's boundary conditions with a smooth interior field.
    Boundary,
    /// Section 5's zeroth-order rule as the paper states it.
    BoundaryNearest,
    /// A fixed frame (u, v; w = u x v).
    Global { u: DVec3, v: DVec3 },
    /// Aligned with a cylinder's axis.
    Cylindrical { point: DVec3, axis: DVec3 },
}

/// How the edge length is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SizeSpec {
    /// A given uniform edge length.
    Uniform(f64),
    /// A uniform edge length giving about this many nodes.
    Auto { nodes: u32 },
    /// Linearly graded between two points.
    Graded { from: DVec3, from_size: f64, to: DVec3, to_size: f64 },
}

fn numbers(text: &str, expected: usize) -> Result<Vec<f64>, SpecError> {
    let vals: Vec<&str> = text.split(',').map(str::trim).collect();
    if vals.len() != expected {
        return Err(SpecError::Count { text: text.into(), expected, found: vals.len() });
    }
    vals.iter()
        .map(|v| match v.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(SpecError::Number(v.to_string())),
        })
        .collect()
}

impl FromStr for DirectionSpec {
    type Err = SpecError;

    fn from_str(s: &str) -> Result<Self, SpecError> {
        let (kind, args) = match s.split_once(':') {
            Some((k, a)) => (k.trim(), Some(a)),
            None => (s.trim(), None),
        };
        match (kind.to_ascii_lowercase().as_str(), args) {
            ("boundary", None) => Ok(DirectionSpec::Boundary),
            ("boundary-nearest", None) => Ok(DirectionSpec::BoundaryNearest),
            ("global", None) => Ok(DirectionSpec::Global { u: DVec3::X, v: DVec3::Y }),
            ("global", Some(a)) => {
                let n = numbers(a, 6)?;
                let u = DVec3::new(n[0], n[1], n[2]);
                let v = DVec3::new(n[3], n[4], n[5]);
                if u.length() < 1e-12 || v.length() < 1e-12 || u.normalize().cross(v.normalize()).length() < 1e-6 {
                    return Err(SpecError::Invalid(format!("global frame '{a}': u and v must be non-zero and not parallel")));
                }
                Ok(DirectionSpec::Global { u, v })
            }
            ("cylindrical", None) => Ok(DirectionSpec::Cylindrical { point: DVec3::ZERO, axis: DVec3::Z }),
            ("cylindrical", Some(a)) => {
                let n = numbers(a, 6)?;
                let axis = DVec3::new(n[3], n[4], n[5]);
                if axis.length() < 1e-12 {
                    return Err(SpecError::Invalid(format!("cylindrical '{a}': the axis direction is zero")));
                }
                Ok(DirectionSpec::Cylindrical { point: DVec3::new(n[0], n[1], n[2]), axis })
            }
            _ => Err(SpecError::UnknownDirection(s.into())),
        }
    }
}

impl SizeSpec {
    /// Parses a `--size-grade` value.
    pub fn parse_grade(s: &str) -> Result<SizeSpec, SpecError> {
        let parts: Vec<&str> = s.split(';').collect();
        if parts.len() != 2 {
            return Err(SpecError::Invalid(format!("size grade '{s}': expected two 'X,Y,Z=SIZE' points separated by ';'")));
        }
        let mut pts = Vec::new();
        for p in parts {
            let (at, size) = p.split_once('=').ok_or_else(|| SpecError::Invalid(format!("size grade point '{p}': expected X,Y,Z=SIZE")))?;
            let n = numbers(at, 3)?;
            let d = numbers(size, 1)?[0];
            if d <= 0.0 {
                return Err(SpecError::Invalid(format!("size grade point '{p}': the size must be positive")));
            }
            pts.push((DVec3::new(n[0], n[1], n[2]), d));
        }
        if pts[0].0.distance(pts[1].0) < 1e-12 {
            return Err(SpecError::Invalid(format!("size grade '{s}': the two points coincide")));
        }
        Ok(SizeSpec::Graded { from: pts[0].0, from_size: pts[0].1, to: pts[1].0, to_size: pts[1].1 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_directions() {
        assert_eq!("boundary".parse::<DirectionSpec>(), Ok(DirectionSpec::Boundary));
        assert!(matches!("global:1,0,0,0,0,1".parse::<DirectionSpec>(), Ok(DirectionSpec::Global { .. })));
        assert!(matches!("cylindrical:0,0,0,0,0,1".parse::<DirectionSpec>(), Ok(DirectionSpec::Cylindrical { .. })));
        assert!("global:1,0,0,2,0,0".parse::<DirectionSpec>().is_err());
        assert!("sideways".parse::<DirectionSpec>().is_err());
        assert!(matches!("global:1,0".parse::<DirectionSpec>(), Err(SpecError::Count { .. })));
    }

    #[test]
    fn parses_grades() {
        let g = SizeSpec::parse_grade("0,0,5.5=0.5;0,0,16=1").unwrap();
        assert_eq!(g, SizeSpec::Graded { from: DVec3::new(0.0, 0.0, 5.5), from_size: 0.5, to: DVec3::new(0.0, 0.0, 16.0), to_size: 1.0 });
        assert!(SizeSpec::parse_grade("0,0,5.5=0.5").is_err());
        assert!(SizeSpec::parse_grade("0,0,5.5=-1;0,0,1=1").is_err());
        assert!(SizeSpec::parse_grade("0,0,1=1;0,0,1=2").is_err());
    }
}

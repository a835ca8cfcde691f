//! The force compensator of Part II: Δx = H f with H(s) = H0/(τ_h s + 1), acting along given
//! task directions (the contact normal). The gain H0 is not part of it: a certificate judges
//! several H0 values and the simulation runs one per run.

use crate::input::checks::{FieldError, positive};
use serde::Serialize;

/// The compensator's filter and directions, validated.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Compensator {
    /// Filter time constant τ_h (s), > 0.
    pub tau_h_s: f64,
    /// Orthonormal directions in task coordinates, each of the task's dimension.
    pub directions_task: Vec<Vec<f64>>,
}

impl Compensator {
    /// Validates τ_h > 0 and the directions: at least one, each of `task_dim` finite components,
    /// non-zero and linearly independent of the previous ones; they are orthonormalised by
    /// Gram–Schmidt in the order given. Field names are relative: `tau_h_s`, `directions`,
    /// `directions[i]`.
    pub fn new(tau_h_s: f64, directions: &[Vec<f64>], task_dim: usize) -> Result<Self, FieldError> {
        let tau_h_s = positive("tau_h_s", tau_h_s)?;
        if directions.is_empty() {
            return Err(FieldError::new(
                "directions",
                "give at least one direction (e.g. the wall normal)",
            ));
        }
        let mut basis: Vec<Vec<f64>> = Vec::with_capacity(directions.len());
        for (i, d) in directions.iter().enumerate() {
            basis.push(orthonormal_to(&basis, d, task_dim, &format!("directions[{i}]"))?);
        }
        Ok(Self {
            tau_h_s,
            directions_task: basis,
        })
    }
}

/// `d` made unit and orthogonal to the orthonormal `basis` (one Gram–Schmidt step).
fn orthonormal_to(basis: &[Vec<f64>], d: &[f64], task_dim: usize, field: &str) -> Result<Vec<f64>, FieldError> {
    if d.len() != task_dim {
        return Err(FieldError::new(
            field,
            format!(
                "expected {task_dim} components (the task space's dimension), got {}",
                d.len()
            ),
        ));
    }
    if d.iter().any(|x| !x.is_finite()) {
        return Err(FieldError::new(field, "expected finite numbers"));
    }
    let norm = d.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut v: Vec<f64> = d.iter().map(|x| x / norm.max(f64::MIN_POSITIVE)).collect();
    for b in basis {
        let dot: f64 = v.iter().zip(b).map(|(x, y)| x * y).sum();
        v.iter_mut().zip(b).for_each(|(x, y)| *x -= dot * y);
    }
    let rest = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    // Thresholds relative to unit vectors: below them the direction carries no information
    // beyond rounding.
    if norm < 1e-12 || rest < 1e-9 {
        return Err(FieldError::new(
            field,
            "direction is zero or linearly dependent on the previous ones",
        ));
    }
    v.iter_mut().for_each(|x| *x /= rest);
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_are_orthonormalised_in_order() {
        let c = Compensator::new(0.05, &[vec![2.0, 0.0], vec![1.0, 1.0]], 2).unwrap();
        assert_eq!(c.directions_task[0], vec![1.0, 0.0]);
        let d = &c.directions_task[1];
        assert!(d[0].abs() < 1e-15 && (d[1] - 1.0).abs() < 1e-15, "{d:?}");
    }

    #[test]
    fn bad_compensators_name_the_field() {
        let field = |r: Result<Compensator, FieldError>| r.unwrap_err().field;
        assert_eq!(field(Compensator::new(0.0, &[vec![1.0, 0.0]], 2)), "tau_h_s");
        assert_eq!(field(Compensator::new(f64::NAN, &[vec![1.0, 0.0]], 2)), "tau_h_s");
        assert_eq!(field(Compensator::new(0.05, &[], 2)), "directions");
        assert_eq!(
            field(Compensator::new(0.05, &[vec![1.0, 0.0, 0.0]], 2)),
            "directions[0]"
        );
        assert_eq!(field(Compensator::new(0.05, &[vec![0.0, 0.0]], 2)), "directions[0]");
        assert_eq!(
            field(Compensator::new(0.05, &[vec![f64::INFINITY, 0.0]], 2)),
            "directions[0]"
        );
        let dependent = Compensator::new(0.05, &[vec![1.0, 0.0], vec![-3.0, 0.0]], 2);
        assert_eq!(field(dependent), "directions[1]");
    }
}

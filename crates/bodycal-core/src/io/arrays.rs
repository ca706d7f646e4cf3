//! Takes from arrays in memory (the NPZ reader, Python's `bodycal.Take`):
//! one rule for rotation matrices that are not rotations.

use crate::error::{Result, Warning, WarningKind};
use crate::maths::{Mat3, Vec3};
use crate::take::Take;

/// A rotation whose `max |RᵀR − I|` exceeds this (or with `det < 0`) is a
/// missing sample; the same tolerance as the NPZ reader.
pub const ORTHONORMAL_TOL: f64 = 0.1;

/// True for a finite matrix within [`ORTHONORMAL_TOL`] of a proper rotation.
pub fn is_rotation(m: &Mat3) -> bool {
    let e = m.transpose() * *m - Mat3::IDENTITY;
    let err = e.to_cols_array().iter().fold(0.0f64, |a, x| a.max(x.abs()));
    m.is_finite() && err <= ORTHONORMAL_TOL && m.determinant() >= 0.0
}

/// A take from in-memory rotation matrices (sensor-local to world): samples
/// with any NaN are missing; finite matrices that are not rotations (see
/// [`is_rotation`]) become missing and are counted in a warning, as in every
/// reader of rotation matrices (NPZ, Python arrays).
pub fn take_from_rotations(
    sensors: Vec<String>,
    fps: f64,
    positions: Vec<Vec3>,
    mut rotations: Vec<Mat3>,
    origin: &str,
) -> Result<Take> {
    let n_sensors = sensors.len().max(1);
    // inf is refused, not made missing with the non-rotations below
    crate::take::check_samples(
        &sensors,
        &positions,
        |i| rotations.get(i).is_some_and(|m| m.to_cols_array().iter().any(|x| x.is_infinite())),
        origin,
    )?;
    let (mut n_bad, mut first_bad) = (0usize, None);
    for (i, m) in rotations.iter_mut().enumerate() {
        if m.is_nan() || is_rotation(m) {
            continue;
        }
        n_bad += 1;
        first_bad.get_or_insert(i);
        *m = Mat3::NAN;
    }
    let labels = sensors.clone();
    let mut take = Take::new(sensors, fps, positions, rotations, origin)?;
    take.mark_missing();
    if let Some(i) = first_bad {
        let w = format!(
            "{origin}: {n_bad} sample(s) with a rotation matrix far from orthonormal \
             (max |RᵀR - I| > {ORTHONORMAL_TOL} or det < 0) treated as missing (first: frame {}, sensor {})",
            i / n_sensors,
            labels.get(i % n_sensors).map_or("?", |s| s.as_str())
        );
        take.warnings.push(Warning::new(WarningKind::Reading, w));
    }
    Ok(take)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_rotations_become_missing_with_a_warning() {
        let pos = vec![Vec3::ZERO, Vec3::ONE, Vec3::ONE];
        let rot = vec![Mat3::IDENTITY * 2.0, Mat3::IDENTITY, Mat3::from_diagonal(Vec3::new(1.0, -1.0, 1.0))];
        let take = take_from_rotations(vec!["a".into()], 10.0, pos.clone(), rot, "arrays").unwrap();
        assert!(!take.is_valid(0, 0) && take.is_valid(1, 0) && !take.is_valid(2, 0));
        assert_eq!(take.warnings.len(), 1);
        assert!(take.warnings[0].message.contains("2 sample(s)"), "{}", take.warnings[0]);
        // inf is no missing sample: an error naming the frame, as in a CSV
        let rot = vec![Mat3::IDENTITY, Mat3::IDENTITY, Mat3::from_diagonal(Vec3::splat(f64::INFINITY))];
        let e = take_from_rotations(vec!["a".into()], 10.0, pos, rot, "arrays").unwrap_err();
        assert!(e.to_string().starts_with("arrays: frame 2, sensor a: its rotation holds an infinite number"), "{e}");
    }
}

//! The slow offsets step 1 took out of its take's positions
//! ([`crate::calibrate::offsets`] fits them): what the calibration report
//! keeps of them, and how they are taken out of (and put back into) that
//! take.

use crate::maths::Vec3;
use crate::take::Take;
use rayon::prelude::*;

/// The offsets taken out of one take: per sensor of the bound take, its
/// shift `D` at every knot (m, world frame), linear between knots.
#[derive(Clone, Debug, PartialEq)]
pub struct TakeOffsets {
    /// Frames of the take the offsets belong to.
    pub frames: usize,
    /// Frames between knots (not a whole number in general).
    pub knot_frames: f64,
    /// `[sensor][knot]`.
    pub shifts: Vec<Vec<Vec3>>,
}

/// Frame `f`'s interval (the knot before it) and its weight on the knot
/// after it.
#[inline]
pub(crate) fn hat(f: usize, n: usize, h: f64) -> (usize, f64) {
    let x = f as f64 / h;
    let k = (x.floor() as usize).min(n - 2);
    (k, x - k as f64)
}

impl TakeOffsets {
    /// Sensor `s`'s shift at frame `f`.
    pub fn shift(&self, f: usize, s: usize) -> Vec3 {
        let nk = self.shifts[s].len();
        let (k, a) = hat(f, nk, self.knot_frames);
        self.shifts[s][k] * (1.0 - a) + self.shifts[s][k + 1] * a
    }

    /// Takes the offsets out of `take` (the take they were estimated on):
    /// `p ← p - D`; a missing sample stays missing.
    pub fn take_out(&self, take: &mut Take) -> crate::error::Result<()> {
        let n = take.n_sensors();
        if take.frames != self.frames || n != self.shifts.len() {
            return Err(crate::error::Error::take(
                take.origin.clone(),
                format!(
                    "the calibration's offsets are of a take of {} frames and {} sensors; this one has {} and {}",
                    self.frames,
                    self.shifts.len(),
                    take.frames,
                    n
                ),
            ));
        }
        take.positions.par_chunks_mut(n.max(1) * 1024).enumerate().for_each(|(c, rows)| {
            for (r, row) in rows.chunks_mut(n).enumerate() {
                let f = c * 1024 + r;
                for (s, p) in row.iter_mut().enumerate() {
                    if !p.x.is_nan() {
                        *p -= self.shift(f, s);
                    }
                }
            }
        });
        Ok(())
    }

    /// Rms over the frames of each sensor's shift (m).
    pub fn rms(&self) -> Vec<f64> {
        (0..self.shifts.len())
            .map(|s| {
                let sum: f64 = (0..self.frames).map(|f| self.shift(f, s).length_squared()).sum();
                (sum / self.frames.max(1) as f64).sqrt()
            })
            .collect()
    }
}

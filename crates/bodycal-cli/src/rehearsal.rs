//! When `stream` rehearses its session's solve ([`Session::rehearse`]; on
//! unless `--no-rehearse`):
//! shortly before the next frame is due, predicted from the intervals
//! between the last frames received. A frame solved after milliseconds in
//! which other work ran on its core finds the solver's code and data out of
//! the processor's caches and takes longer than one solved right after
//! another; a rehearsal [`LEAD`] before it brings them back (`bodycal-rs
//! bench --stream` measures it, docs/benchmarks.md).
//!
//! [`Session::rehearse`]: bodycal_core::live::Session::rehearse

use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// How long before the predicted frame the rehearsal starts (a rehearsal
/// itself takes 20-90 us), plus twice the intervals' spread.
pub const LEAD: Duration = Duration::from_micros(300);
/// Frames closer than this find the caches warm: no rehearsal.
pub const MIN_INTERVAL: Duration = Duration::from_millis(2);
/// Intervals the prediction looks at.
const WINDOW: usize = 15;

#[derive(Default)]
pub struct Rehearsal {
    arrivals: VecDeque<Instant>,
    next: Option<Instant>,
}

impl Rehearsal {
    /// A frame was received at `at`: the next rehearsal is planned for the
    /// median interval of the last frames after it, less [`LEAD`] and twice
    /// the intervals' median absolute deviation (a sender's jitter), and
    /// none while fewer than three intervals are known or they are under
    /// [`MIN_INTERVAL`].
    pub fn frame(&mut self, at: Instant) {
        if self.arrivals.len() > WINDOW {
            self.arrivals.pop_front();
        }
        self.arrivals.push_back(at);
        self.next = None;
        if self.arrivals.len() < 4 {
            return;
        }
        let mut iv: Vec<Duration> = self
            .arrivals
            .iter()
            .zip(self.arrivals.iter().skip(1))
            .map(|(a, b)| b.saturating_duration_since(*a))
            .collect();
        iv.sort();
        let median = iv[iv.len() / 2];
        if median < MIN_INTERVAL {
            return;
        }
        let mut dev: Vec<Duration> = iv.iter().map(|d| d.abs_diff(median)).collect();
        dev.sort();
        let lead = (LEAD + 2 * dev[dev.len() / 2]).min(median / 2);
        self.next = Some(at + median - lead);
    }

    /// When the planned rehearsal is due (None: none planned).
    pub fn due(&self) -> Option<Instant> {
        self.next
    }

    /// True once, at or after the planned time (then none is planned until
    /// the next frame).
    pub fn take_due(&mut self, now: Instant) -> bool {
        match self.next {
            Some(t) if now >= t => {
                self.next = None;
                true
            }
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn after(r: &mut Rehearsal, t0: Instant, times_us: &[u64]) {
        for &t in times_us {
            r.frame(t0 + Duration::from_micros(t));
        }
    }

    #[test]
    fn a_steady_sender_is_rehearsed_for_once_per_frame_just_before_it() {
        let t0 = Instant::now();
        let mut r = Rehearsal::default();
        after(&mut r, t0, &[0, 8333, 16667]);
        assert_eq!(r.due(), None, "two intervals are not yet a rate");
        after(&mut r, t0, &[25000]);
        let due = r.due().expect("planned");
        let ahead = (t0 + Duration::from_micros(33333)).duration_since(due);
        assert!(ahead >= LEAD && ahead <= LEAD + Duration::from_micros(10), "{ahead:?} before the frame");
        assert!(!r.take_due(due - Duration::from_micros(1)));
        assert!(r.take_due(due));
        assert!(!r.take_due(due + Duration::from_millis(5)), "once per frame");
    }

    #[test]
    fn jitter_widens_the_lead_and_fast_senders_are_not_rehearsed_for() {
        let t0 = Instant::now();
        let mut r = Rehearsal::default();
        // 10 ms apart, each off by 0.5 ms one way or the other
        after(&mut r, t0, &[0, 10500, 19500, 30500, 39500, 50500]);
        let due = r.due().unwrap();
        // the median interval (10.5 ms) after the last frame, less the lead
        // and twice the median deviation (0.5 ms)
        let ahead = (t0 + Duration::from_micros(50500 + 10500)).duration_since(due);
        assert_eq!(ahead, LEAD + Duration::from_micros(1000));
        let mut fast = Rehearsal::default();
        after(&mut fast, t0, &[0, 1000, 2000, 3000, 4000, 5000]);
        assert_eq!(fast.due(), None, "1 kHz stays warm");
        // a pause does not plan one rehearsal after another
        let mut paused = Rehearsal::default();
        after(&mut paused, t0, &[0, 8333, 16667, 25000]);
        assert!(paused.take_due(t0 + Duration::from_secs(3)));
        assert!(!paused.take_due(t0 + Duration::from_secs(4)));
    }
}

//! Binding a take to a subject (or a template): which column of the take is
//! which of the subject's sensors. The bound take has exactly the subject's
//! sensors, in the subject's order ([`crate::subject::Subject::sensors`]),
//! so that every later step indexes sensors the subject's way; a take that
//! lists its sensors in another order, or carries sensors the subject does
//! not know (ignored, with a warning), gives the same numbers.

use crate::error::{did_you_mean, Error, Result, Warning, WarningKind};
use crate::subject::template::Template;
use crate::take::Take;

/// The columns of a take that hold a subject's sensors.
#[derive(Clone, Debug)]
pub struct Binding {
    /// For each of the subject's sensors, the take's column.
    columns: Vec<usize>,
    /// The take's sensors that the subject does not know.
    extra: Vec<String>,
}

impl Binding {
    /// The take's columns of `template`'s sensors (a subject's are its
    /// template's): [`Binding::new`] with the template's labels.
    pub fn for_template(template: &Template, take: &Take) -> Result<Binding> {
        Binding::new(&template.sensors(), take, &template.describe())
    }

    /// Finds each of `sensors` (the subject's labels, in its order) among the
    /// take's. A sensor the take lacks (with a suggestion when the take has
    /// a label close to it), or holds in no frame, is an error; sensors the
    /// take has beyond them are ignored ([`Binding::warning`]). `template`
    /// names the template in messages ([`Template::describe`]).
    pub fn new(sensors: &[&str], take: &Take, template: &str) -> Result<Binding> {
        let labels: Vec<&str> = take.sensors.iter().map(String::as_str).collect();
        let binding = Binding::of_labels(sensors, &labels, &take.origin, |c| take.first_place_of_sensor(c), template)?;
        let missing = take.missing_per_sensor();
        if let Some(i) = binding.columns.iter().position(|&c| missing[c] == take.frames) {
            return Err(Error::take(take.origin.clone(), format!("sensor {:?} is missing in every frame", sensors[i])));
        }
        Ok(binding)
    }

    /// [`Binding::new`] on the labels of the input's columns alone (a live
    /// stream: no frames yet). `origin` names the input and `place(c)` where
    /// column `c` is first seen, in messages.
    pub fn of_labels(
        sensors: &[&str],
        labels: &[&str],
        origin: &str,
        place: impl Fn(usize) -> String,
        template: &str,
    ) -> Result<Binding> {
        for (c, l) in labels.iter().enumerate() {
            if labels[..c].contains(l) {
                return Err(Error::take(place(c), format!("sensor label {l:?} appears twice")));
            }
        }
        let extra: Vec<String> = labels.iter().filter(|l| !sensors.contains(l)).map(|l| l.to_string()).collect();
        let mut columns = Vec::with_capacity(sensors.len());
        for &label in sensors {
            match labels.iter().position(|&l| l == label) {
                Some(c) => columns.push(c),
                None => {
                    // a misspelt label: name the input's label and where it is
                    if let Some(typo) = did_you_mean(label, extra.iter().map(String::as_str)) {
                        let c = labels.iter().position(|&l| l == typo).expect("an input label");
                        return Err(Error::take(
                            place(c),
                            format!("unknown sensor label {typo:?} (not in {template}); did you mean {label:?}?"),
                        ));
                    }
                    return Err(Error::take(origin, format!("sensor {label:?} of {template} is not in the take")));
                }
            }
        }
        Ok(Binding { columns, extra })
    }

    /// For each of the subject's sensors, the input's column.
    pub fn columns(&self) -> &[usize] {
        &self.columns
    }

    /// True when the take's columns are the subject's already.
    pub fn is_identity(&self, take_sensors: usize) -> bool {
        take_sensors == self.columns.len() && self.columns.iter().enumerate().all(|(i, &c)| i == c)
    }

    /// The take's sensors that the subject does not know.
    pub fn extra(&self) -> &[String] {
        &self.extra
    }

    /// The warning for the ignored sensors, if any.
    pub fn warning(&self, take: &Take) -> Option<Warning> {
        self.warning_for(&take.origin)
    }

    /// [`Binding::warning`] for an input called `origin`.
    pub fn warning_for(&self, origin: &str) -> Option<Warning> {
        (!self.extra.is_empty()).then(|| {
            let w = format!(
                "{origin}: sensor(s) {} not in the subject's template: ignored",
                self.extra.iter().map(|l| format!("{l:?}")).collect::<Vec<_>>().join(", ")
            );
            // (labels hold no commas: the list is unambiguous)
            Warning::new(WarningKind::IgnoredSensor, w).sensor(self.extra.join(","))
        })
    }

    /// The take with the subject's sensors only, in the subject's order;
    /// rearranged in place (no copy when it is in that order already). The
    /// reading warnings are kept.
    pub fn apply(&self, mut take: Take) -> Take {
        let (old, new) = (take.n_sensors(), self.columns.len());
        if self.is_identity(old) {
            return take;
        }
        // row by row from the front: row f's new place starts at f * new <=
        // f * old, so a row never overwrites a row not yet moved
        let mut pos = vec![crate::maths::Vec3::ZERO; old];
        let mut rot = vec![crate::maths::Quat::IDENTITY; old];
        for f in 0..take.frames {
            pos.copy_from_slice(&take.positions[f * old..(f + 1) * old]);
            rot.copy_from_slice(&take.quats[f * old..(f + 1) * old]);
            for (i, &c) in self.columns.iter().enumerate() {
                take.positions[f * new + i] = pos[c];
                take.quats[f * new + i] = rot[c];
            }
        }
        take.positions.truncate(take.frames * new);
        take.quats.truncate(take.frames * new);
        take.sensors = self.columns.iter().map(|&c| take.sensors[c].clone()).collect();
        take
    }
}

//! Skeleton templates: which sensor sits on which segment, the hierarchy,
//! H-Anim joint names, unsensored chains and the priors for what the data
//! leaves open. The built-in default is the seed's 17-sensor layout
//! (`templates/default.toml`, printed by `bodycal-rs template`).

use crate::error::{did_you_mean, Error, Result};
use crate::maths::Vec3;
use serde::Deserialize;
use std::path::Path;

/// Most segments of a template (a human skeleton with every vertebra and
/// phalanx has about 200).
pub const MAX_SEGMENTS: usize = 1000;

/// The largest plausible distance (metres) of a prior from its parent's
/// joint: anything longer is a mistake in the file.
pub const MAX_LENGTH_M: f64 = 5.0;

/// Checks a vector read from a file: finite and shorter than
/// [`MAX_LENGTH_M`]; `what` names it in the message.
pub fn check_vector(v: Vec3, what: &str) -> std::result::Result<(), String> {
    use crate::options::number;
    let text = format!("[{}, {}, {}]", number(v.x), number(v.y), number(v.z));
    if !v.is_finite() {
        return Err(format!("{what} {text} is not finite"));
    }
    let length = v.length();
    if !length.is_finite() {
        return Err(format!(
            "{what} {text} is more than {MAX_LENGTH_M} m long: not a plausible body dimension; are the units metres?"
        ));
    }
    if length >= MAX_LENGTH_M {
        return Err(format!(
            "{what} {text} is {length:.3} m long: not a plausible body dimension (under {MAX_LENGTH_M} m); are the units metres?"
        ));
    }
    Ok(())
}

/// The default template's TOML text (with comments), as shipped.
pub const DEFAULT_TOML: &str = include_str!("../../templates/default.toml");

#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    pub name: String,
    /// Sensor label, `None` for an unsensored chain segment.
    pub sensor: Option<String>,
    pub parent: Option<usize>,
    /// Name of the joint to the parent (`root_joint` for the root).
    pub joint: String,
    /// Bone direction in the rest T-pose (unit, canonical axes).
    pub rest: Vec3,
    /// Prior centre of the joint to the parent (metres, canonical axes).
    pub prior: Option<Vec3>,
    pub children: Vec<usize>,
    /// Index into [`Template::chains`] for unsensored segments.
    pub chain: Option<usize>,
    /// Labels of the marker cluster that gives this segment's pose in a C3D
    /// recording (>= 3, non-collinear; `cluster.rs`). The sensor label
    /// defaults to the segment name.
    pub markers: Option<Vec<String>>,
    /// The joint to the parent must move in a calibration take (`moves =
    /// true`): if no rotation is seen there, the verdict is poor rather than
    /// not determined ([`crate::calibrate::verdict`]).
    pub moves: bool,
}

/// A run of unsensored segments between two sensored ones.
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    /// Unsensored segments, from the parent side.
    pub segments: Vec<usize>,
    /// The sensored segment above the chain.
    pub top: usize,
    /// The sensored segment below the chain (child of the last segment).
    pub bottom: usize,
}

#[derive(Clone, Debug)]
pub struct Template {
    pub name: String,
    pub root_joint: String,
    pub root_prior: Option<Vec3>,
    pub prior_fit: Vec<String>,
    /// (right, left) joint names giving the lateral axis.
    pub heading: Option<(String, String)>,
    pub segments: Vec<Segment>,
    pub chains: Vec<Chain>,
    /// Where it came from (file name or "default"), for messages.
    pub origin: String,
    /// The TOML text it was read from (kept in subject files).
    pub source: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTemplate {
    name: Option<String>,
    root_joint: Option<String>,
    root_prior: Option<[f64; 3]>,
    #[serde(default)]
    prior_fit: Vec<String>,
    heading: Option<RawHeading>,
    segment: Vec<RawSegment>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHeading {
    right: String,
    left: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSegment {
    name: String,
    sensor: Option<String>,
    parent: Option<String>,
    joint: Option<String>,
    rest: Option<String>,
    prior: Option<[f64; 3]>,
    markers: Option<Vec<String>>,
    moves: Option<bool>,
}

impl Template {
    /// The built-in 17-sensor template.
    pub fn default_template() -> Template {
        Template::from_toml_str(DEFAULT_TOML, "default template").expect("the built-in template is valid")
    }

    /// True when `other` describes the same skeleton (segments, sensors,
    /// joints, rest directions, priors, markers, chains), wherever it was
    /// read from and however its text is laid out.
    pub fn same_skeleton(&self, other: &Template) -> bool {
        (&self.name, &self.root_joint, self.root_prior, &self.prior_fit, &self.heading, &self.segments, &self.chains)
            == (
                &other.name,
                &other.root_joint,
                other.root_prior,
                &other.prior_fit,
                &other.heading,
                &other.segments,
                &other.chains,
            )
    }

    /// The template as messages name it: "the default template" or "the
    /// template FILE".
    pub fn describe(&self) -> String {
        if self.origin == "default template" {
            "the default template".into()
        } else {
            format!("the template {}", self.origin)
        }
    }

    pub fn from_file(path: &Path) -> Result<Template> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Template::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses and checks a template; errors name `origin:line`.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Template> {
        let raw: RawTemplate = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
                .map(|l| format!(":{l}"))
                .unwrap_or_default();
            Error::template(format!("{origin}{line}"), e.message().to_string())
        })?;
        if raw.segment.len() > MAX_SEGMENTS {
            return Err(Error::template(
                origin,
                format!("{} segments: a template has at most {MAX_SEGMENTS}", raw.segment.len()),
            ));
        }
        // Line of the n-th [[segment]] header, for messages.
        let seg_lines: Vec<usize> = text
            .lines()
            .enumerate()
            .filter(|(_, l)| l.trim_start().starts_with("[[segment]]"))
            .map(|(i, _)| i + 1)
            .collect();
        let place = |i: usize| format!("{origin}:{}", seg_lines.get(i).copied().unwrap_or(1));
        if raw.segment.is_empty() {
            return Err(Error::template(origin, "the template has no [[segment]]"));
        }
        let mut segments: Vec<Segment> = Vec::with_capacity(raw.segment.len());
        for (i, rs) in raw.segment.iter().enumerate() {
            if segments.iter().any(|s| s.name == rs.name) {
                return Err(Error::template(place(i), format!("segment {:?} is defined twice", rs.name)));
            }
            let parent = match (&rs.parent, i) {
                (None, 0) => None,
                (Some(p), 0) => {
                    return Err(Error::template(
                        place(0),
                        format!("the first segment is the root and cannot have a parent (got {p:?})"),
                    ))
                }
                (None, _) => {
                    return Err(Error::template(
                        place(i),
                        format!("segment {:?} has no parent (only the first segment is the root)", rs.name),
                    ))
                }
                (Some(p), _) => Some(segments.iter().position(|s| &s.name == p).ok_or_else(|| {
                    let hint = did_you_mean(p, segments.iter().map(|s| s.name.as_str()))
                        .map(|c| format!("; did you mean {c:?}?"))
                        .unwrap_or_default();
                    Error::template(place(i), format!("parent {p:?} of {:?} is not defined above it{hint}", rs.name))
                })?),
            };
            let joint = match (&rs.joint, parent) {
                (Some(j), Some(_)) => j.clone(),
                (None, Some(_)) => {
                    return Err(Error::template(place(i), format!("segment {:?} needs a `joint` name", rs.name)))
                }
                (_, None) => raw.root_joint.clone().unwrap_or_else(|| "HumanoidRoot".into()),
            };
            if segments.iter().any(|s| s.joint == joint) {
                return Err(Error::template(place(i), format!("joint {joint:?} is used twice")));
            }
            let rest = match &rs.rest {
                Some(r) => parse_axis(r)
                    .ok_or_else(|| Error::template(place(i), format!("rest {r:?} is not one of +x -x +y -y +z -z")))?,
                None => Vec3::Y,
            };
            if let Some(m) = &rs.markers {
                let dup = m.iter().enumerate().find(|(k, x)| m[..*k].contains(x));
                if m.len() < 3 || dup.is_some() {
                    return Err(Error::template(
                        place(i),
                        format!("segment {:?} needs at least 3 distinct markers (got {m:?})", rs.name),
                    ));
                }
            }
            let sensor = rs.sensor.clone().or_else(|| rs.markers.as_ref().map(|_| rs.name.clone()));
            if let Some(s) = &sensor {
                if segments.iter().any(|o| o.sensor.as_deref() == Some(s)) {
                    return Err(Error::template(place(i), format!("sensor {s:?} is on two segments")));
                }
            }
            if let Some(p) = rs.prior {
                check_vector(Vec3::from(p), &format!("the prior of {:?}", rs.name))
                    .map_err(|m| Error::template(place(i), m))?;
            }
            segments.push(Segment {
                name: rs.name.clone(),
                sensor,
                parent,
                joint,
                rest,
                prior: rs.prior.map(Vec3::from),
                children: Vec::new(),
                chain: None,
                markers: rs.markers.clone(),
                moves: rs.moves.unwrap_or(false),
            });
        }
        for i in 0..segments.len() {
            if let Some(p) = segments[i].parent {
                segments[p].children.push(i);
            }
        }
        if segments[0].sensor.is_none() {
            return Err(Error::template(place(0), "the root segment must carry a sensor"));
        }
        // Unsensored segments: runs with one child each, ending on a sensored segment.
        if let Some(p) = raw.root_prior {
            check_vector(Vec3::from(p), "root_prior").map_err(|m| Error::template(origin, m))?;
        }
        let mut chains: Vec<Chain> = Vec::new();
        for i in 0..segments.len() {
            let s = &segments[i];
            if s.sensor.is_some() || s.parent.map(|p| segments[p].sensor.is_none()).unwrap_or(false) {
                continue;
            }
            let top = s.parent.expect("non-root");
            let mut run = vec![i];
            let mut cur = i;
            loop {
                let c = &segments[cur];
                if c.children.len() != 1 {
                    return Err(Error::template(
                        place(cur),
                        format!(
                            "unsensored segment {:?} must have exactly one child (a chain ends on a sensored segment); it has {}",
                            c.name,
                            c.children.len()
                        ),
                    ));
                }
                let next = c.children[0];
                if segments[next].sensor.is_some() {
                    chains.push(Chain { segments: run, top, bottom: next });
                    break;
                }
                run.push(next);
                cur = next;
            }
        }
        for (ci, ch) in chains.iter().enumerate() {
            for &s in &ch.segments {
                segments[s].chain = Some(ci);
            }
        }
        let names: Vec<&str> = segments.iter().map(|s| s.joint.as_str()).collect();
        let check_joint = |j: &str, what: &str| -> Result<()> {
            if names.contains(&j) {
                Ok(())
            } else {
                let hint = did_you_mean(j, names.iter().copied())
                    .map(|c| format!("; did you mean {c:?}?"))
                    .unwrap_or_default();
                Err(Error::template(origin, format!("{what} names joint {j:?}, which is not in the template{hint}")))
            }
        };
        for j in &raw.prior_fit {
            check_joint(j, "prior_fit")?;
        }
        if let Some(h) = &raw.heading {
            check_joint(&h.right, "heading")?;
            check_joint(&h.left, "heading")?;
        }
        Ok(Template {
            name: raw.name.unwrap_or_else(|| "custom".into()),
            root_joint: segments[0].joint.clone(),
            root_prior: raw.root_prior.map(Vec3::from),
            prior_fit: raw.prior_fit,
            heading: raw.heading.map(|h| (h.right, h.left)),
            segments,
            chains,
            origin: origin.to_string(),
            source: text.to_string(),
        })
    }

    /// Sensor labels in segment order.
    pub fn sensors(&self) -> Vec<&str> {
        self.segments.iter().filter_map(|s| s.sensor.as_deref()).collect()
    }

    pub fn segment_index(&self, name: &str) -> Option<usize> {
        self.segments.iter().position(|s| s.name == name)
    }

    /// Index of the segment whose proximal joint is `joint`.
    pub fn joint_index(&self, joint: &str) -> Option<usize> {
        self.segments.iter().position(|s| s.joint == joint)
    }

    /// The child along the bone's own axis: the first child whose rest direction
    /// equals the segment's, else the first child.
    pub fn primary_child(&self, s: usize) -> Option<usize> {
        let t = self;
        let seg = &t.segments[s];
        seg.children
            .iter()
            .copied()
            .find(|&c| t.segments[c].rest.dot(seg.rest) > 0.99)
            .or_else(|| seg.children.first().copied())
    }

    /// True for segments without children (hands, feet, head): they end in
    /// a BVH End Site.
    pub fn is_leaf(&self, s: usize) -> bool {
        self.segments[s].children.is_empty()
    }
}

/// An axis written `+x -x +y -y +z -z` (`x` = `+x`), as in templates and `--up`.
pub fn parse_axis(s: &str) -> Option<Vec3> {
    Some(match s.trim() {
        "+x" | "x" => Vec3::X,
        "-x" => Vec3::NEG_X,
        "+y" | "y" => Vec3::Y,
        "-y" => Vec3::NEG_Y,
        "+z" | "z" => Vec3::Z,
        "-z" => Vec3::NEG_Z,
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_the_seed_layout() {
        let t = Template::default_template();
        assert_eq!(t.sensors().len(), 17);
        assert_eq!(t.segments.len(), 22);
        assert_eq!(t.chains.len(), 2);
        let spine: Vec<&str> = t.chains[0].segments.iter().map(|&s| t.segments[s].name.as_str()).collect();
        assert_eq!(spine, ["l5", "l1", "t10"]);
        assert_eq!(t.segments[t.chains[0].bottom].name, "chest");
        let neck: Vec<&str> = t.chains[1].segments.iter().map(|&s| t.segments[s].name.as_str()).collect();
        assert_eq!(neck, ["c7", "c4"]);
        assert_eq!(t.segments[0].joint, "HumanoidRoot");
        assert!(t.is_leaf(t.segment_index("l_hand").unwrap()));
    }

    fn err(text: &str) -> String {
        Template::from_toml_str(text, "t.toml").unwrap_err().to_string()
    }

    #[test]
    fn errors_name_the_line() {
        let e = err("[[segment]]\nname = \"a\"\nsensor = \"a\"\n\n[[segment]]\nname = \"b\"\nsensor = \"b\"\nparent = \"aa\"\njoint = \"j\"\n");
        assert!(e.starts_with("t.toml:5: parent \"aa\""), "{e}");
        assert!(e.contains("did you mean \"a\""), "{e}");
        let e = err("[[segment]]\nname = \"a\"\nsensr = \"a\"\n");
        assert!(e.starts_with("t.toml:3:"), "{e}");
    }

    #[test]
    fn unsensored_leaf_is_refused() {
        let e = err(
            "[[segment]]\nname = \"a\"\nsensor = \"a\"\n[[segment]]\nname = \"b\"\nparent = \"a\"\njoint = \"j\"\n",
        );
        assert!(e.contains("exactly one child"), "{e}");
    }

    #[test]
    fn priors_are_finite_and_plausible() {
        let t = |prior: &str| {
            err(&format!("[[segment]]\nname = \"a\"\nsensor = \"a\"\n\n[[segment]]\nname = \"b\"\nsensor = \"b\"\nparent = \"a\"\njoint = \"j\"\nprior = {prior}\n"))
        };
        for (prior, said) in [
            ("[inf, 0, 0]", "the prior of \"b\" [inf, 0, 0] is not finite"),
            ("[nan, 0, 0]", "the prior of \"b\" [NaN, 0, 0] is not finite"),
            ("[1e300, 0, 0]", "the prior of \"b\" [1e300, 0, 0] is more than 5 m long"),
            ("[0, 6, 0]", "the prior of \"b\" [0, 6, 0] is 6.000 m long"),
        ] {
            let e = t(prior);
            assert!(e.starts_with(&format!("t.toml:5: {said}")), "{e}");
        }
        let e = err("root_prior = [0, -inf, 0]\n[[segment]]\nname = \"a\"\nsensor = \"a\"\n");
        assert!(e.starts_with("t.toml: root_prior [0, -inf, 0] is not finite"), "{e}");
    }

    #[test]
    fn huge_templates_are_refused_at_once() {
        let mut text = String::from("[[segment]]\nname = \"s0\"\nsensor = \"s0\"\n");
        for k in 1..=MAX_SEGMENTS {
            text.push_str(&format!(
                "[[segment]]\nname = \"s{k}\"\nsensor = \"s{k}\"\nparent = \"s{}\"\njoint = \"j{k}\"\n",
                k - 1
            ));
        }
        assert_eq!(err(&text), format!("t.toml: {} segments: a template has at most {MAX_SEGMENTS}", MAX_SEGMENTS + 1));
        let deep = format!("name = {}{}\n", "[".repeat(100_000), "]".repeat(100_000));
        assert!(err(&deep).starts_with("t.toml:1:"), "{}", err(&deep));
    }

    #[test]
    fn bad_rest_axis() {
        let e = err("[[segment]]\nname = \"a\"\nsensor = \"a\"\nrest = \"up\"\n");
        assert!(e.contains("rest \"up\""), "{e}");
    }
}

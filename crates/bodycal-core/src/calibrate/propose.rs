//! `bodycal-rs template --from REC.c3d`: a template proposed for a marker
//! recording (docs/formats.md, "A template proposed from a C3D").
//!
//! 1. *Groups by label*: a label's key is the label without its trailing
//!    digits (`ArmR1` → `ArmR`, `ArmL:Marker2` → `ArmL:Marker`); a label
//!    without trailing digits (`LASI`, `BodyL:Forehead`, a landmark) stands
//!    alone. A group is named after its key, a trailing `:Marker` dropped
//!    (`ArmL`).
//! 2. *Rigid clusters*: within a group, two markers keep their distance when
//!    its spread over the frames where both are seen (the middle 90 %, as a
//!    standard deviation) is below [`RIGID_SD`] (6 mm); the marker with the most pairs that do not is dropped
//!    until every pair does; the dropped markers are tried again as a second
//!    cluster of the group (`NAME_2`). A cluster has 3 or more markers that
//!    [`crate::io::cluster`] can fit (not on a line).
//! 3. *The tree*: the clusters' poses (cluster fits) make a take; every pair
//!    is fitted with a joint (seed eq. 6, [`topology::fit_pair`]); clusters
//!    that reach another through joints of rms gap at most [`MAX_JOINT_GAP`]
//!    (the largest such group) are given to the automatic topology
//!    ([`topology::infer`], as `--template auto`), which builds the tree and
//!    chooses the root. Clusters outside it (a wheelchair, a probe) stay in
//!    the text, commented out.

use crate::calibrate::lstsq::{self, FrameSelection};
use crate::calibrate::topology;
use crate::error::{Error, Result};
use crate::io::c3d::MarkerRecording;
use crate::io::cluster::{clusters_to_take, ClusterOptions};
use crate::maths::Vec3;
use crate::subject::template::Template;
use crate::take::Take;

/// Two markers of a cluster keep their distance within this (m, the spread
/// of [`distance_sd`]).
/// Skin-mounted plates deform by a few mm (the basketball forearm's four
/// markers: up to 5 mm).
pub const RIGID_SD: f64 = 0.006;
/// Clusters joined by a joint whose rms gap is at most this (m) form the tree.
pub const MAX_JOINT_GAP: f64 = 0.03;
/// Parts of cluster names that say a body segment (the tree is the group of
/// joined clusters with most of them: a wheel joined to its chair is not the body).
const BODY_WORDS: [&str; 22] = [
    "head", "skull", "neck", "thorax", "chest", "trunk", "torso", "scapula", "clavicle", "shoulder", "arm", "elbow",
    "wrist", "hand", "glove", "finger", "pelvis", "hip", "thigh", "shank", "knee", "foot",
];
/// Frames sampled (evenly) for the distance statistics.
const SAMPLE_FRAMES: usize = 2000;

/// One proposed cluster.
#[derive(Clone, Debug)]
pub struct ProposedCluster {
    pub name: String,
    pub markers: Vec<String>,
    /// The largest standard deviation of a pairwise distance (m).
    pub spread: f64,
    /// Frames where every marker is seen.
    pub full_frames: usize,
}

/// A template proposed for a marker recording.
#[derive(Clone, Debug)]
pub struct Proposal {
    /// Every rigid cluster found, in label order.
    pub clusters: Vec<ProposedCluster>,
    /// The clusters in the tree (segment order of the template).
    pub joined: Vec<String>,
    /// Clusters left out of the tree, with the smallest rms gap (m) of a
    /// joint to another cluster (infinite: never seen with another).
    pub unjoined: Vec<(String, f64)>,
    /// Markers in no cluster.
    pub loose: Vec<String>,
    /// The template as TOML, with comments saying what was guessed.
    pub text: String,
    pub template: Template,
}

/// The key of a label's group ([module docs](self)): `None` for a label that
/// stands alone.
fn group_key(label: &str) -> Option<String> {
    let stem = label.trim_end_matches(|c: char| c.is_ascii_digit());
    (stem.len() < label.len() && !stem.is_empty()).then(|| stem.to_string())
}

/// A group's name: its key without separators at the end and a trailing
/// `Marker`, characters other than letters, digits, `_` and `-` as `_`.
fn group_name(key: &str) -> String {
    let mut k = key.trim_end_matches([':', '_', '-', ' ', '.']);
    for generic in [":Marker", ":marker", ":M", "_Marker", "_marker"] {
        if let Some(s) = k.strip_suffix(generic) {
            k = s;
        }
    }
    let name: String = k.chars().map(|c| if c.is_alphanumeric() || c == '_' || c == '-' { c } else { '_' }).collect();
    if name.is_empty() {
        "cluster".into()
    } else {
        name
    }
}

/// The spread of the distance between markers `a` and `b` over the sampled
/// frames where both are seen: the width of its middle 90 % as a standard
/// deviation (`(q95 - q5) / 3.29`; a marker swapped or lost for a few frames
/// does not count); `None` when seen together in fewer than `min_frames`.
fn distance_sd(rec: &MarkerRecording, frames: &[usize], a: usize, b: usize, min_frames: usize) -> Option<f64> {
    let mut d: Vec<f64> =
        frames.iter().map(|&f| (rec.point(f, a) - rec.point(f, b)).length()).filter(|d| d.is_finite()).collect();
    if d.len() < min_frames.max(2) {
        return None;
    }
    let lo = crate::maths::stats::quantile(&mut d, 0.05);
    let hi = crate::maths::stats::quantile(&mut d, 0.95);
    Some((hi - lo) / 3.29)
}

/// The rigid clusters of one group's markers (indices into the recording).
fn rigid_clusters(rec: &MarkerRecording, frames: &[usize], members: &[usize], min_frames: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let mut rest: Vec<usize> = members.to_vec();
    while rest.len() >= 3 {
        let mut cluster = rest.clone();
        loop {
            let bad: Vec<usize> = cluster
                .iter()
                .map(|&a| {
                    cluster
                        .iter()
                        .filter(|&&b| {
                            b != a && distance_sd(rec, frames, a, b, min_frames).is_none_or(|s| s >= RIGID_SD)
                        })
                        .count()
                })
                .collect();
            let worst = (0..cluster.len()).max_by_key(|&i| (bad[i], i));
            match worst {
                Some(i) if bad[i] > 0 => {
                    cluster.remove(i);
                }
                _ => break,
            }
        }
        if cluster.len() < 3 {
            break;
        }
        rest.retain(|m| !cluster.contains(m));
        out.push(cluster);
    }
    out
}

/// A TOML string.
fn quoted(s: &str) -> String {
    format!("{s:?}")
}

/// The template text of clusters as unjoined roots (for reading the
/// recording through them).
fn flat_template(clusters: &[ProposedCluster]) -> String {
    let mut t = String::from("name = \"clusters\"\n");
    for (i, c) in clusters.iter().enumerate() {
        let markers: Vec<String> = c.markers.iter().map(|m| quoted(m)).collect();
        t.push_str(&format!("\n[[segment]]\nname = {}\nmarkers = [{}]\n", quoted(&c.name), markers.join(", ")));
        if i > 0 {
            t.push_str(&format!("parent = {}\njoint = \"j{i}\"\n", quoted(&clusters[0].name)));
        }
    }
    t
}

/// Lines of at most ~96 characters, each starting with `# `.
fn comment_wrapped(text: &str) -> String {
    let mut out = String::new();
    let mut line = String::from("#");
    for word in text.split(' ') {
        if line.len() + 1 + word.len() > 96 && line.len() > 2 {
            out.push_str(&line);
            out.push('\n');
            line = String::from("#  ");
        }
        line.push(' ');
        line.push_str(word);
    }
    out.push_str(&line);
    out.push('\n');
    out
}

/// Proposes a template for a marker recording ([module docs](self)); `up`
/// orients the rest directions and `up_note` says how it was chosen.
pub fn propose(rec: &MarkerRecording, up: Vec3, up_note: &str) -> Result<Proposal> {
    let n = rec.frames.min(SAMPLE_FRAMES);
    let frames: Vec<usize> = (0..n).map(|k| k * rec.frames / n.max(1)).collect();
    let min_frames = 10.min(rec.frames);
    // 1. groups by label, in the order of their first label
    let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, l) in rec.labels.iter().enumerate() {
        if let Some(k) = group_key(l) {
            match groups.iter_mut().find(|(g, _)| *g == k) {
                Some((_, v)) => v.push(i),
                None => groups.push((k, vec![i])),
            }
        }
    }
    // markers in their number's order (the first three orient the sensor frame)
    for (_, v) in groups.iter_mut() {
        let number = |i: &usize| {
            let l = &rec.labels[*i];
            let digits = l.len() - l.trim_end_matches(|c: char| c.is_ascii_digit()).len();
            l[l.len() - digits..].parse::<u64>().unwrap_or(0)
        };
        v.sort_by_key(|i| (number(i), *i));
    }
    // 2. rigid clusters that the cluster fit accepts
    let mut clusters: Vec<ProposedCluster> = Vec::new();
    let mut used = vec![false; rec.n_markers()];
    for (key, members) in &groups {
        let base = group_name(key);
        for (k, idx) in rigid_clusters(rec, &frames, members, min_frames).into_iter().enumerate() {
            let mut name = if k == 0 { base.clone() } else { format!("{base}_{}", k + 1) };
            while clusters.iter().any(|c| c.name == name) {
                name.push('_');
            }
            let spread = idx
                .iter()
                .flat_map(|&a| idx.iter().filter(move |&&b| b > a).map(move |&b| (a, b)))
                .filter_map(|(a, b)| distance_sd(rec, &frames, a, b, min_frames))
                .fold(0.0, f64::max);
            let full_frames = (0..rec.frames).filter(|&f| idx.iter().all(|&m| rec.point(f, m).is_finite())).count();
            let c = ProposedCluster {
                name,
                markers: idx.iter().map(|&m| rec.labels[m].clone()).collect(),
                spread,
                full_frames,
            };
            // markers on a line give no rotation: not a cluster
            let one = Template::from_toml_str(&flat_template(std::slice::from_ref(&c)), "proposal")?;
            if clusters_to_take(rec, &one, &ClusterOptions::default()).is_ok() {
                idx.iter().for_each(|&m| used[m] = true);
                clusters.push(c);
            }
        }
    }
    if clusters.is_empty() {
        return Err(Error::take(
            &rec.origin,
            format!(
                "no rigid marker cluster found among the {} markers (3 or more markers sharing a label prefix, ArmR1-3 or ArmL:Marker1-4, whose distances vary less than {:.0} mm): write the template's `markers = [...]` by hand (docs/formats.md)",
                rec.n_markers(),
                RIGID_SD * 1e3
            ),
        ));
    }
    let loose: Vec<String> = (0..rec.n_markers()).filter(|&m| !used[m]).map(|m| rec.labels[m].clone()).collect();
    // 3. the clusters' poses, their pairwise joints and the tree
    let flat = Template::from_toml_str(&flat_template(&clusters), "proposal")?;
    let take = clusters_to_take(rec, &flat, &ClusterOptions::default())?.take;
    let s = take.n_sensors();
    let pairs: Vec<(usize, usize)> = (0..s).flat_map(|a| (a + 1..s).map(move |b| (a, b))).collect();
    let normal = lstsq::accumulate(&take, &pairs, &FrameSelection { stride: 1, ..Default::default() });
    let fits: Vec<topology::PairFit> =
        pairs.iter().zip(&normal).map(|(&(a, b), ne)| topology::fit_pair(a, b, ne)).collect();
    let joinable = |f: &topology::PairFit| !f.rigid && f.rms_gap <= MAX_JOINT_GAP && f.lengths < 1.0;
    // components over joinable pairs; the largest (first in label order on a tie)
    let mut comp: Vec<usize> = (0..s).collect();
    fn root(c: &mut [usize], x: usize) -> usize {
        let mut r = x;
        while c[r] != r {
            r = c[r];
        }
        c[x] = r;
        r
    }
    for f in fits.iter().filter(|f| joinable(f)) {
        let (ra, rb) = (root(&mut comp, f.a), root(&mut comp, f.b));
        comp[ra.max(rb)] = ra.min(rb);
    }
    let roots: Vec<usize> = (0..s).map(|i| root(&mut comp, i)).collect();
    // the body: most clusters named like body parts, then most clusters
    let body = |i: usize| {
        let n = take.sensors[i].to_ascii_lowercase();
        BODY_WORDS.iter().any(|w| n.contains(w))
    };
    let score = |r: usize| {
        let m: Vec<usize> = (0..s).filter(|&i| roots[i] == r).collect();
        (m.iter().filter(|&&i| body(i)).count(), m.len(), std::cmp::Reverse(r))
    };
    let main = (0..s).filter(|&i| roots[i] == i).max_by_key(|&r| score(r)).unwrap_or(0);
    let members: Vec<usize> = (0..s).filter(|&i| roots[i] == main).collect();
    // a cluster outside the tree: its best joint to a cluster of the tree
    let best_gap = |i: usize| -> f64 {
        fits.iter()
            .filter(|f| (f.a == i && members.contains(&f.b)) || (f.b == i && members.contains(&f.a)))
            .map(|f| f.rms_gap)
            .fold(f64::INFINITY, f64::min)
    };
    let unjoined: Vec<(String, f64)> =
        (0..s).filter(|i| !members.contains(i)).map(|i| (take.sensors[i].clone(), best_gap(i))).collect();
    let apart = |name: &str| -> Vec<String> {
        let i = take.sensors.iter().position(|x| x == name).expect("a cluster");
        (0..s).filter(|&j| j != i && roots[j] == roots[i]).map(|j| take.sensors[j].clone()).collect()
    };
    let sub = sub_take(&take, &members);
    let by_name = |name: &str| clusters.iter().find(|c| c.name == name).expect("a proposed cluster");
    let markers_line = |name: &str| -> String {
        let c = by_name(name);
        let m: Vec<String> = c.markers.iter().map(|m| quoted(m)).collect();
        format!(
            "# cluster: {} markers whose distances vary up to {:.2} mm; all seen in {} of {} frames\nmarkers = [{}]\n",
            c.markers.len(),
            c.spread * 1e3,
            c.full_frames,
            rec.frames,
            m.join(", ")
        )
    };
    let mut header = String::new();
    header
        .push_str(&format!("# bodycal skeleton template proposed for {} (bodycal-rs template --from).\n", rec.origin));
    header.push_str("# What was guessed; check it before use:\n");
    header.push_str(&comment_wrapped(&format!(
        "- clusters: markers grouped by their labels' prefixes (ArmR1-3 -> ArmR, ArmL:Marker1-4 -> ArmL), kept together only where every pairwise distance varies less than {:.0} mm (the spread of its middle 90 % over the frames, as a standard deviation); each cluster is a segment named after its prefix, and its sensor is the cluster's fitted pose.",
        RIGID_SD * 1e3
    )));
    header.push_str(&comment_wrapped(&format!(
        "- the tree: clusters joined by joints of rms gap up to {:.0} mm (every pair fitted by seed eq. 6), arranged as `--template auto` does (minimum spanning tree, the root nearest the body's centre). Joints are named PARENT-CHILD: rename them (H-Anim names such as r_elbow) and add `prior`s for the rest pose and the character (`bodycal-rs template` shows the fields).",
        MAX_JOINT_GAP * 1e3
    )));
    header.push_str(&comment_wrapped(&format!(
        "- rest directions: from the first frame with every cluster seen, with {up_note}."
    )));
    if !loose.is_empty() {
        header.push_str(&comment_wrapped(&format!(
            "Markers in no cluster (landmarks, single markers): {}.",
            loose.join(", ")
        )));
    }
    let joined: Vec<String>;
    let mut text;
    if members.len() >= 2 {
        let topo = topology::infer(&sub)?;
        let order: Vec<usize> = std::iter::once(topo.root).chain(topo.edges.iter().map(|&(_, c)| c)).collect();
        joined = order.iter().map(|&i| sub.sensors[i].clone()).collect();
        let extra = |i: usize| markers_line(&sub.sensors[i]);
        text = topology::to_toml_with(&sub, &topo, up, &header, &extra);
    } else {
        let name = sub.sensors[0].clone();
        joined = vec![name.clone()];
        text = format!(
            "{header}name = \"proposed\"\nroot_joint = \"HumanoidRoot\"\n\n[[segment]]\nname = {}\n{}",
            quoted(&name),
            markers_line(&name)
        );
    }
    for (name, gap) in &unjoined {
        let to_tree = if gap.is_finite() {
            format!("its best joint to a cluster of the tree has an rms gap of {:.1} mm", gap * 1e3)
        } else {
            "it is never seen with a cluster of the tree".to_string()
        };
        let others = apart(name);
        let why = if others.is_empty() {
            to_tree
        } else {
            format!("{to_tree}; it joins {} apart from the body", others.join(", "))
        };
        text.push_str(&format!(
            "\n# Not joined to the tree ({why}); to use it, uncomment it and give it a parent and a joint:\n"
        ));
        text.push_str(&format!("# [[segment]]\n# name = {}\n", quoted(name)));
        for l in markers_line(name).lines() {
            if l.starts_with("# ") {
                text.push_str(&format!("{l}\n"));
            } else {
                text.push_str(&format!("# {l}\n"));
            }
        }
    }
    let template = Template::from_toml_str(&text, "proposed template")?;
    Ok(Proposal { clusters, joined, unjoined, loose, text, template })
}

/// The sensors `keep` of a take.
fn sub_take(take: &Take, keep: &[usize]) -> Take {
    let mut positions = Vec::with_capacity(take.frames * keep.len());
    let mut quats = Vec::with_capacity(take.frames * keep.len());
    for f in 0..take.frames {
        for &i in keep {
            positions.push(take.position(f, i));
            quats.push(take.quats[take.idx(f, i)]);
        }
    }
    take.with_samples(keep.iter().map(|&i| take.sensors[i].clone()).collect(), take.frames, positions, quats)
}

//! Automatic topology (`--template auto`): which sensors are joined, found
//! from the data the way O'Brien et al. do it. Every sensor pair is fitted
//! with seed eq. (6); the tree is the minimum spanning tree over the fit
//! costs, rooted at the sensor nearest the centre of the body.
//!
//! The cost of a pair is its rms joint gap plus `λ (|c| + |l|)`, the lengths
//! of the two sensor-to-joint vectors. NOTE: a pair that never rotates
//! relative to each other (two sensors on one rigid part, or a clavicle that
//! never moves on the chest) fits at zero gap with any point; its
//! minimum-norm point lies between the two sensors, so the length term makes
//! such a pair cost what its sensors' separation costs, and among rigidly
//! connected sensors the tree joins the nearest ones. The same term prefers,
//! of two fits of one physical joint, the sensors closer to it.

use crate::calibrate::lstsq::{self, FrameSelection, Spectrum};
use crate::error::{Error, Result};
use crate::maths::Vec3;
use crate::subject::template::Template;
use crate::take::Take;
use rayon::prelude::*;

/// Weight of the vector lengths in the cost (m of gap per m of length).
pub const LENGTH_WEIGHT: f64 = 0.05;

/// A fitted pair.
#[derive(Clone, Debug)]
pub struct PairFit {
    pub a: usize,
    pub b: usize,
    pub rms_gap: f64,
    pub lengths: f64,
    pub cost: f64,
    pub rigid: bool,
    /// The largest of the three rms angles (radians) the pair rotated
    /// relative to each other ([`Spectrum::angles`]).
    pub rotation: f64,
}

/// The inferred tree: edges (parent sensor, child sensor) from the root.
#[derive(Clone, Debug)]
pub struct Topology {
    pub root: usize,
    pub edges: Vec<(usize, usize)>,
    pub fits: Vec<PairFit>,
    /// Groups of sensors that never rotated relative to each other.
    pub rigid_groups: Vec<Vec<usize>>,
    /// Joints whose carrier the fits could not tell: (the sensor on the far
    /// side, the sensor chosen to carry it, the others that fit it as well).
    pub undetermined: Vec<(usize, usize, Vec<usize>)>,
}

/// The fit of one sensor pair from its normal equations (seed eq. 6): the
/// joint of the pair, its rms gap and the lengths of its vectors; a pair seen
/// together in fewer than 10 frames costs infinity. A pair that never rotated
/// (three angles below 2°) is rigid and solved in the remaining directions
/// only; a pair whose smallest angle is far below the next (a hinge) drops
/// that direction.
pub fn fit_pair(a: usize, b: usize, ne: &lstsq::NormalEquations) -> PairFit {
    if ne.n < 10.0 {
        return PairFit {
            a,
            b,
            rms_gap: f64::INFINITY,
            lengths: 0.0,
            cost: f64::INFINITY,
            rigid: false,
            rotation: 0.0,
        };
    }
    let sp = Spectrum::of(ne);
    let ang = sp.angles(ne.n);
    let rigid = ang[2] < 2f64.to_radians();
    let drop = if rigid {
        3
    } else if ang[0] < 0.12 * ang[1] {
        1
    } else {
        0
    };
    let u = sp.solve(&ne.rhs(), drop);
    let (l, c) = lstsq::split(&u);
    let rms_gap = (ne.residual(&u) / ne.n).sqrt();
    let lengths = l.length() + c.length();
    PairFit { a, b, rms_gap, lengths, cost: rms_gap + LENGTH_WEIGHT * lengths, rigid, rotation: ang[2] }
}

/// Fits every sensor pair and builds the minimum spanning tree.
pub fn infer(take: &Take) -> Result<Topology> {
    let s = take.n_sensors();
    if s < 2 {
        return Err(Error::take(take.origin.clone(), "automatic topology needs at least two sensors"));
    }
    let pairs: Vec<(usize, usize)> = (0..s).flat_map(|a| (a + 1..s).map(move |b| (a, b))).collect();
    // every 4th frame is plenty for choosing the tree
    let sel = FrameSelection { stride: 4, ..Default::default() };
    let normal = lstsq::accumulate(take, &pairs, &sel);
    let fits: Vec<PairFit> = pairs.par_iter().zip(&normal).map(|(&(a, b), ne)| fit_pair(a, b, ne)).collect();
    // Prim's algorithm, deterministic (ties broken by pair order)
    let mut in_tree = vec![false; s];
    in_tree[0] = true;
    let mut undirected = Vec::new();
    for _ in 1..s {
        let best = fits
            .iter()
            .filter(|f| in_tree[f.a] != in_tree[f.b] && f.cost.is_finite())
            .min_by(|x, y| x.cost.total_cmp(&y.cost));
        let Some(f) = best else {
            return Err(Error::take(
                take.origin.clone(),
                "automatic topology: some sensors are never present together with the others",
            ));
        };
        in_tree[f.a] = true;
        in_tree[f.b] = true;
        undirected.push((f.a, f.b));
    }
    let undetermined = exchange_carriers(take, &fits, &mut undirected);
    let rigid_groups = regroup_rigid(take, &fits, &normal_solutions(take, &pairs, &normal, &fits), &mut undirected);
    let root = centre_sensor(take, &undirected);
    // orient from the root
    let mut edges = Vec::new();
    let mut reached = vec![false; s];
    reached[root] = true;
    let mut queue = std::collections::VecDeque::from([root]);
    while let Some(p) = queue.pop_front() {
        let mut children: Vec<usize> = undirected
            .iter()
            .filter_map(|&(a, b)| {
                if a == p && !reached[b] {
                    Some(b)
                } else if b == p && !reached[a] {
                    Some(a)
                } else {
                    None
                }
            })
            .collect();
        children.sort_unstable();
        for c in children {
            reached[c] = true;
            edges.push((p, c));
            queue.push_back(c);
        }
    }
    Ok(Topology { root, edges, fits, rigid_groups, undetermined })
}

/// The joint of every fitted pair in the first sensor's frame (`c`).
fn normal_solutions(
    _take: &Take,
    _pairs: &[(usize, usize)],
    normal: &[lstsq::NormalEquations],
    fits: &[PairFit],
) -> Vec<Vec3> {
    normal
        .iter()
        .zip(fits)
        .map(|(ne, f)| {
            if !f.cost.is_finite() {
                return Vec3::NAN;
            }
            let sp = Spectrum::of(ne);
            let drop = if f.rigid { 3 } else { 0 };
            lstsq::split(&sp.solve(&ne.rhs(), drop)).1
        })
        .collect()
}

/// Weight of a pair's own residual in the test that tells two carriers of a
/// joint apart (see [`exchange_carriers`]).
pub const CARRIER_NOISE: f64 = 0.5;
/// Share of the smaller of two residuals (squared) within which they are
/// alike anyway: a joint fitted across an unsensored chain (the neck, the
/// spine) leaves a systematic residual that any small change of the data
/// moves by about this much.
pub const RESIDUAL_SHARE: f64 = 0.02;

/// The tolerance `σ²` (m²) of [`exchange_carriers`]: two fits of the joint to
/// `c`, by `p` and by `q`, whose squared residuals differ by less cannot be
/// told apart: `0.5 gap²(p,q) + 0.02 min(gap²(p,c), gap²(q,c)) + (0.1 mm)²`.
fn carrier_tolerance(fits: &[PairFit], s: usize, p: usize, q: usize, c: usize) -> f64 {
    let gap2 = |a: usize, b: usize| fits[pair_index(s, a, b)].rms_gap.powi(2);
    CARRIER_NOISE * gap2(p, q) + RESIDUAL_SHARE * gap2(p, c).min(gap2(q, c)) + 1e-8
}
/// Sensors outside a rigid group that rotate less than this (degrees)
/// relative to one of its members count in the choice of its hub.
pub const NEAR_RIGID: f64 = 6.0;
/// A member of a rigid group is the group's hub when the sum of its rotations
/// to the other members is below this fraction of every other member's.
pub const LEAST_MOVING: f64 = 0.8;
/// A carrier whose fit rotates at most this fraction of the other's moves less.
pub const LESS_MOTION: f64 = 0.75;

/// The index of pair `(a, b)` among the pairs of [`infer`] (`a < b`, in order;
/// `a != b`).
fn pair_index(s: usize, a: usize, b: usize) -> usize {
    assert!(a != b, "no pair of sensor {a} with itself");
    let (a, b) = (a.min(b), a.max(b));
    a * s - a * (a + 1) / 2 + (b - a - 1)
}

/// Which sensor of a nearly rigid pair carries a joint. The length term of
/// the tree's cost joins a sensor to the nearest of two sensors that hardly
/// move relative to each other (a chest and a clavicle that move a few
/// degrees), which the fits need not support. For every tree joint `p`-`c`
/// and every other tree neighbour `q` of `p` (none of the three pairs rigid;
/// those are [`regroup_rigid`]'s), `c` moves to `q` when
///
/// 1. `q`'s fit of the joint explains it better: the residual of eq. (6),
///    `Δ = gap²(p,c) - gap²(q,c)`, exceeds `σ² = 0.5 gap²(p,q) + (0.1 mm)²`.
///    The noise of the sensors `p` and `q` enters `gap²(·,c)` and is bounded
///    by the residual of their own fit, `gap²(p,q)`, so a difference within
///    `σ²` can be the sensors' noise, not the joint;
/// 2. else, when `|Δ| <= σ²` (the fits cannot tell): `q`'s fit rotates
///    clearly less (at most 0.75 of `p`'s): of two joints that fit alike,
///    the tree that moves least (two clavicles hang from the chest, not one
///    from the other);
/// 3. else the default layout's shape: the default layout's parent when
///    the labels are the default ones, otherwise the sensor that moves least
///    relative to the neighbourhood (the smaller sum of rotations to the
///    other tree neighbours of `p` and `q`: the chest of a chest and two
///    clavicles carries the neck and the spine).
///
/// Repeated until no joint moves (at most `4 s` passes). Returns the joints
/// left undetermined by the fits (rule 3 or a tie it kept): (`c`, the
/// chosen carrier, the others).
fn exchange_carriers(take: &Take, fits: &[PairFit], edges: &mut [(usize, usize)]) -> Vec<(usize, usize, Vec<usize>)> {
    let s = take.n_sensors();
    let fit = |a: usize, b: usize| &fits[pair_index(s, a, b)];
    let gap2 = |a: usize, b: usize| fit(a, b).rms_gap * fit(a, b).rms_gap;
    let sigma2 = |p: usize, q: usize, c: usize| carrier_tolerance(fits, s, p, q, c);
    let usable = |a: usize, b: usize| !fit(a, b).rigid && fit(a, b).cost.is_finite();
    let neighbours = |edges: &[(usize, usize)], x: usize| -> Vec<usize> {
        let mut v: Vec<usize> = edges
            .iter()
            .filter_map(|&(a, b)| {
                if a == x {
                    Some(b)
                } else if b == x {
                    Some(a)
                } else {
                    None
                }
            })
            .collect();
        v.sort_unstable();
        v
    };
    let default_parent = default_parents(take);
    // rule 3: does `c` move from `p` to `q`?
    let prefers = |edges: &[(usize, usize)], p: usize, q: usize, c: usize| -> bool {
        match (default_parent[c], default_parent[p], default_parent[q]) {
            (Some(dc), _, _) if dc == q => return true,
            (Some(dc), _, _) if dc == p => return false,
            // the default layout joins c's side through q or p itself
            (_, Some(dp), _) if dp == c => return false,
            (_, _, Some(dq)) if dq == c => return true,
            _ => {}
        }
        let mut around: Vec<usize> =
            neighbours(edges, p).into_iter().chain(neighbours(edges, q)).filter(|&y| y != c).collect();
        around.sort_unstable();
        around.dedup();
        let moves = |x: usize| -> f64 { around.iter().filter(|&&y| y != x).map(|&y| fit(x, y).rotation).sum() };
        moves(q) < moves(p)
    };
    for _ in 0..4 * s {
        let mut change = None;
        'scan: for e in 0..edges.len() {
            let (a, b) = edges[e];
            for (p, c) in [(a, b), (b, a)] {
                if !usable(p, c) {
                    continue;
                }
                let cands: Vec<usize> =
                    neighbours(edges, p).into_iter().filter(|&q| q != c && usable(p, q) && usable(q, c)).collect();
                // rule 1: the best-explaining carrier
                let better = cands
                    .iter()
                    .copied()
                    .filter(|&q| gap2(p, c) - gap2(q, c) > sigma2(p, q, c))
                    .max_by(|&x, &y| (gap2(p, c) - gap2(x, c)).total_cmp(&(gap2(p, c) - gap2(y, c))));
                let tie = |q: usize| (gap2(p, c) - gap2(q, c)).abs() <= sigma2(p, q, c);
                let pick = better
                    .or_else(|| {
                        // rule 2: as good a fit that moves clearly less
                        cands
                            .iter()
                            .copied()
                            .filter(|&q| tie(q) && fit(q, c).rotation < LESS_MOTION * fit(p, c).rotation)
                            .min_by(|&x, &y| fit(x, c).rotation.total_cmp(&fit(y, c).rotation))
                    })
                    .or_else(|| {
                        // rule 3: the default layout's shape, unless the fits
                        // of p and q differ clearly in motion the other way
                        cands.iter().copied().find(|&q| {
                            tie(q) && fit(p, c).rotation >= LESS_MOTION * fit(q, c).rotation && prefers(edges, p, q, c)
                        })
                    });
                if let Some(q) = pick {
                    change = Some((e, q, c));
                    break 'scan;
                }
            }
        }
        let Some((e, q, c)) = change else { break };
        edges[e] = (q, c);
    }
    // the joints the fits leave open
    let mut open = Vec::new();
    for &(a, b) in edges.iter() {
        for (p, c) in [(a, b), (b, a)] {
            if !usable(p, c) {
                continue;
            }
            let others: Vec<usize> = neighbours(edges, p)
                .into_iter()
                .filter(|&q| {
                    q != c
                        && usable(p, q)
                        && usable(q, c)
                        && (gap2(p, c) - gap2(q, c)).abs() <= sigma2(p, q, c)
                        && fit(q, c).rotation >= LESS_MOTION * fit(p, c).rotation
                        && fit(p, c).rotation >= LESS_MOTION * fit(q, c).rotation
                })
                .collect();
            if !others.is_empty() {
                open.push((c, p, others));
            }
        }
    }
    open
}

/// For every take sensor with a default label, the take sensor of the
/// nearest sensored ancestor in the default layout (when present).
fn default_parents(take: &Take) -> Vec<Option<usize>> {
    let t = Template::default_template();
    (0..take.n_sensors())
        .map(|i| {
            let mut g = t.segments.iter().position(|g| g.sensor.as_deref() == Some(take.sensors[i].as_str()))?;
            loop {
                g = t.segments[g].parent?;
                if let Some(label) = t.segments[g].sensor.as_deref() {
                    return take.sensors.iter().position(|l| l == label);
                }
            }
        })
        .collect()
}

/// Sensors that never rotate relative to each other (a rigid group, e.g. a
/// chest and clavicles that never moved) are one body to the data: which of
/// them carries a joint to the outside is not determined by the fits. Rule,
/// from the body's left-right symmetry: the group's widest axis runs between
/// its two farthest outside joints (the shoulders); the hub is the member
/// whose sensor lies nearest the middle of that axis and the other members
/// hang from it; an outside joint far out along the axis (beyond half-way
/// to its end) is carried by the member on its side that reaches furthest out
/// (at least a quarter of the way), the others by the hub (a clavicle carries
/// its arm, the chest carries spine and neck). Before that rule, what the
/// data tells wins: the hub is the member whose rotations to the others (and
/// to outside sensors within [`NEAR_RIGID`] of one) sum to less than
/// [`LEAST_MOVING`] of every other member's (clavicles that moved a degree
/// or two), and an outside joint goes to the member whose fit explains it
/// beyond [`carrier_tolerance`], else to the one of the alike fits that
/// clearly moves least ([`exchange_carriers`]' rules 1 and 2). Sensors with the default
/// labels follow the default layout instead ([`default_layout_edges`]): the
/// sensor placement can defeat the symmetry rule (a chest sensor strapped
/// 10 cm to one side lies further out than a clavicle's).
fn regroup_rigid(
    take: &Take,
    fits: &[PairFit],
    joints_in_a: &[Vec3],
    edges: &mut Vec<(usize, usize)>,
) -> Vec<Vec<usize>> {
    let s = take.n_sensors();
    let rigid_edge = |a: usize, b: usize| fits.iter().any(|f| (f.a, f.b) == (a.min(b), a.max(b)) && f.rigid);
    // groups: components of rigid tree edges
    let mut group: Vec<usize> = (0..s).collect();
    fn find(g: &mut [usize], x: usize) -> usize {
        let mut r = x;
        while g[r] != r {
            r = g[r];
        }
        g[x] = r;
        r
    }
    for &(a, b) in edges.iter() {
        if rigid_edge(a, b) {
            let (ra, rb) = (find(&mut group, a), find(&mut group, b));
            group[ra.max(rb)] = ra.min(rb);
        }
    }
    let mut groups = Vec::new();
    let Some(f0) = (0..take.frames).find(|&f| (0..s).all(|i| take.is_valid(f, i))) else { return groups };
    let pos = |i: usize| take.position(f0, i);
    for g in 0..s {
        let members: Vec<usize> = (0..s).filter(|&i| find(&mut group, i) == g).collect();
        if members.len() < 2 {
            continue;
        }
        groups.push(members.clone());
        // outside joints in world at f0: (outside sensor, position)
        let outside: Vec<(usize, Vec3)> = edges
            .iter()
            .filter_map(|&(a, b)| {
                let (m, o) = if members.contains(&a) && !members.contains(&b) {
                    (a, b)
                } else if members.contains(&b) && !members.contains(&a) {
                    (b, a)
                } else {
                    return None;
                };
                let fi = fits.iter().position(|f| (f.a, f.b) == (m.min(o), m.max(o)))?;
                // the fit's joint is stored in the frame of the pair's first sensor
                let first = fits[fi].a;
                Some((o, pos(first) + take.rotation(f0, first) * joints_in_a[fi]))
            })
            .collect();
        if outside.is_empty() {
            continue;
        }
        // sensors with the default labels (docs/formats.md): the default layout
        // breaks the tie the data leaves
        if let Some(group_edges) = default_layout_edges(take, &members, &outside) {
            edges.retain(|&(a, b)| !members.contains(&a) && !members.contains(&b));
            edges.extend(group_edges);
            continue;
        }
        // the group's widest axis: between its two farthest outside joints
        // (the shoulders of a chest); lateral coordinates from their midpoint
        let mut far = (0, 0, 0.0f64);
        for i in 0..outside.len() {
            for j in i + 1..outside.len() {
                let d = (outside[i].1 - outside[j].1).length();
                if d > far.2 {
                    far = (i, j, d);
                }
            }
        }
        let (axis, mid) = if far.2 > 0.0 {
            ((outside[far.1].1 - outside[far.0].1).normalize(), (outside[far.0].1 + outside[far.1].1) * 0.5)
        } else {
            (Vec3::X, outside[0].1)
        };
        let lateral = |x: Vec3| (x - mid).dot(axis);
        let s = take.n_sensors();
        let fit = |a: usize, b: usize| &fits[pair_index(s, a, b)];
        let gap2 = |a: usize, b: usize| fit(a, b).rms_gap * fit(a, b).rms_gap;
        // the member that moves least relative to the others, when the
        // rotations tell (clavicles that moved a degree or two: the chest);
        // else the member nearest the middle of the axis
        let near: Vec<usize> = members
            .iter()
            .copied()
            .chain(outside.iter().map(|o| o.0).filter(|&o| {
                members.iter().any(|&m| fit(m, o).cost.is_finite() && fit(m, o).rotation < NEAR_RIGID.to_radians())
            }))
            .collect();
        let moves = |m: usize| -> f64 { near.iter().filter(|&&y| y != m).map(|&y| fit(m, y).rotation).sum() };
        let mut by_motion = members.clone();
        by_motion.sort_by(|&a, &b| moves(a).total_cmp(&moves(b)));
        let hub = if moves(by_motion[0]) < LEAST_MOVING * moves(by_motion[1]) {
            by_motion[0]
        } else {
            *members.iter().min_by(|&&a, &&b| lateral(pos(a)).abs().total_cmp(&lateral(pos(b)).abs())).expect("members")
        };
        edges.retain(|&(a, b)| !members.contains(&a) && !members.contains(&b));
        for &m in members.iter().filter(|&&m| m != hub) {
            edges.push((hub, m));
        }
        let half = far.2 * 0.5;
        for (o, x) in outside {
            let tx = lateral(x);
            // the member whose fit explains the joint clearly best (the test
            // of [`exchange_carriers`]' rule 1), if any
            let best = *members.iter().min_by(|&&a, &&b| gap2(a, o).total_cmp(&gap2(b, o))).expect("members");
            let alike: Vec<usize> = members
                .iter()
                .copied()
                .filter(|&m| m == best || gap2(m, o) - gap2(best, o) <= carrier_tolerance(fits, s, best, m, o))
                .collect();
            // of those, the one whose fit clearly moves least (rule 2)
            let least = alike
                .iter()
                .copied()
                .find(|&m| alike.iter().all(|&y| y == m || fit(m, o).rotation < LESS_MOTION * fit(y, o).rotation));
            let carrier = if !fit(best, o).cost.is_finite() {
                hub
            } else if alike.len() == 1 {
                best
            } else if let Some(m) = least {
                m
            } else if tx.abs() < 0.5 * half {
                hub
            } else {
                members
                    .iter()
                    .copied()
                    .filter(|&m| m != hub && lateral(pos(m)) * tx.signum() > 0.25 * tx.abs())
                    .max_by(|&a, &b| (lateral(pos(a)) * tx.signum()).total_cmp(&(lateral(pos(b)) * tx.signum())))
                    .unwrap_or(hub)
            };
            edges.push((carrier, o));
        }
    }
    groups
}

/// The edges of a rigid group and of its outside joints as the default
/// 17-sensor layout has them, when every member and every outside sensor
/// carries a default label and the layout joins them in one way: each member
/// but one hangs from a member, each outside sensor from a member or a member
/// from it. `None` otherwise (the symmetry rule decides).
fn default_layout_edges(take: &Take, members: &[usize], outside: &[(usize, Vec3)]) -> Option<Vec<(usize, usize)>> {
    let t = Template::default_template();
    let index = |i: usize| t.segments.iter().position(|g| g.sensor.as_deref() == Some(take.sensors[i].as_str()));
    // the nearest sensored ancestor of a default segment, as a take column
    let parent_of = |i: usize| -> Option<usize> {
        let mut g = index(i)?;
        loop {
            g = t.segments[g].parent?;
            if let Some(label) = t.segments[g].sensor.as_deref() {
                return take.sensors.iter().position(|l| l == label);
            }
        }
    };
    let mut out = Vec::new();
    let mut roots = 0;
    for &m in members {
        index(m)?;
        match parent_of(m) {
            Some(p) if members.contains(&p) => out.push((p, m)),
            _ => roots += 1,
        }
    }
    if roots != 1 {
        return None;
    }
    for &(o, _) in outside {
        index(o)?;
        match parent_of(o) {
            Some(p) if members.contains(&p) => out.push((p, o)),
            _ => {
                let m = members.iter().copied().find(|&m| parent_of(m) == Some(o))?;
                out.push((o, m));
            }
        }
    }
    Some(out)
}

/// The sensor nearest the centre of the body: among the branching sensors
/// of the tree (three or more joints; all sensors if none branches), the one
/// with the smallest median distance to the centroid of all sensors.
fn centre_sensor(take: &Take, edges: &[(usize, usize)]) -> usize {
    let s = take.n_sensors();
    let degree = |i: usize| edges.iter().filter(|&&(a, b)| a == i || b == i).count();
    let branching: Vec<usize> = (0..s).filter(|&i| degree(i) >= 3).collect();
    let candidates: Vec<usize> = if branching.is_empty() { (0..s).collect() } else { branching };
    let mut d: Vec<Vec<f64>> = vec![Vec::new(); s];
    for f in (0..take.frames).step_by((take.frames / 500).max(1)) {
        let present: Vec<usize> = (0..s).filter(|&i| take.is_valid(f, i)).collect();
        if present.len() < s {
            continue;
        }
        let c = present.iter().map(|&i| take.position(f, i)).sum::<Vec3>() / present.len() as f64;
        for &i in &present {
            d[i].push((take.position(f, i) - c).length());
        }
    }
    candidates
        .into_iter()
        .min_by(|&a, &b| {
            let mut da = d[a].clone();
            let mut db = d[b].clone();
            crate::maths::stats::quantile(&mut da, 0.5).total_cmp(&crate::maths::stats::quantile(&mut db, 0.5))
        })
        .unwrap_or(0)
}

fn axis_name(v: Vec3) -> &'static str {
    let axes = [
        (Vec3::X, "+x"),
        (Vec3::NEG_X, "-x"),
        (Vec3::Y, "+y"),
        (Vec3::NEG_Y, "-y"),
        (Vec3::Z, "+z"),
        (Vec3::NEG_Z, "-z"),
    ];
    axes.iter().max_by(|a, b| a.0.dot(v).total_cmp(&b.0.dot(v))).map_or("+y", |a| a.1)
}

/// The inferred tree as a template (TOML text the user can edit): one
/// segment per sensor, named after it; joints named `PARENT-CHILD`; rest
/// directions from the first frame where all sensors are present (the
/// nearest axis of the direction from the joint to the child's sensor).
pub fn to_toml(take: &Take, topo: &Topology, up: Vec3) -> String {
    let header = "# bodycal skeleton template inferred from the take (bodycal-rs template --auto).\n# Edit names, rest directions and priors as needed; see `bodycal-rs template` for the fields.\n";
    to_toml_with(take, topo, up, header, &|_| String::new())
}

/// [`to_toml`] with another `header` and, after each segment's `sensor`
/// line, the lines `extra(sensor)` (a marker cluster's `markers`).
pub fn to_toml_with(take: &Take, topo: &Topology, up: Vec3, header: &str, extra: &dyn Fn(usize) -> String) -> String {
    let mut out = String::new();
    out.push_str(header);
    out.push_str(&format!(
        "name = \"auto\"\nroot_joint = \"HumanoidRoot\"\n\n[[segment]]\nname = \"{0}\"\nsensor = \"{0}\"\n{1}rest = \"+y\"\n",
        take.sensors[topo.root],
        extra(topo.root)
    ));
    for g in &topo.rigid_groups {
        let names: Vec<&str> = g.iter().map(|&i| take.sensors[i].as_str()).collect();
        out.push_str(&format!(
            "# NOTE: {} never rotated relative to each other: the data cannot tell which of them\n# carries the joints to the outside; bodycal chose by the default layout where the labels are\n# the default ones, else by left-right symmetry. Check those parents.\n",
            names.join(", ")
        ));
    }
    let f0 = (0..take.frames).find(|&f| (0..take.n_sensors()).all(|i| take.is_valid(f, i)));
    // rotation taking the input's up axis to +y, for the rest directions
    let to_canonical = crate::maths::swing(up, Vec3::Y);
    for &(p, c) in &topo.edges {
        let fit = topo.fits.iter().find(|x| (x.a, x.b) == (p.min(c), p.max(c)));
        let note = fit
            .map(|x| {
                format!(
                    "# fit: rms gap {:.1} mm{}\n",
                    x.rms_gap * 1e3,
                    if x.rigid { ", no relative rotation seen" } else { "" }
                )
            })
            .unwrap_or_default();
        let open: String = topo
            .undetermined
            .iter()
            .filter(|(x, chosen, _)| (*x, *chosen) == (c, p) || (*x, *chosen) == (p, c))
            .map(|(x, chosen, others)| {
                let others: Vec<&str> = others.iter().map(|&o| take.sensors[o].as_str()).collect();
                format!(
                    "# NOTE: the fits cannot tell whether {} or {} carries the joint to {}: they hardly\n# move relative to each other; bodycal chose {} (the default layout's shape). Check this parent.\n",
                    take.sensors[*chosen],
                    others.join(" or "),
                    take.sensors[*x],
                    take.sensors[*chosen]
                )
            })
            .collect();
        let note = format!("{note}{open}");
        let rest = f0.map_or("+y", |f| axis_name(to_canonical * (take.position(f, c) - take.position(f, p))));
        out.push_str(&format!(
            "\n{note}[[segment]]\nname = \"{1}\"\nsensor = \"{1}\"\n{2}parent = \"{0}\"\njoint = \"{0}-{1}\"\nrest = \"{rest}\"\n",
            take.sensors[p],
            take.sensors[c],
            extra(c)
        ));
    }
    out
}

/// Infers the template of a take.
pub fn auto_template(take: &Take, up: Vec3) -> Result<(Template, String)> {
    let topo = infer(take)?;
    let text = to_toml(take, &topo, up);
    let t = Template::from_toml_str(&text, "auto template")?;
    Ok((t, text))
}

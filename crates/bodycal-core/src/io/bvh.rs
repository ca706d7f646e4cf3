//! Reader for BVH motion files (the simulator's input: real CMU motions).
//!
//! Grammar accepted (whitespace of any kind, CRLF or LF, indentation free):
//!
//! ```text
//! HIERARCHY
//! ROOT name { OFFSET x y z  CHANNELS n c1..cn  (JOINT name {...} | End Site { OFFSET x y z })* }
//! MOTION
//! Frames: N
//! Frame Time: dt
//! N lines of channel_count numbers
//! ```
//!
//! The hierarchy is tokenised with line numbers; the motion data is read
//! line by line so a short or long line is an error naming its line. Every
//! error is an [`Error::Bvh`] whose place is `origin:line`; no input panics.
//!
//! Convention (standard BVH, as Blender and bvhio): rotation channels listed
//! as `c1 c2 c3` give the local rotation `R_c1(a1) * R_c2(a2) * R_c3(a3)`
//! (intrinsic, column vectors, degrees). World rotation = parent world *
//! local; world position = parent position + parent rotation * local
//! translation, where the local translation is the OFFSET with any position
//! channels replacing their components.

use crate::error::{Error, Result};
use crate::maths::{Quat, Vec3};
use std::path::Path;

/// One BVH channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    Xposition,
    Yposition,
    Zposition,
    Xrotation,
    Yrotation,
    Zrotation,
}

impl Channel {
    fn from_name(s: &str) -> Option<Channel> {
        Some(match s {
            "Xposition" => Channel::Xposition,
            "Yposition" => Channel::Yposition,
            "Zposition" => Channel::Zposition,
            "Xrotation" => Channel::Xrotation,
            "Yrotation" => Channel::Yrotation,
            "Zrotation" => Channel::Zrotation,
            _ => return None,
        })
    }
}

/// A joint of the hierarchy, in file order (a parent precedes its children).
#[derive(Clone, Debug, PartialEq)]
pub struct BvhJoint {
    /// Joint name; End Sites are named `parent + "_end"`.
    pub name: String,
    pub parent: Option<usize>,
    pub offset: Vec3,
    pub channels: Vec<Channel>,
    /// Index of the joint's first channel within a motion line.
    pub channel_start: usize,
    pub is_end_site: bool,
}

/// A BVH file: hierarchy plus motion data.
#[derive(Clone, Debug, PartialEq)]
pub struct BvhMotion {
    pub joints: Vec<BvhJoint>,
    /// Seconds per frame.
    pub frame_time: f64,
    pub frames: usize,
    pub channel_count: usize,
    /// `frames * channel_count` values, row-major (one row per frame).
    pub data: Vec<f64>,
    /// Where the motion came from (file path), used in error places.
    pub origin: String,
}

fn bvh_err(origin: &str, line: usize, message: impl Into<String>) -> Error {
    Error::Bvh { file: origin.to_string(), line: Some(line.max(1)), message: message.into() }
}

/// Most joints (End Sites included) of a BVH skeleton: a body with every
/// finger joint has a few hundred.
pub const MAX_JOINTS: usize = 1000;

/// Whitespace tokenizer that knows the (1-based) line of its last token.
struct Lexer<'a> {
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    toks: std::str::SplitAsciiWhitespace<'a>,
    line: usize,
    peeked: Option<&'a str>,
    origin: &'a str,
}

impl<'a> Lexer<'a> {
    fn next(&mut self) -> Option<&'a str> {
        if let Some(t) = self.peeked.take() {
            return Some(t);
        }
        loop {
            if let Some(t) = self.toks.next() {
                return Some(t);
            }
            let (i, l) = self.lines.next()?;
            self.line = i + 1;
            self.toks = l.split_ascii_whitespace();
        }
    }
    /// The tokens left on the current line.
    fn rest_of_line(&mut self) -> Vec<&'a str> {
        self.peeked.take().into_iter().chain(&mut self.toks).collect()
    }
    fn err(&self, message: impl Into<String>) -> Error {
        bvh_err(self.origin, self.line, message)
    }
    fn expect(&mut self, word: &str, after: &str) -> Result<()> {
        match self.next() {
            Some(t) if t == word => Ok(()),
            Some(t) => Err(self.err(format!("expected {word}{after}, got {t:?}"))),
            None => Err(self.err(format!("expected {word}{after}, got end of file"))),
        }
    }
    fn number(&mut self, after: &str) -> Result<f64> {
        let t = self.next().ok_or_else(|| self.err(format!("expected a number after {after}, got end of file")))?;
        let v: f64 = t.parse().map_err(|_| self.err(format!("expected a number after {after}, got {t:?}")))?;
        if !v.is_finite() {
            return Err(self.err(format!("non-finite number {t:?} after {after}")));
        }
        Ok(v)
    }
    fn count(&mut self, after: &str) -> Result<usize> {
        let t = self.next().ok_or_else(|| self.err(format!("expected a count after {after}, got end of file")))?;
        t.parse().map_err(|_| self.err(format!("expected a count after {after}, got {t:?}")))
    }
}

impl BvhMotion {
    /// Reads and parses a BVH file; the origin of errors is the path as given.
    pub fn read(path: &Path) -> Result<BvhMotion> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let origin = path.display().to_string();
        match std::str::from_utf8(&bytes) {
            Ok(text) => Self::parse(text, &origin),
            Err(e) => {
                let line = 1 + bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count();
                Err(bvh_err(&origin, line, "not UTF-8 text"))
            }
        }
    }

    /// Parses BVH text; `origin` names the source in error places.
    pub fn parse(text: &str, origin: &str) -> Result<BvhMotion> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let (lines, toks) = (text.lines().enumerate(), "".split_ascii_whitespace());
        let mut lx = Lexer { lines, toks, line: 1, peeked: None, origin };
        lx.expect("HIERARCHY", "")?;
        let mut joints: Vec<BvhJoint> = Vec::new();
        let mut has_offset: Vec<bool> = Vec::new();
        let mut stack: Vec<usize> = Vec::new(); // joints whose `{` is open
        let mut names: std::collections::HashSet<String> = std::collections::HashSet::new();
        let mut channel_count = 0usize;
        loop {
            let Some(tok) = lx.next() else {
                return Err(match stack.last() {
                    Some(&j) => lx.err(format!("unexpected end of file: missing }} of joint {:?}", joints[j].name)),
                    None => lx.err("missing MOTION section"),
                });
            };
            let top = stack.last().copied();
            let in_end_site = top.is_some_and(|j| joints[j].is_end_site);
            match tok {
                "ROOT" | "JOINT" | "End" => {
                    if tok == "ROOT" && top.is_some() {
                        return Err(lx.err("ROOT inside a joint (unbalanced braces?)"));
                    }
                    if tok != "ROOT" && top.is_none() {
                        return Err(lx.err(format!("{tok} outside of a ROOT (unbalanced braces?)")));
                    }
                    if in_end_site {
                        return Err(lx.err(format!("{tok} inside an End Site")));
                    }
                    let name = if tok == "End" {
                        lx.expect("Site", " after End")?;
                        format!("{}_end", joints[top.unwrap_or(0)].name)
                    } else {
                        // Names may contain spaces: take the rest of the line.
                        let mut words = lx.rest_of_line();
                        if words.last() == Some(&"{") {
                            lx.peeked = words.pop();
                        }
                        if words.is_empty() {
                            return Err(lx.err(format!("expected a joint name after {tok}")));
                        }
                        let name = words.join(" ");
                        if !names.insert(name.clone()) {
                            return Err(lx.err(format!("duplicate joint name {name:?}")));
                        }
                        name
                    };
                    lx.expect("{", &format!(" after {tok} {name}"))?;
                    if joints.len() == MAX_JOINTS {
                        return Err(lx.err(format!(
                            "more than {MAX_JOINTS} joints (End Sites included): not the skeleton of a body"
                        )));
                    }
                    stack.push(joints.len());
                    has_offset.push(false);
                    joints.push(BvhJoint {
                        name,
                        parent: top,
                        offset: Vec3::ZERO,
                        channels: Vec::new(),
                        channel_start: channel_count,
                        is_end_site: tok == "End",
                    });
                }
                "OFFSET" => {
                    let j = top.ok_or_else(|| lx.err("OFFSET outside of a joint"))?;
                    if has_offset[j] {
                        return Err(lx.err(format!("second OFFSET in joint {:?}", joints[j].name)));
                    }
                    let v = [lx.number("OFFSET")?, lx.number("OFFSET")?, lx.number("OFFSET")?];
                    joints[j].offset = Vec3::from_array(v);
                    has_offset[j] = true;
                }
                "CHANNELS" => {
                    let j = top.ok_or_else(|| lx.err("CHANNELS outside of a joint"))?;
                    if in_end_site {
                        return Err(lx.err("CHANNELS inside an End Site"));
                    }
                    if !joints[j].channels.is_empty() {
                        return Err(lx.err(format!("second CHANNELS in joint {:?}", joints[j].name)));
                    }
                    let n = lx.count("CHANNELS")?;
                    if n > 6 {
                        return Err(lx.err(format!("CHANNELS {n}: at most 6 channels per joint")));
                    }
                    let mut chans = Vec::with_capacity(n);
                    for _ in 0..n {
                        let t = lx.next().ok_or_else(|| lx.err("expected a channel name, got end of file"))?;
                        let c = Channel::from_name(t).ok_or_else(|| lx.err(format!("unknown channel {t:?}")))?;
                        if chans.contains(&c) {
                            return Err(lx.err(format!("duplicate channel {t:?}")));
                        }
                        chans.push(c);
                    }
                    joints[j].channel_start = channel_count;
                    channel_count += n;
                    joints[j].channels = chans;
                }
                "}" => {
                    let j = stack.pop().ok_or_else(|| lx.err("unbalanced braces: } without a joint"))?;
                    if !has_offset[j] {
                        return Err(lx.err(format!("joint {:?} has no OFFSET", joints[j].name)));
                    }
                }
                "MOTION" => {
                    if let Some(&j) = stack.last() {
                        let name = &joints[j].name;
                        return Err(lx.err(format!("unbalanced braces: MOTION before the }} of joint {name:?}")));
                    }
                    break;
                }
                _ => return Err(lx.err(format!("unexpected {tok:?} in the hierarchy"))),
            }
        }
        if joints.is_empty() {
            return Err(lx.err("no ROOT before MOTION"));
        }
        if channel_count == 0 {
            return Err(lx.err("the hierarchy has no CHANNELS"));
        }
        lx.expect("Frames:", " after MOTION")?;
        let frames = lx.count("Frames:")?;
        lx.expect("Frame", " after Frames")?;
        lx.expect("Time:", " after Frame")?;
        let frame_time = lx.number("Frame Time:")?;
        if frame_time <= 0.0 {
            return Err(lx.err(format!("Frame Time must be positive, got {frame_time}")));
        }
        if let Some(t) = lx.rest_of_line().first() {
            return Err(lx.err(format!("unexpected {t:?} after Frame Time")));
        }
        // Data: one non-blank line per frame. Never reserve more than the text can hold.
        let mut data = Vec::with_capacity((frames.saturating_mul(channel_count)).min(text.len() / 2));
        let (mut read, mut last_line) = (0usize, lx.line);
        for (i, line) in lx.lines.by_ref() {
            let line_no = i + 1;
            if line.trim_ascii().is_empty() {
                continue;
            }
            if read == frames {
                return Err(bvh_err(origin, line_no, format!("more motion lines than Frames: {frames}")));
            }
            let start = data.len();
            for t in line.split_ascii_whitespace() {
                match t.parse::<f64>() {
                    Ok(v) if v.is_finite() => data.push(v),
                    Ok(_) => return Err(bvh_err(origin, line_no, format!("non-finite number {t:?} in motion data"))),
                    Err(_) => {
                        return Err(bvh_err(origin, line_no, format!("expected a number in motion data, got {t:?}")))
                    }
                }
            }
            let n = data.len() - start;
            if n != channel_count {
                return Err(bvh_err(origin, line_no, format!("motion line has {n} values, expected {channel_count}")));
            }
            read += 1;
            last_line = line_no;
        }
        if read < frames {
            return Err(bvh_err(origin, last_line, format!("motion data ends after {read} of Frames: {frames}")));
        }
        Ok(BvhMotion { joints, frame_time, frames, channel_count, data, origin: origin.to_string() })
    }

    /// Index of the first joint called `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The channel values of joint `j` at frame `f` (panics if out of range).
    fn values(&self, f: usize, j: usize) -> &[f64] {
        let jt = &self.joints[j];
        let s = f * self.channel_count + jt.channel_start;
        &self.data[s..s + jt.channels.len()]
    }

    /// Local rotation of joint `j` at frame `f`: the product of its rotation
    /// channels in the listed order (degrees). Panics if `f` or `j` is out of range.
    pub fn local_rotation(&self, f: usize, j: usize) -> Quat {
        let mut q = Quat::IDENTITY;
        for (c, &v) in self.joints[j].channels.iter().zip(self.values(f, j)) {
            let a = v.to_radians();
            q *= match c {
                Channel::Xrotation => Quat::from_rotation_x(a),
                Channel::Yrotation => Quat::from_rotation_y(a),
                Channel::Zrotation => Quat::from_rotation_z(a),
                _ => continue,
            };
        }
        q.normalize()
    }

    /// Local translation of joint `j` at frame `f`: its offset, with position
    /// channels replacing the matching components. Panics if out of range.
    pub fn local_translation(&self, f: usize, j: usize) -> Vec3 {
        let mut t = self.joints[j].offset;
        for (c, &v) in self.joints[j].channels.iter().zip(self.values(f, j)) {
            match c {
                Channel::Xposition => t.x = v,
                Channel::Yposition => t.y = v,
                Channel::Zposition => t.z = v,
                _ => {}
            }
        }
        t
    }

    /// World position and rotation of every joint at frame `f` (End Sites:
    /// their position, their parent's rotation). Panics if `f >= frames`.
    pub fn forward_kinematics(&self, f: usize, positions: &mut Vec<Vec3>, rotations: &mut Vec<Quat>) {
        positions.clear();
        rotations.clear();
        for (j, jt) in self.joints.iter().enumerate() {
            let (r, t) = (self.local_rotation(f, j), self.local_translation(f, j));
            let (p, q) = match jt.parent {
                Some(p) if p < j => (positions[p] + rotations[p] * t, rotations[p] * r),
                _ => (t, r),
            };
            positions.push(p);
            rotations.push(q);
        }
    }

    /// Concatenates clips of the same skeleton (same names, parents, End
    /// Sites and channel layout, offsets within 1e-9; frame times within
    /// 1e-6 relative). The origin of the result joins the clips' origins with `+`.
    pub fn concat(clips: Vec<BvhMotion>) -> Result<BvhMotion> {
        let mut it = clips.into_iter();
        let none = || Error::bvh("concat", "no clips to concatenate");
        let mut out = it.next().ok_or_else(none)?;
        for c in it {
            let fail = |m: String| {
                let message = format!("{m} (cannot concatenate with {})", out.origin);
                Err::<BvhMotion, Error>(Error::Bvh { file: c.origin.clone(), line: None, message })
            };
            if c.joints.len() != out.joints.len() || c.channel_count != out.channel_count {
                let (n, k) = (out.joints.len(), out.channel_count);
                return fail(format!("{} joints / {} channels, expected {n} / {k}", c.joints.len(), c.channel_count));
            }
            for (a, b) in c.joints.iter().zip(&out.joints) {
                let same = a.name == b.name
                    && a.parent == b.parent
                    && a.is_end_site == b.is_end_site
                    && a.channels == b.channels
                    && a.channel_start == b.channel_start;
                if !same || (a.offset - b.offset).abs().max_element() > 1e-9 {
                    return fail(format!("joint {:?} differs from joint {:?}", a.name, b.name));
                }
            }
            if (c.frame_time - out.frame_time).abs() > 1e-6 * out.frame_time.abs().max(c.frame_time.abs()) {
                return fail(format!("Frame Time {} differs from {}", c.frame_time, out.frame_time));
            }
            out.frames += c.frames;
            out.data.extend_from_slice(&c.data);
            out.origin = format!("{}+{}", out.origin, c.origin);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maths::Mat3;

    /// Root with 6 channels, one joint "A" (ZYX), one End Site.
    const CHAIN: &str = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n\
        \tJOINT A\n\t{\n\t\tOFFSET 1 0 0\n\t\tCHANNELS 3 Zrotation Yrotation Xrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 1 0\n\t\t}\n\t}\n}\n\
        MOTION\nFrames: 2\nFrame Time: .0083333\n1 2 3 90 0 0 0 0 90\n0 0 0 0 0 0 0 0 0\n";

    fn close(a: Vec3, b: Vec3) -> bool {
        (a - b).abs().max_element() < 1e-12
    }
    fn rot(axis: char, deg: f64) -> Mat3 {
        let (s, c) = deg.to_radians().sin_cos();
        match axis {
            'X' => Mat3::from_cols(Vec3::X, Vec3::new(0.0, c, s), Vec3::new(0.0, -s, c)),
            'Y' => Mat3::from_cols(Vec3::new(c, 0.0, -s), Vec3::Y, Vec3::new(s, 0.0, c)),
            _ => Mat3::from_cols(Vec3::new(c, s, 0.0), Vec3::new(-s, c, 0.0), Vec3::Z),
        }
    }
    fn msg(text: &str) -> String {
        BvhMotion::parse(text, "walk.bvh").unwrap_err().to_string()
    }

    #[test]
    fn two_joint_chain_fk_by_hand() {
        let m = BvhMotion::parse(CHAIN, "chain.bvh").unwrap();
        assert_eq!((m.frames, m.channel_count, m.joints.len()), (2, 9, 3));
        assert_eq!(m.frame_time, 0.0083333);
        assert_eq!(m.joints[1].channel_start, 6);
        assert_eq!(m.joints[2].name, "A_end");
        assert!(m.joints[2].is_end_site && m.joints[2].channels.is_empty());
        assert_eq!(m.joint_index("A"), Some(1));
        assert_eq!(m.joint_index("nope"), None);
        let (mut p, mut r) = (Vec::new(), Vec::new());
        m.forward_kinematics(0, &mut p, &mut r);
        // root at (1,2,3) turned 90 deg about Z; A = root + Rz90 (1,0,0);
        // end = A + Rz90 Rx90 (0,1,0) = A + (0,0,1).
        assert!(close(p[0], Vec3::new(1.0, 2.0, 3.0)));
        assert!(close(p[1], Vec3::new(1.0, 3.0, 3.0)));
        assert!(close(p[2], Vec3::new(1.0, 3.0, 4.0)));
        assert!(r[1].angle_between(r[2]) < 1e-12, "end site has its parent's rotation");
        let want = rot('Z', 90.0) * rot('X', 90.0);
        assert!(Mat3::from_quat(r[1]).abs_diff_eq(want, 1e-12));
        m.forward_kinematics(1, &mut p, &mut r);
        assert!(close(p[2], Vec3::new(1.0, 1.0, 0.0)) && p.len() == 3);
    }

    #[test]
    fn rotation_order_is_respected() {
        let text = |order: &str| {
            format!("HIERARCHY\nROOT R\n{{\nOFFSET 0 0 0\nCHANNELS 3 {order}\n}}\nMOTION\nFrames: 1\nFrame Time: 0.01\n30 40 50\n")
        };
        let zyx = BvhMotion::parse(&text("Zrotation Yrotation Xrotation"), "a").unwrap().local_rotation(0, 0);
        let zxy = BvhMotion::parse(&text("Zrotation Xrotation Yrotation"), "b").unwrap().local_rotation(0, 0);
        let want_zyx = rot('Z', 30.0) * rot('Y', 40.0) * rot('X', 50.0);
        let want_zxy = rot('Z', 30.0) * rot('X', 40.0) * rot('Y', 50.0);
        assert!(Mat3::from_quat(zyx).abs_diff_eq(want_zyx, 1e-12));
        assert!(Mat3::from_quat(zxy).abs_diff_eq(want_zxy, 1e-12));
        assert!(zyx.angle_between(zxy) > 0.1);
    }

    #[test]
    fn position_channels_replace_offset_components() {
        let text = "HIERARCHY\nROOT R\n{\nOFFSET 5 6 7\nCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n\
            JOINT S\n{\nOFFSET 1 2 3\nCHANNELS 2 Yposition Xrotation\nEnd Site\n{\nOFFSET 0 0 1\n}\n}\n}\n\
            MOTION\nFrames: 1\nFrame Time: 0.01\n10 20 30 0 0 0 -4 90\n";
        let m = BvhMotion::parse(text, "p").unwrap();
        assert_eq!(m.local_translation(0, 0), Vec3::new(10.0, 20.0, 30.0));
        assert_eq!(m.local_translation(0, 1), Vec3::new(1.0, -4.0, 3.0));
        let (mut p, mut r) = (Vec::new(), Vec::new());
        m.forward_kinematics(0, &mut p, &mut r);
        assert!(close(p[1], Vec3::new(11.0, 16.0, 33.0)));
        assert!(close(p[2], Vec3::new(11.0, 15.0, 33.0)), "{:?}", p[2]); // Rx90 (0,0,1) = (0,-1,0)
    }

    #[test]
    fn messy_whitespace_crlf_and_names_with_spaces() {
        let text = "\u{feff}HIERARCHY\r\nROOT  Hips {\r\n   OFFSET\t0.5 -0.00000 .25\r\nCHANNELS 3 Xposition Yposition Zposition \r\n\
            JOINT Left Arm\n{\n\t \tOFFSET 1 1 1\nCHANNELS 1 Zrotation\n}\n}\r\nMOTION\r\nFrames:\t2\r\nFrame Time:\t.0083333\r\n\
            1 2 3 4\r\n\t5  6\t7 8 \r\n\r\n\n";
        let m = BvhMotion::parse(text, "messy").unwrap();
        assert_eq!(m.joints[0].offset, Vec3::new(0.5, 0.0, 0.25));
        assert_eq!(m.joints[1].name, "Left Arm");
        assert_eq!(m.data, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
    }

    #[test]
    fn error_messages_name_file_and_line() {
        assert_eq!(msg("HIERARCH\nROOT a"), "walk.bvh:1: expected HIERARCHY, got \"HIERARCH\"");
        assert_eq!(msg(""), "walk.bvh:1: expected HIERARCHY, got end of file");
        let bad_offset = CHAIN.replace("OFFSET 1 0 0", "OFFSET 1 abc 0");
        assert_eq!(msg(&bad_offset), "walk.bvh:8: expected a number after OFFSET, got \"abc\"");
        let bad_chan =
            CHAIN.replace("Zrotation Yrotation Xrotation\n\t\tEnd", "Zrotation Wrotation Xrotation\n\t\tEnd");
        assert_eq!(msg(&bad_chan), "walk.bvh:9: unknown channel \"Wrotation\"");
        let short = CHAIN.replace("0 0 90\n", "0 90\n");
        assert_eq!(msg(&short), "walk.bvh:19: motion line has 8 values, expected 9");
        let long = CHAIN.replace("0 0 90\n", "0 0 90 1\n");
        assert_eq!(msg(&long), "walk.bvh:19: motion line has 10 values, expected 9");
        assert_eq!(msg(&CHAIN.replace("Frames: 2", "Frames: 3")), "walk.bvh:20: motion data ends after 2 of Frames: 3");
        assert_eq!(msg(&format!("{CHAIN}\n1 1 1 1 1 1 1 1 1\n")), "walk.bvh:22: more motion lines than Frames: 2");
        assert!(msg(&CHAIN.replace("\t}\n}\n", "\t}\n}\n}\n")).starts_with("walk.bvh:16: unbalanced braces"));
        assert!(msg(&CHAIN.replace("\t}\n}\n", "\t}\n"))
            .contains("unbalanced braces: MOTION before the } of joint \"Hips\""));
        assert_eq!(msg(&CHAIN[..CHAIN.find("MOTION").unwrap()]), "walk.bvh:15: missing MOTION section");
        assert!(msg(&CHAIN.replace("OFFSET 0 1 0", "OFFSET 0 inf 0")).starts_with("walk.bvh:12: non-finite number"));
        assert!(msg(&CHAIN.replace("0 0 90\n", "0 NaN 90\n")).starts_with("walk.bvh:19: non-finite number"));
        assert!(msg(&CHAIN.replace("1 2 3 90", "1 2 x 90")).contains("got \"x\""));
        assert!(msg(&CHAIN.replace(".0083333", "0")).contains("Frame Time must be positive"));
        assert!(msg(&CHAIN.replace("Frames: 2", "Frames: -2")).contains("expected a count after Frames:"));
        assert!(msg(&CHAIN.replace("JOINT A", "JOINT Hips")).contains("duplicate joint name"));
        assert!(msg(&CHAIN.replace("\t\tEnd Site", "\t\tEnd Zone")).contains("expected Site after End"));
        assert!(msg(&CHAIN.replace("\t\t\tOFFSET 0 1 0\n", "")).contains("joint \"A_end\" has no OFFSET"));
    }

    /// A skeleton nested 100 000 deep is refused at its 1001st joint, at
    /// once (the duplicate-name check is a set, not a scan).
    #[test]
    fn deep_skeletons_are_refused_promptly() {
        let n = 100_000;
        let mut text = String::from("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n");
        for k in 0..n {
            text.push_str(&format!("JOINT j{k}\n{{\nOFFSET 0 1 0\n"));
        }
        text.push_str(&"}\n".repeat(n + 1));
        text.push_str("MOTION\nFrames: 1\nFrame Time: 0.01\n0 0 0\n");
        let e = msg(&text);
        assert!(e.contains(&format!("more than {MAX_JOINTS} joints")), "{e}");
        assert!(e.starts_with(&format!("walk.bvh:{}:", 7 + 3 * (MAX_JOINTS - 1))), "{e}");
    }

    #[test]
    fn truncated_and_garbled_input_never_panics() {
        for cut in 0..CHAIN.len() {
            let r = BvhMotion::parse(&CHAIN[..cut], "t");
            // a cut inside the last line's trailing newline is the only valid prefix
            assert!(r.is_err() || cut + 1 == CHAIN.len(), "cut {cut}");
        }
        let mut state = 12345u64;
        for _ in 0..2000 {
            let mut bytes = CHAIN.as_bytes().to_vec();
            for _ in 0..3 {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let i = (state >> 33) as usize % bytes.len();
                bytes[i] = b"{} 0.-9\nxJOINTEnd"[(state >> 20) as usize % 17];
            }
            if let Ok(m) = BvhMotion::parse(std::str::from_utf8(&bytes).unwrap(), "g") {
                let (mut p, mut r) = (Vec::new(), Vec::new());
                (0..m.frames).for_each(|f| m.forward_kinematics(f, &mut p, &mut r));
            }
        }
    }

    #[test]
    fn concat_checks_skeleton_and_frame_time() {
        let a = BvhMotion::parse(CHAIN, "a.bvh").unwrap();
        let b = BvhMotion::parse(&CHAIN.replace(".0083333", "0.00833330001"), "b.bvh").unwrap();
        let c = BvhMotion::concat(vec![a.clone(), b]).unwrap();
        assert_eq!((c.frames, c.data.len(), c.origin.as_str()), (4, 36, "a.bvh+b.bvh"));
        assert_eq!(c.local_translation(2, 0), Vec3::new(1.0, 2.0, 3.0));
        let slow = BvhMotion::parse(&CHAIN.replace(".0083333", "0.01"), "slow.bvh").unwrap();
        let e = BvhMotion::concat(vec![a.clone(), slow]).unwrap_err().to_string();
        assert!(e.starts_with("slow.bvh: Frame Time 0.01 differs"), "{e}");
        let other = BvhMotion::parse(&CHAIN.replace("OFFSET 1 0 0", "OFFSET 1.001 0 0"), "o.bvh").unwrap();
        assert!(BvhMotion::concat(vec![a.clone(), other]).is_err());
        assert!(BvhMotion::concat(vec![]).is_err());
    }

    #[test]
    fn read_names_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("walk.bvh");
        std::fs::write(&path, CHAIN.replace("OFFSET 1 0 0", "OFFSET 1 abc 0")).unwrap();
        let e = BvhMotion::read(&path).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{}:8: expected a number", path.display())), "{e}");
        std::fs::write(&path, b"HIERARCHY\nROOT \xff\n").unwrap();
        assert!(BvhMotion::read(&path).unwrap_err().to_string().ends_with(":2: not UTF-8 text"));
        let missing = BvhMotion::read(&dir.path().join("none.bvh")).unwrap_err();
        assert!(matches!(missing, Error::NotFound { .. }));
        std::fs::write(&path, CHAIN).unwrap();
        assert_eq!(BvhMotion::read(&path).unwrap().frames, 2);
    }
}

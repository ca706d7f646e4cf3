//! Option types, defined once. Each option with a fixed set of values is an
//! enum made by [`choices!`]: its spelling (`FromStr`, `Display`), its values
//! ([`Choice::all`]) and, with the `clap` feature, the CLI's `ValueEnum`; the
//! Python binding parses keywords with the same `FromStr`. Numeric options
//! are checked by the `validate` of their options struct
//! ([`crate::calibrate::CalibrateOptions::validate`],
//! [`crate::relax::RelaxOptions::validate`]), whichever front end set them.
//! Errors name the option neutrally ([`crate::error::option`]), and each
//! front end spells it its way.

use crate::error::{Error, Result};
use crate::maths::Vec3;
use std::path::PathBuf;

/// An option with a fixed set of values.
pub trait Choice: Sized + Copy + 'static {
    /// The option's neutral name (`joint_fit`).
    const OPTION: &'static str;
    /// Every value with its spelling, the default first where there is one.
    fn all() -> &'static [(Self, &'static str)];
    fn name(self) -> &'static str;
    /// The value spelled `s`.
    fn parse(s: &str) -> Result<Self> {
        Self::all().iter().find(|(_, n)| *n == s).map(|(v, _)| *v).ok_or_else(|| {
            let names: Vec<&str> = Self::all().iter().map(|(_, n)| *n).collect();
            Error::option(Self::OPTION, format!("{s:?}: expected one of {}", names.join(", ")))
        })
    }
}

/// An enum of option values with its spelling: `FromStr`, `Display`,
/// [`Choice`] and (feature `clap`) `clap::ValueEnum`.
#[macro_export]
macro_rules! choices {
    ($(#[$m:meta])* $vis:vis enum $name:ident ($option:literal) { $($(#[$vm:meta])* $var:ident = $text:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        $vis enum $name { $($(#[$vm])* $var),+ }

        impl $crate::options::Choice for $name {
            const OPTION: &'static str = $option;
            fn all() -> &'static [(Self, &'static str)] {
                &[$(($name::$var, $text)),+]
            }
            fn name(self) -> &'static str {
                match self { $($name::$var => $text),+ }
            }
        }

        impl ::std::str::FromStr for $name {
            type Err = $crate::error::Error;
            fn from_str(s: &str) -> $crate::error::Result<Self> {
                <Self as $crate::options::Choice>::parse(s)
            }
        }

        impl ::std::fmt::Display for $name {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str(<Self as $crate::options::Choice>::name(*self))
            }
        }

        #[cfg(feature = "clap")]
        impl ::clap::ValueEnum for $name {
            fn value_variants<'a>() -> &'a [Self] {
                &[$($name::$var),+]
            }
            fn to_possible_value(&self) -> Option<::clap::builder::PossibleValue> {
                Some(::clap::builder::PossibleValue::new(<Self as $crate::options::Choice>::name(*self)))
            }
        }
    };
}

choices! {
    /// Which axis of the input points up (`--up`): `auto` (default) finds it
    /// in the take ([`crate::calibrate::checks::resolve_up`]).
    #[derive(Default)]
    pub enum Up ("up") {
        #[default]
        Auto = "auto", PosY = "+y", NegY = "-y", PosX = "+x", NegX = "-x", PosZ = "+z", NegZ = "-z",
    }
}

choices! {
    /// The order of a take's quaternion components (`--quaternion-order`):
    /// scalar first, as bodycal writes them, or scalar last (scipy's
    /// `Rotation.as_quat()`, Unity, ROS). Not given: scalar first, checked
    /// against the other order ([`crate::calibrate::checks::check_quaternion_order`]).
    pub enum QuaternionOrder ("quaternion_order") {
        Wxyz = "wxyz", Xyzw = "xyzw",
    }
}

choices! {
    /// A check before solving that the user overrides (`--accept`): the take's
    /// size in its units, an explicit up axis the take disagrees with.
    pub enum Accept ("accept") {
        Units = "units", Up = "up",
    }
}

impl QuaternionOrder {
    /// `q` in this order, as `(w, x, y, z)`.
    #[inline]
    pub fn to_wxyz(self, q: [f64; 4]) -> [f64; 4] {
        match self {
            QuaternionOrder::Wxyz => q,
            QuaternionOrder::Xyzw => [q[3], q[0], q[1], q[2]],
        }
    }
}

impl Up {
    /// The six axes, without `auto`.
    pub const AXES: [Up; 6] = [Up::PosX, Up::NegX, Up::PosY, Up::NegY, Up::PosZ, Up::NegZ];

    /// The unit vector of the axis; `auto` is +y, the axis the core falls
    /// back on (front ends resolve `auto` first with
    /// [`crate::calibrate::checks::resolve_up`]).
    pub fn vector(self) -> Vec3 {
        match self {
            Up::Auto => Vec3::Y,
            Up::PosX => Vec3::X,
            Up::NegX => Vec3::NEG_X,
            Up::PosY => Vec3::Y,
            Up::NegY => Vec3::NEG_Y,
            Up::PosZ => Vec3::Z,
            Up::NegZ => Vec3::NEG_Z,
        }
    }
}

/// The character of `character.glb` (`--character default|none|PATH.glb`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum Character {
    /// A segmented body built from the calibration.
    #[default]
    Default,
    /// No `character.glb`.
    None,
    /// A user's glTF humanoid (.glb).
    File(PathBuf),
}

impl std::str::FromStr for Character {
    type Err = Error;
    fn from_str(s: &str) -> Result<Character> {
        Ok(match s {
            "default" => Character::Default,
            "none" => Character::None,
            "" => return Err(Error::option("character", "expected default, none or the path of a .glb file")),
            path => Character::File(path.into()),
        })
    }
}

impl std::fmt::Display for Character {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Character::Default => f.write_str("default"),
            Character::None => f.write_str("none"),
            Character::File(p) => write!(f, "{}", p.display()),
        }
    }
}

/// Where the skeleton template comes from (`--template default|auto|PATH`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum TemplateSource {
    /// The built-in 17-sensor layout.
    #[default]
    Default,
    /// The tree inferred from the take ([`crate::calibrate::topology`]).
    Auto,
    /// A template file (TOML).
    File(PathBuf),
}

impl std::str::FromStr for TemplateSource {
    type Err = Error;
    fn from_str(s: &str) -> Result<TemplateSource> {
        Ok(match s {
            "default" => TemplateSource::Default,
            "auto" => TemplateSource::Auto,
            "" => return Err(Error::option("template", "expected default, auto or the path of a template (TOML)")),
            path => TemplateSource::File(path.into()),
        })
    }
}

impl std::fmt::Display for TemplateSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TemplateSource::Default => f.write_str("default"),
            TemplateSource::Auto => f.write_str("auto"),
            TemplateSource::File(p) => write!(f, "{}", p.display()),
        }
    }
}

/// One end of a frame range (`--start`, `--end`; `start=`, `end=`): a frame
/// number, or a time in seconds on the take's time axis (`2.5s`; the time of
/// frame `f` is `start_time + f / fps`, [`crate::take::Take::time`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrameBound {
    Frame(usize),
    Seconds(f64),
}

impl FrameBound {
    /// Parses `120` (a frame) or `2.5s` (seconds) for the option `name`.
    pub fn parse_for(name: &str, s: &str) -> Result<FrameBound> {
        let t = s.trim();
        let bad = || {
            Error::option(name, format!("{s:?}: expected a frame number (120) or a time in seconds with an `s` (2.5s)"))
        };
        if let Some(secs) = t.strip_suffix('s') {
            let x: f64 = secs.trim().parse().map_err(|_| bad())?;
            return FrameBound::seconds(name, x);
        }
        t.parse::<usize>().map(FrameBound::Frame).map_err(|_| bad())
    }

    /// A time in seconds, checked: a finite number, not negative.
    pub fn seconds(name: &str, x: f64) -> Result<FrameBound> {
        if !(x.is_finite() && x >= 0.0) {
            return Err(Error::option(name, format!("{}: expected a time of at least 0 s", number(x))));
        }
        Ok(FrameBound::Seconds(x))
    }

    /// The frame of this bound in a take at `fps` whose frame `f` is at
    /// `start_time + (first + f) / fps` s: a time is the first frame at or
    /// after it (within a microsecond of a frame's time: that frame).
    fn frame(self, fps: f64, start_time: f64, first: usize) -> std::result::Result<usize, f64> {
        match self {
            FrameBound::Frame(f) => Ok(f),
            FrameBound::Seconds(t) => {
                let x = ((t - start_time) * fps - 1e-6 * fps).ceil() - first as f64;
                if x < 0.0 {
                    Err(t)
                } else {
                    Ok(x as usize)
                }
            }
        }
    }
}

impl std::fmt::Display for FrameBound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameBound::Frame(n) => write!(f, "{n}"),
            FrameBound::Seconds(t) => write!(f, "{}s", number(*t)),
        }
    }
}

/// The frames a command works on (`--start`, `--end`; `start=`, `end=`):
/// `start <= frame < end`, each end a [`FrameBound`]; not given: the first
/// frame, the end of the take. The frames of other options
/// (`tpose_frame`, `report_frame`) count from the range's first frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameRange {
    pub start: Option<FrameBound>,
    pub end: Option<FrameBound>,
}

impl FrameRange {
    /// True when the range is the whole take (nothing given).
    pub fn is_all(&self) -> bool {
        self.start.is_none() && self.end.is_none()
    }

    /// `(first, end)` frames of the range in a take of `frames` frames at
    /// `fps` whose frame `f` is at `start_time + (first + f) / fps` s
    /// ([`crate::take::Take::time`]); a bound outside the take, or a range
    /// that is empty or reversed, is an error naming the option.
    pub fn resolve(&self, frames: usize, fps: f64, start_time: f64, first: usize) -> Result<(usize, usize)> {
        let time = |f: usize| start_time + (first + f) as f64 / fps;
        let span = format!(
            "the take has {frames} frames, 0 to {}, at {:.3} to {:.3} s",
            frames.saturating_sub(1),
            time(0),
            time(frames.saturating_sub(1))
        );
        let at = |name: &str, b: FrameBound| {
            b.frame(fps, start_time, first).map_err(|t| {
                Error::option(name, format!("{}: before the take's first frame ({span})", FrameBound::Seconds(t)))
            })
        };
        let a = self.start.map(|b| at("start", b)).transpose()?.unwrap_or(0);
        let b = self.end.map(|b| at("end", b)).transpose()?.unwrap_or(frames);
        if let Some(s) = self.start.filter(|_| a >= frames) {
            return Err(Error::option("start", format!("{s}: at or after the take's end ({span})")));
        }
        if let Some(e) = self.end.filter(|_| b > frames) {
            return Err(Error::option("end", format!("{e}: past the take's end ({span}; ⟨end⟩ is exclusive)")));
        }
        if a >= b {
            return Err(match (self.start, self.end) {
                (Some(s), Some(e)) => Error::option(
                    "start",
                    format!("{s} is not before ⟨end⟩ {e} (frames {a} and {b}): the range holds no frame"),
                ),
                (None, Some(e)) => Error::option(
                    "end",
                    format!("{e} is frame {b}, the take's first: the range before it holds no frame"),
                ),
                _ => Error::option("start", format!("the range holds no frame ({span})")),
            });
        }
        Ok((a, b))
    }
}

/// Most worker threads a run starts: 4 per core of this machine (at least
/// 4). More would only wait on each other, and thousands take minutes to
/// start; the results are the same for any count.
pub fn max_threads() -> usize {
    4 * std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Checks `threads` (`--threads`, `threads=`): at least 1 and at most
/// [`max_threads`].
pub fn check_threads(n: usize) -> Result<usize> {
    let max = max_threads();
    if n == 0 {
        return Err(Error::option("threads", "0: expected at least 1"));
    }
    if n > max {
        return Err(Error::option(
            "threads",
            format!(
                "{n}: expected at most {max} (4 per core of this machine's {}); the results are the same for any count",
                max / 4
            ),
        ));
    }
    Ok(n)
}

/// A number as messages write it: plainly, or in exponent form when very
/// large or small (`1e300`, not three hundred digits).
pub fn number(x: f64) -> String {
    let a = x.abs();
    if x.is_finite() && a != 0.0 && !(1e-4..1e7).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Checks a number option: finite and within `min..=max` (`min` excluded
/// when `open_min`); `unit` is said in the message.
pub fn check_range(name: &str, x: f64, min: f64, open_min: bool, max: f64, unit: &str) -> Result<()> {
    let low_ok = if open_min { x > min } else { x >= min };
    if x.is_finite() && low_ok && x <= max {
        return Ok(());
    }
    let low = if open_min { format!("above {min}") } else { format!("at least {min}") };
    Err(Error::option(name, format!("{}: expected a number {low} and at most {max}{unit}", number(x))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn choices_spell_and_parse_their_values() {
        assert_eq!("+z".parse::<Up>().unwrap(), Up::PosZ);
        assert_eq!(Up::NegX.to_string(), "-x");
        let e = "up".parse::<Up>().unwrap_err();
        assert_eq!(e.to_string(), "⟨up⟩: \"up\": expected one of auto, +y, -y, +x, -x, +z, -z");
        assert_eq!("none".parse::<Character>().unwrap(), Character::None);
        assert_eq!("a.glb".parse::<Character>().unwrap(), Character::File("a.glb".into()));
        assert_eq!("auto".parse::<TemplateSource>().unwrap(), TemplateSource::Auto);
        assert!(check_range("spring", f64::NAN, 0.0, true, 1e3, "").is_err());
        assert!(check_range("spring", 0.0, 0.0, true, 1e3, "").is_err());
        assert!(check_range("anchor", 0.0, 0.0, false, 1e3, "").is_ok());
        assert!(check_threads(0).is_err());
        assert_eq!(check_threads(max_threads()).unwrap(), max_threads());
        let e = check_threads(10_000).unwrap_err();
        assert!(e.to_string().starts_with("⟨threads⟩: 10000: expected at most"), "{e}");
    }

    #[test]
    fn frame_ranges_parse_resolve_and_refuse_what_holds_no_frame() {
        let b = |s: &str| FrameBound::parse_for("start", s).unwrap();
        assert_eq!(b("120"), FrameBound::Frame(120));
        assert_eq!(b("2.5s"), FrameBound::Seconds(2.5));
        for bad in ["-1", "1.5", "abc", "-2s", "infs", ""] {
            let e = FrameBound::parse_for("end", bad).unwrap_err().to_string();
            assert!(e.starts_with("⟨end⟩"), "{bad}: {e}");
        }
        let r = |s: Option<&str>, e: Option<&str>| FrameRange {
            start: s.map(|s| FrameBound::parse_for("start", s).unwrap()),
            end: e.map(|e| FrameBound::parse_for("end", e).unwrap()),
        };
        // 100 frames at 10 fps from 0 s
        assert_eq!(r(None, None).resolve(100, 10.0, 0.0, 0).unwrap(), (0, 100));
        assert_eq!(r(Some("10"), Some("20")).resolve(100, 10.0, 0.0, 0).unwrap(), (10, 20));
        assert_eq!(r(Some("2.5s"), Some("5s")).resolve(100, 10.0, 0.0, 0).unwrap(), (25, 50));
        // a time between frames: the first frame after it
        assert_eq!(r(Some("2.51s"), None).resolve(100, 10.0, 0.0, 0).unwrap(), (26, 100));
        // on the take's time axis
        assert_eq!(r(Some("3s"), None).resolve(100, 10.0, 1.0, 0).unwrap(), (20, 100));
        // a slice starting at the file's frame 30: 4 s is its frame 0
        assert_eq!(r(Some("4s"), Some("5s")).resolve(100, 10.0, 1.0, 30).unwrap(), (0, 10));
        let err = |s: Option<&str>, e: Option<&str>| r(s, e).resolve(100, 10.0, 1.0, 0).unwrap_err().to_string();
        assert!(
            err(Some("0.5s"), None).starts_with("⟨start⟩: 0.5s: before the take's first frame"),
            "{}",
            err(Some("0.5s"), None)
        );
        assert!(err(Some("100"), None).starts_with("⟨start⟩: 100: at or after the take's end"));
        assert!(err(None, Some("101")).starts_with("⟨end⟩: 101: past the take's end"));
        assert!(err(Some("20"), Some("20")).contains("the range holds no frame"));
        assert!(err(Some("30"), Some("20")).contains("not before ⟨end⟩ 20"));
        assert!(err(Some("0"), Some("0s")).starts_with("⟨end⟩: 0s: before"));
        assert!(err(None, Some("0")).starts_with("⟨end⟩: 0 is frame 0"));
    }
}

//! Method names (`icp|icp-plane|icp-multistart|fgr|ransac|teaser|ppf|bpnet|dcp|prnet|idam|idam-m`) and the
//! refinement stage.

use std::fmt;
use std::str::FromStr;

/// A registration method, by its command-line name.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Method {
    /// Point-to-point ICP (`icp`).
    #[default]
    Icp,
    /// Point-to-plane ICP (`icp-plane`).
    IcpPlane,
    /// ICP from a fixed set of start rotations covering SO(3), the best by view score
    /// (`icp-multistart`).
    IcpMultistart,
    /// Fast Global Registration on FPFH matches (`fgr`).
    Fgr,
    /// RANSAC on FPFH matches (`ransac`).
    Ransac,
    /// TEASER++ on FPFH mutual matches (`teaser`).
    Teaser,
    /// Point-pair-feature voting (Drost 2010, Vidal 2018) (`ppf`).
    Ppf,
    /// The learned methods: each runs a network of its kind (`bpnet`, `dcp`, `prnet`,
    /// `idam`; `idam-m` is IDAM with the paper's guidelines, its own bundled weights).
    Bpnet,
    Dcp,
    Prnet,
    Idam,
    IdamM,
}

impl Method {
    /// Every method, in the order of [`Method::NAMES`].
    pub const ALL: [Method; 12] = [
        Self::Icp,
        Self::IcpPlane,
        Self::IcpMultistart,
        Self::Fgr,
        Self::Ransac,
        Self::Teaser,
        Self::Ppf,
        Self::Bpnet,
        Self::Dcp,
        Self::Prnet,
        Self::Idam,
        Self::IdamM,
    ];
    /// The accepted names.
    pub const NAMES: [&'static str; 12] = [
        "icp",
        "icp-plane",
        "icp-multistart",
        "fgr",
        "ransac",
        "teaser",
        "ppf",
        "bpnet",
        "dcp",
        "prnet",
        "idam",
        "idam-m",
    ];

    /// The methods that run a network on the prepared pair ([`super::Prepared::net`]) —
    /// BPNet, DCP, PRNet, IDAM and IDAM-M.
    pub fn is_learned(self) -> bool {
        matches!(
            self,
            Method::Bpnet | Method::Dcp | Method::Prnet | Method::Idam | Method::IdamM
        )
    }

    /// Options of the learned methods given with this one (`(given, name)` pairs, the name as
    /// the caller spells it): the first given is refused when this method is classical, which
    /// would ignore it. The CLI's flags and the package's options share the rule.
    pub fn refuse_learned_options(self, options: &[(bool, &str)]) -> Result<(), String> {
        match options.iter().find(|(given, _)| *given) {
            Some((_, name)) if !self.is_learned() => Err(format!(
                "{name} applies to the learned methods (bpnet, dcp, prnet, idam, idam-m), not {self}"
            )),
            _ => Ok(()),
        }
    }

    /// RANSAC's form (the option named `name` by the caller) given with another method,
    /// which would ignore it, is refused.
    pub fn refuse_ransac_form(self, given: bool, name: &str) -> Result<(), String> {
        if given && self != Method::Ransac {
            return Err(format!(
                "{name} (the form of RANSAC) applies to method ransac, not {self}"
            ));
        }
        Ok(())
    }

    /// Whether the method starts from a given pose ([`super::RegisterOptions::init`]): ICP's
    /// two forms; every other method finds its own.
    pub fn takes_start_pose(self) -> bool {
        matches!(self, Method::Icp | Method::IcpPlane)
    }

    /// A start pose (named `name`) given with a method that finds its own, which would
    /// ignore it, is refused; `instead` says how the caller refines a pose.
    pub fn refuse_start_pose(self, given: bool, name: &str, instead: &str) -> Result<(), String> {
        if given && !self.takes_start_pose() {
            return Err(format!(
                "{name} is the start pose of icp and icp-plane; {self} finds its own ({instead})"
            ));
        }
        Ok(())
    }

    /// The largest [`super::RegisterOptions::iterations`] it takes: a bound on the time and
    /// memory one call may ask for (icp-multistart's starts are two ICP rounds each and are
    /// laid out up front; ICP's are iterations over every point; RANSAC's hypotheses, FGR's
    /// and TEASER++'s iterations are cheap).
    pub fn max_iterations(self) -> usize {
        match self {
            Method::IcpMultistart => 10_000,
            Method::Icp | Method::IcpPlane => 100_000,
            _ => 10_000_000,
        }
    }

    /// The command-line name.
    pub fn name(self) -> &'static str {
        name_of(self, &Self::ALL, &Self::NAMES)
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not a method (or refinement, or RANSAC mode).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} {given:?}; expected one of: {}", accepted.join(", "))]
pub struct ParseMethodError {
    /// `"method"`, `"refinement"`, `"RANSAC mode"` or `"hypothesis verification"`.
    pub what: &'static str,
    pub given: String,
    pub accepted: &'static [&'static str],
}

/// The value of `all` named `s` in `names` (same order): case-insensitive, `_` accepted
/// for `-`.
fn parse_named<T: Copy>(
    s: &str,
    what: &'static str,
    all: &[T],
    names: &'static [&'static str],
) -> Result<T, ParseMethodError> {
    let key = s.trim().to_ascii_lowercase().replace('_', "-");
    names
        .iter()
        .position(|&n| n == key)
        .and_then(|i| all.get(i).copied())
        .ok_or_else(|| ParseMethodError {
            what,
            given: s.to_owned(),
            accepted: names,
        })
}

/// The name of `value` in `names` (the order of `all`).
fn name_of<T: PartialEq>(value: T, all: &[T], names: &[&'static str]) -> &'static str {
    let i = all.iter().position(|v| *v == value).unwrap_or(0);
    names.get(i).copied().unwrap_or("")
}

impl FromStr for Method {
    type Err = ParseMethodError;
    /// Case-insensitive; `_` is accepted for `-`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_named(s, "method", &Self::ALL, &Self::NAMES)
    }
}

/// The refinement after a method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Refine {
    /// Point-to-point ICP of the model's camera-facing side (`icp`).
    Icp,
    /// The same from the method's pose and from that pose turned 180° about each of the
    /// model's principal axes, the best by view score (`icp-flips`): near-symmetric objects
    /// invite exactly these flips.
    IcpFlips,
}

impl Refine {
    /// Every refinement, in the order of [`Refine::NAMES`].
    pub const ALL: [Refine; 2] = [Self::Icp, Self::IcpFlips];
    pub const NAMES: [&'static str; 2] = ["icp", "icp-flips"];
}

impl FromStr for Refine {
    type Err = ParseMethodError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_named(s, "refinement", &Self::ALL, &Self::NAMES)
    }
}

impl fmt::Display for Refine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(name_of(*self, &Self::ALL, &Self::NAMES))
    }
}

/// How a learned method picks its coarse pose among its hypotheses (BPNet's RANSAC poses on
/// its score map, [`crate::net::Prediction::alternatives`], of every draw of its input).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Verify {
    /// The first: RANSAC's pose with the most inliers among the network's matches of the
    /// first draw (`first`; the paper's single pass).
    First,
    /// The best by [`crate::registration::view_score`] at one voxel, as it stands (`view`).
    View,
    /// The one whose [`super::refine_icp`] has the best view score at one voxel (`icp`, the
    /// default): each hypothesis is checked where ICP takes it, as PPF checks its candidates.
    /// The coarse pose stays the network's own hypothesis, unrefined.
    #[default]
    Icp,
}

impl Verify {
    /// Every choice, in the order of [`Verify::NAMES`].
    pub const ALL: [Verify; 3] = [Self::First, Self::View, Self::Icp];
    pub const NAMES: [&'static str; 3] = ["first", "view", "icp"];
}

impl FromStr for Verify {
    type Err = ParseMethodError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_named(s, "hypothesis verification", &Self::ALL, &Self::NAMES)
    }
}

impl fmt::Display for Verify {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(name_of(*self, &Self::ALL, &Self::NAMES))
    }
}

/// Which form of RANSAC `ransac` runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum RansacMode {
    /// Local optimisation (`lo`, the default): the
    /// [`crate::classical::ransac::LO_CANDIDATES`] best distinct poses, each refitted on its
    /// inliers up to [`crate::classical::ransac::LO_REFITS`] times, the best by view score
    /// when the viewpoint is known (else by fitness).
    #[default]
    Lo,
    /// Open3D's: the best hypothesis by fitness, refitted once (`open3d`).
    Open3d,
}

impl RansacMode {
    /// Every mode, in the order of [`RansacMode::NAMES`].
    pub const ALL: [RansacMode; 2] = [Self::Lo, Self::Open3d];
    pub const NAMES: [&'static str; 2] = ["lo", "open3d"];
}

impl FromStr for RansacMode {
    type Err = ParseMethodError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_named(s, "RANSAC mode", &Self::ALL, &Self::NAMES)
    }
}

impl fmt::Display for RansacMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(name_of(*self, &Self::ALL, &Self::NAMES))
    }
}

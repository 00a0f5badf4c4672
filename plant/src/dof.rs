//! Degrees of freedom in SNAME order (thesis Table 4.1).

use std::fmt;
use std::str::FromStr;

/// One degree of freedom, in the SNAME order of η, ν and τ (thesis Table 4.1).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Dof {
    /// x / u / X
    Surge,
    /// y / v / Y
    Sway,
    /// z / w / Z
    Heave,
    /// φ / p / K
    Roll,
    /// θ / q / M
    Pitch,
    /// ψ / r / N
    Yaw,
}

impl Dof {
    /// All six, in vector order.
    pub const ALL: [Dof; 6] = [
        Dof::Surge,
        Dof::Sway,
        Dof::Heave,
        Dof::Roll,
        Dof::Pitch,
        Dof::Yaw,
    ];

    /// Index into η, ν and τ.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Lower-case name used on the command line and in JSON (`surge`, ..., `yaw`).
    pub const fn name(self) -> &'static str {
        match self {
            Dof::Surge => "surge",
            Dof::Sway => "sway",
            Dof::Heave => "heave",
            Dof::Roll => "roll",
            Dof::Pitch => "pitch",
            Dof::Yaw => "yaw",
        }
    }

    /// True for roll, pitch and yaw (angles in radians, moments in N·m).
    pub const fn is_rotation(self) -> bool {
        matches!(self, Dof::Roll | Dof::Pitch | Dof::Yaw)
    }
}

impl fmt::Display for Dof {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Error of [`Dof::from_str`]: the text that is not a DoF name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown degree of freedom {0:?} (expected surge, sway, heave, roll, pitch or yaw)")]
pub struct UnknownDof(pub String);

impl FromStr for Dof {
    type Err = UnknownDof;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Dof::ALL
            .into_iter()
            .find(|d| d.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| UnknownDof(s.to_owned()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_in_vector_order() {
        for (i, d) in Dof::ALL.into_iter().enumerate() {
            assert_eq!(d.index(), i);
            assert_eq!(d.name().parse::<Dof>(), Ok(d));
        }
        assert_eq!("YAW".parse::<Dof>(), Ok(Dof::Yaw));
        assert!("twist".parse::<Dof>().is_err());
    }
}

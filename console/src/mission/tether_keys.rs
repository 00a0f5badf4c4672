//! The mission table `[tether]`: an umbilical on the simulated vehicle (issue #33).
//!
//! ```toml
//! [tether]
//! cable = "fathom:50"          # or a cable TOML file, beside the mission or by path
//! anchor_ned_m = [0, 0, 0]     # default: the surface above eta0
//! anchor_velocity_ned_m_s = [0.2, 0, 0]   # a boat under way; default fixed
//! attachment_m = [-0.2, 0, 0]  # default: the vehicle file's tether_attachment_m
//! ```

use std::path::Path;

use nalgebra::Vector3;
use serde::Deserialize;
use tether_plant::Params;
use tether_plant::cable::{CableParams, TetherError, TetherSpec};

/// `[tether]` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTether {
    cable: String,
    anchor_ned_m: Option<[f64; 3]>,
    anchor_velocity_ned_m_s: Option<[f64; 3]>,
    attachment_m: Option<[f64; 3]>,
}

/// A mission's umbilical: the spec, and whether it named its own attachment point (else the
/// vehicle file's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionTether {
    /// The cable, anchor and (when given) attachment.
    pub spec: TetherSpec,
    /// `attachment_m` was given.
    pub attachment_given: bool,
}

impl MissionTether {
    /// The spec on `plant` (its attachment point unless the mission names one).
    pub fn spec_on(&self, plant: &Params) -> TetherSpec {
        let mut spec = self.spec;
        if !self.attachment_given {
            spec.attachment_body_m = plant.tether_attachment_m();
        }
        spec
    }
}

/// Checks `[tether]`; an error is (dotted key, reason).
pub(super) fn tether_of(raw: RawTether, mission: &Path) -> Result<MissionTether, (String, String)> {
    let key = |k: &str| format!("tether.{k}");
    // A relative cable file is looked for beside the mission first (as `vehicle` is).
    let word = match mission.parent().map(|d| d.join(&raw.cable)) {
        Some(b) if !raw.cable.starts_with("fathom:") && raw.cable != "none" && b.exists() => {
            b.display().to_string()
        }
        _ => raw.cable.clone(),
    };
    let params = match CableParams::from_word(&word) {
        Ok(Some(p)) => p,
        Ok(None) => {
            return Err((
                key("cable"),
                "none: leave [tether] out for no cable".to_owned(),
            ));
        }
        Err(e) => return Err((key("cable"), format!("{}: {e}", raw.cable))),
    };
    let spec = TetherSpec {
        params,
        attachment_body_m: Vector3::from(
            raw.attachment_m
                .unwrap_or(tether_plant::vehicle::DEFAULT_TETHER_ATTACHMENT_M),
        ),
        anchor_ned_m: raw.anchor_ned_m.map(Vector3::from),
        anchor_velocity_ned_m_s: raw
            .anchor_velocity_ned_m_s
            .map_or_else(Vector3::zeros, Vector3::from),
    };
    spec.validate().map_err(|e| {
        let k = match &e {
            TetherError::Attachment(_) => "attachment_m",
            TetherError::AnchorVelocity(_) => "anchor_velocity_ned_m_s",
            TetherError::Anchor(_) => "anchor_ned_m",
            _ => "cable",
        };
        (key(k), e.to_string())
    })?;
    Ok(MissionTether {
        spec,
        attachment_given: raw.attachment_m.is_some(),
    })
}

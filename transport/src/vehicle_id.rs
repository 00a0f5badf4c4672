//! Vehicle ids: the one key chunk of `tether/<id>/…` that names a vehicle on Zenoh (and a
//! console, in its liveliness token). Checked where an id enters: a link string, the vehicle
//! server's configuration, a command's sender.

/// Characters a Zenoh key chunk (a vehicle id) may not contain.
pub const FORBIDDEN_ID_CHARS: [char; 6] = ['/', '*', '$', '?', '#', '@'];

/// Why a string is not a vehicle id.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum VehicleIdError {
    /// The empty string.
    #[error("the vehicle id is empty")]
    Empty,
    /// A character a Zenoh key chunk may not hold.
    #[error(
        "vehicle id {id:?} contains {found:?}; a vehicle id is one key chunk without / * $ ? # @ or spaces"
    )]
    Forbidden {
        /// The id given.
        id: String,
        /// The first forbidden character.
        found: char,
    },
}

/// Checks a vehicle id: non-empty, one key chunk, no wildcard or reserved characters.
pub fn validate_vehicle_id(id: &str) -> Result<(), VehicleIdError> {
    if id.is_empty() {
        return Err(VehicleIdError::Empty);
    }
    if let Some(c) = id
        .chars()
        .find(|c| FORBIDDEN_ID_CHARS.contains(c) || c.is_whitespace() || c.is_control())
    {
        return Err(VehicleIdError::Forbidden {
            id: id.to_owned(),
            found: c,
        });
    }
    Ok(())
}

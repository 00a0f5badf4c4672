//! What an event *is*, as data: a mode change with its cause, a failsafe with its kind, a hold
//! taking its target, an instrument or the link lost and back. The console makes the event's
//! words from it at the edge; the recording stores its fields beside the words
//! ([`EventFields`], the `tether.Event` components of `events`), and review and the mission
//! checks read the fields, never the words.

use std::fmt;
use std::str::FromStr;

use serde::Serialize;
use tether_autopilot::modes::Mode;
use tether_plant::sensors::SensorKind;

/// A failsafe: something the console acted on by itself to keep the vehicle safe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FailsafeKind {
    /// The last gamepad went away.
    GamepadLost,
    /// No telemetry for longer than the link timeout.
    LinkLost,
    /// The vehicle disarmed itself (its own command timeout).
    VehicleTimeout,
    /// The navigation estimate lost the position (no USBL fix and no DVL).
    PositionLost,
    /// The navigation filter had no data and restarts.
    NavigationRestart,
    /// The depth sensor stopped while a mode used it.
    DepthSensor,
    /// The IMU stopped while a mode used it.
    Imu,
    /// The console's terminal went away (a hang-up) and it holds the position.
    TerminalLost,
    /// The battery under its low voltage for the low timer (ArduSub's BATT_LOW_VOLT and
    /// BATT_LOW_TIMER), on the vehicle's side or the console's.
    BatteryLow,
}

impl FailsafeKind {
    /// All kinds (names round-trip through [`FromStr`]).
    pub const ALL: [FailsafeKind; 9] = [
        FailsafeKind::GamepadLost,
        FailsafeKind::LinkLost,
        FailsafeKind::VehicleTimeout,
        FailsafeKind::PositionLost,
        FailsafeKind::NavigationRestart,
        FailsafeKind::DepthSensor,
        FailsafeKind::Imu,
        FailsafeKind::TerminalLost,
        FailsafeKind::BatteryLow,
    ];

    /// Its name in recordings and JSON.
    pub const fn name(self) -> &'static str {
        match self {
            FailsafeKind::GamepadLost => "gamepad-lost",
            FailsafeKind::LinkLost => "link-lost",
            FailsafeKind::VehicleTimeout => "vehicle-timeout",
            FailsafeKind::PositionLost => "position-lost",
            FailsafeKind::NavigationRestart => "navigation-restart",
            FailsafeKind::DepthSensor => "depth-sensor",
            FailsafeKind::Imu => "imu",
            FailsafeKind::TerminalLost => "terminal-lost",
            FailsafeKind::BatteryLow => "battery-low",
        }
    }
}

/// Why the mode changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Cause {
    /// The pilot or a mission selected it (a button, a key, a script, a mission step).
    Command,
    /// A goal was set (a pose, waypoints, a move).
    Goal,
    /// The vehicle changed it on its own side (its buttons, another ground station).
    Vehicle,
    /// The navigation's position came back and the mode left by a failsafe resumed.
    PositionBack,
    /// A failsafe (reported by its own event, so counted once).
    Failsafe(FailsafeKind),
}

impl Cause {
    /// Its name in recordings and JSON (`failsafe` for every failsafe: the kind is beside it).
    pub const fn name(self) -> &'static str {
        match self {
            Cause::Command => "command",
            Cause::Goal => "goal",
            Cause::Vehicle => "vehicle",
            Cause::PositionBack => "position-back",
            Cause::Failsafe(_) => "failsafe",
        }
    }
}

/// What a pilot's hold took as its target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HoldTarget {
    /// The heading, after the yaw stick was released.
    Heading,
    /// The depth, after the throttle stick was released.
    Depth,
    /// The horizontal position, after the translation sticks were released.
    Position,
    /// The depth, stopped at the surface (a hold cannot be above z = 0).
    Surface,
}

impl HoldTarget {
    /// All targets.
    pub const ALL: [HoldTarget; 4] = [
        HoldTarget::Heading,
        HoldTarget::Depth,
        HoldTarget::Position,
        HoldTarget::Surface,
    ];

    /// Its name in recordings and JSON.
    pub const fn name(self) -> &'static str {
        match self {
            HoldTarget::Heading => "heading",
            HoldTarget::Depth => "depth",
            HoldTarget::Position => "position",
            HoldTarget::Surface => "surface",
        }
    }
}

/// A mode change: from, to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModeChange {
    /// The mode before.
    pub from: Mode,
    /// The mode after (equal to `from` when a goal replaced the goal in force).
    pub to: Mode,
}

/// What happened.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EventKind {
    /// The console's mode changed (or a new goal replaced the one in force).
    Mode {
        /// From, to.
        change: ModeChange,
        /// Why.
        cause: Cause,
    },
    /// A failsafe acted; the mode change it made in the same event, if any.
    Failsafe {
        /// Which.
        failsafe: FailsafeKind,
        /// The change it made.
        change: Option<ModeChange>,
    },
    /// A pilot's hold took its target.
    HoldCaptured(HoldTarget),
    /// An instrument stopped delivering (or its error, when no mode used it).
    SensorLost(SensorKind),
    /// An instrument delivers again.
    SensorBack(SensorKind),
    /// The console's queue keeps dropping an instrument's samples (it is not draining them).
    SamplesDropped(SensorKind),
    /// The navigation estimate lost the position with no mode needing it.
    PositionLost,
    /// The navigation estimate has the position again.
    PositionBack,
    /// Telemetry came back after the link was lost.
    LinkBack,
    /// A camera stopped sending pictures.
    VideoStalled,
    /// A camera sends pictures again.
    VideoBack,
    /// A request refused (a mode, a goal, a move, input hold).
    Refused,
    /// Anything else: the words say it all (a setting changed, a session note).
    Note,
}

impl EventKind {
    /// A mode change for `cause`.
    pub const fn mode(from: Mode, to: Mode, cause: Cause) -> EventKind {
        EventKind::Mode {
            change: ModeChange { from, to },
            cause,
        }
    }

    /// Its name in recordings and JSON.
    pub const fn name(&self) -> &'static str {
        match self {
            EventKind::Mode { .. } => "mode",
            EventKind::Failsafe { .. } => "failsafe",
            EventKind::HoldCaptured(_) => "hold-captured",
            EventKind::SensorLost(_) => "sensor-lost",
            EventKind::SensorBack(_) => "sensor-back",
            EventKind::SamplesDropped(_) => "samples-dropped",
            EventKind::PositionLost => "position-lost",
            EventKind::PositionBack => "position-back",
            EventKind::LinkBack => "link-back",
            EventKind::VideoStalled => "video-stalled",
            EventKind::VideoBack => "video-back",
            EventKind::Refused => "refused",
            EventKind::Note => "note",
        }
    }

    /// The mode change it made, if any.
    pub const fn mode_change(&self) -> Option<ModeChange> {
        match self {
            EventKind::Mode { change, .. } => Some(*change),
            EventKind::Failsafe { change, .. } => *change,
            _ => None,
        }
    }

    /// The failsafe it reports, if it reports one (each failsafe is reported by one event).
    pub const fn failsafe(&self) -> Option<FailsafeKind> {
        match self {
            EventKind::Failsafe { failsafe, .. } => Some(*failsafe),
            _ => None,
        }
    }

    /// Its fields, flat, as the recording stores them.
    pub fn fields(&self) -> EventFields {
        let mut f = EventFields {
            kind: self.name().to_owned(),
            ..EventFields::default()
        };
        if let Some(c) = self.mode_change() {
            f.mode_from = Some(c.from.name());
            f.mode_to = Some(c.to.name());
        }
        match self {
            EventKind::Mode { cause, .. } => {
                f.cause = Some(cause.name().to_owned());
                if let Cause::Failsafe(k) = cause {
                    f.failsafe = Some(k.name().to_owned());
                }
            }
            EventKind::Failsafe { failsafe, .. } => {
                f.cause = Some(Cause::Failsafe(*failsafe).name().to_owned());
                f.failsafe = Some(failsafe.name().to_owned());
            }
            EventKind::HoldCaptured(h) => f.hold = Some(h.name().to_owned()),
            EventKind::SensorLost(s) | EventKind::SensorBack(s) | EventKind::SamplesDropped(s) => {
                f.sensor = Some(s.name().to_owned());
            }
            _ => {}
        }
        f
    }

    /// The kind the fields of a recording describe, or why they describe none (an unknown
    /// name: a recording from a newer tether).
    pub fn from_fields(f: &EventFields) -> Result<EventKind, UnknownField> {
        let change = match (&f.mode_from, &f.mode_to) {
            (Some(a), Some(b)) => Some(ModeChange {
                from: parse_mode("mode_from", a)?,
                to: parse_mode("mode_to", b)?,
            }),
            _ => None,
        };
        let failsafe = f
            .failsafe
            .as_deref()
            .map(|s| parse_name("failsafe", s, &FailsafeKind::ALL, |k| k.name()))
            .transpose()?;
        let sensor = f
            .sensor
            .as_deref()
            .map(|s| SensorKind::parse(s).ok_or_else(|| UnknownField::new("sensor", s)))
            .transpose()?;
        let need = |field: &'static str| UnknownField::new(field, "(missing)");
        Ok(match f.kind.as_str() {
            "mode" => {
                let cause = match f.cause.as_deref() {
                    Some("command") => Cause::Command,
                    Some("goal") => Cause::Goal,
                    Some("vehicle") => Cause::Vehicle,
                    Some("position-back") => Cause::PositionBack,
                    Some("failsafe") => Cause::Failsafe(failsafe.ok_or_else(|| need("failsafe"))?),
                    Some(other) => return Err(UnknownField::new("cause", other)),
                    None => return Err(need("cause")),
                };
                EventKind::Mode {
                    change: change.ok_or_else(|| need("mode_to"))?,
                    cause,
                }
            }
            "failsafe" => EventKind::Failsafe {
                failsafe: failsafe.ok_or_else(|| need("failsafe"))?,
                change,
            },
            "hold-captured" => {
                let h = f.hold.as_deref().ok_or_else(|| need("hold"))?;
                EventKind::HoldCaptured(parse_name("hold", h, &HoldTarget::ALL, |k| k.name())?)
            }
            "sensor-lost" => EventKind::SensorLost(sensor.ok_or_else(|| need("sensor"))?),
            "sensor-back" => EventKind::SensorBack(sensor.ok_or_else(|| need("sensor"))?),
            "samples-dropped" => EventKind::SamplesDropped(sensor.ok_or_else(|| need("sensor"))?),
            "position-lost" => EventKind::PositionLost,
            "position-back" => EventKind::PositionBack,
            "link-back" => EventKind::LinkBack,
            "video-stalled" => EventKind::VideoStalled,
            "video-back" => EventKind::VideoBack,
            "refused" => EventKind::Refused,
            "note" => EventKind::Note,
            other => return Err(UnknownField::new("kind", other)),
        })
    }
}

impl fmt::Display for EventKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

fn parse_mode(field: &'static str, s: &str) -> Result<Mode, UnknownField> {
    Mode::from_name(s).ok_or_else(|| UnknownField::new(field, s))
}

fn parse_name<T: Copy>(
    field: &'static str,
    s: &str,
    all: &[T],
    name: impl Fn(T) -> &'static str,
) -> Result<T, UnknownField> {
    all.iter()
        .copied()
        .find(|k| name(*k).eq_ignore_ascii_case(s))
        .ok_or_else(|| UnknownField::new(field, s))
}

/// A field of a recorded event whose value this tether does not know.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("event field {field} = {value:?} is not one this tether knows")]
pub struct UnknownField {
    /// The field.
    pub field: &'static str,
    /// Its value.
    pub value: String,
}

impl UnknownField {
    fn new(field: &'static str, value: &str) -> UnknownField {
        UnknownField {
            field,
            value: value.to_owned(),
        }
    }
}

impl FromStr for FailsafeKind {
    type Err = UnknownField;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_name("failsafe", s, &FailsafeKind::ALL, |k| k.name())
    }
}

/// An event's fields, flat: what the recording stores as the `tether.Event` components (one
/// text each, absent when it does not apply) and `tether review --json` prints.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct EventFields {
    /// [`EventKind::name`].
    pub kind: String,
    /// The mode before a change.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode_from: Option<String>,
    /// The mode after a change.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode_to: Option<String>,
    /// Why the mode changed ([`Cause::name`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cause: Option<String>,
    /// The failsafe ([`FailsafeKind::name`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failsafe: Option<String>,
    /// The instrument (`depth`, `imu`, `compass`, `dvl`, `usbl`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensor: Option<String>,
    /// The hold's target ([`HoldTarget::name`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hold: Option<String>,
}

impl EventFields {
    /// The archetype name of the components in the recording.
    pub const ARCHETYPE: &'static str = "tether.Event";
    /// The component field names, in the order [`EventFields::values`] gives them.
    pub const NAMES: [&'static str; 7] = [
        "kind",
        "mode_from",
        "mode_to",
        "cause",
        "failsafe",
        "sensor",
        "hold",
    ];

    /// The values in [`EventFields::NAMES`] order.
    pub fn values(&self) -> [Option<&str>; 7] {
        [
            Some(self.kind.as_str()),
            self.mode_from.as_deref(),
            self.mode_to.as_deref(),
            self.cause.as_deref(),
            self.failsafe.as_deref(),
            self.sensor.as_deref(),
            self.hold.as_deref(),
        ]
    }

    /// Sets the field named `name` (one of [`EventFields::NAMES`]); false for another name.
    pub fn set(&mut self, name: &str, value: String) -> bool {
        let slot = match name {
            "kind" => {
                self.kind = value;
                return true;
            }
            "mode_from" => &mut self.mode_from,
            "mode_to" => &mut self.mode_to,
            "cause" => &mut self.cause,
            "failsafe" => &mut self.failsafe,
            "sensor" => &mut self.sensor,
            "hold" => &mut self.hold,
            _ => return false,
        };
        *slot = Some(value);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tether_autopilot::reference::HoldMask;

    fn every_kind() -> Vec<EventKind> {
        let mut v = vec![
            EventKind::PositionLost,
            EventKind::PositionBack,
            EventKind::LinkBack,
            EventKind::VideoStalled,
            EventKind::VideoBack,
            EventKind::Refused,
            EventKind::Note,
        ];
        for c in [
            Cause::Command,
            Cause::Goal,
            Cause::Vehicle,
            Cause::PositionBack,
            Cause::Failsafe(FailsafeKind::LinkLost),
        ] {
            v.push(EventKind::mode(
                Mode::Manual,
                Mode::Hold(HoldMask::DEPTH),
                c,
            ));
        }
        for k in FailsafeKind::ALL {
            v.push(EventKind::Failsafe {
                failsafe: k,
                change: None,
            });
            v.push(EventKind::Failsafe {
                failsafe: k,
                change: Some(ModeChange {
                    from: Mode::Goal,
                    to: Mode::DepthHold,
                }),
            });
        }
        v.extend(HoldTarget::ALL.map(EventKind::HoldCaptured));
        v.extend(SensorKind::ALL.map(EventKind::SensorLost));
        v.extend(SensorKind::ALL.map(EventKind::SensorBack));
        v.extend(SensorKind::ALL.map(EventKind::SamplesDropped));
        v
    }

    #[test]
    fn every_kind_round_trips_through_its_recorded_fields() {
        for k in every_kind() {
            let f = k.fields();
            assert_eq!(EventKind::from_fields(&f), Ok(k.clone()), "{f:?}");
            // And through the name/value pairs the recording stores.
            let mut back = EventFields::default();
            for (name, v) in EventFields::NAMES.iter().zip(f.values()) {
                if let Some(v) = v {
                    assert!(back.set(name, v.to_owned()));
                }
            }
            assert_eq!(back, f);
        }
    }

    #[test]
    fn a_failsafe_is_counted_by_its_report_not_by_the_mode_change_it_causes() {
        let report = EventKind::Failsafe {
            failsafe: FailsafeKind::LinkLost,
            change: None,
        };
        let follow = EventKind::mode(
            Mode::Manual,
            Mode::Disarmed,
            Cause::Failsafe(FailsafeKind::LinkLost),
        );
        assert_eq!(report.failsafe(), Some(FailsafeKind::LinkLost));
        assert_eq!(follow.failsafe(), None);
        assert_eq!(follow.fields().failsafe.as_deref(), Some("link-lost"));
        assert_eq!(
            follow.mode_change(),
            Some(ModeChange {
                from: Mode::Manual,
                to: Mode::Disarmed
            })
        );
    }

    #[test]
    fn unknown_recorded_values_are_named() {
        let mut f = EventKind::Note.fields();
        f.kind = "teleport".into();
        assert_eq!(
            EventKind::from_fields(&f).unwrap_err().to_string(),
            "event field kind = \"teleport\" is not one this tether knows"
        );
        let mut f = EventKind::mode(Mode::Manual, Mode::Goal, Cause::Goal).fields();
        f.mode_to = Some("warp".into());
        assert_eq!(EventKind::from_fields(&f).unwrap_err().field, "mode_to");
        assert!(!f.set("colour", "red".into()));
    }
}

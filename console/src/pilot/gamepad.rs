//! The gamepad reader: gilrs events → tether's [`InputEvent`]s on a channel, on the named thread
//! `tether-gamepad`. Only this module knows gilrs. Zero gamepads (a headless machine) is fine;
//! pads may come and go while it runs.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::Sender;
use gilrs::{Axis, Button, EventType, Gilrs};

use super::input::{InputEvent, PadAxis, PadButton};

/// An input event with the instant it was read (for the latency figures).
#[derive(Debug, Clone)]
pub struct Stamped {
    /// When the event entered the console.
    pub at: Instant,
    /// The event.
    pub event: InputEvent,
}

fn axis(a: Axis) -> Option<PadAxis> {
    Some(match a {
        Axis::LeftStickX => PadAxis::LeftStickX,
        Axis::LeftStickY => PadAxis::LeftStickY,
        Axis::LeftZ => PadAxis::LeftZ,
        Axis::RightStickX => PadAxis::RightStickX,
        Axis::RightStickY => PadAxis::RightStickY,
        Axis::RightZ => PadAxis::RightZ,
        Axis::DPadX => PadAxis::DPadX,
        Axis::DPadY => PadAxis::DPadY,
        _ => return None,
    })
}

fn button(b: Button) -> Option<PadButton> {
    Some(match b {
        Button::South => PadButton::South,
        Button::East => PadButton::East,
        Button::North => PadButton::North,
        Button::West => PadButton::West,
        Button::C => PadButton::C,
        Button::Z => PadButton::Z,
        Button::LeftTrigger => PadButton::LeftTrigger,
        Button::LeftTrigger2 => PadButton::LeftTrigger2,
        Button::RightTrigger => PadButton::RightTrigger,
        Button::RightTrigger2 => PadButton::RightTrigger2,
        Button::Select => PadButton::Select,
        Button::Start => PadButton::Start,
        Button::Mode => PadButton::Mode,
        Button::LeftThumb => PadButton::LeftThumb,
        Button::RightThumb => PadButton::RightThumb,
        Button::DPadUp => PadButton::DPadUp,
        Button::DPadDown => PadButton::DPadDown,
        Button::DPadLeft => PadButton::DPadLeft,
        Button::DPadRight => PadButton::DPadRight,
        _ => return None,
    })
}

/// Starts `tether-gamepad`. Returns the thread and a line saying what it found (for the UI and
/// the recording): gilrs may be unavailable (no udev), which is not an error for the console.
pub fn spawn(
    tx: Sender<Stamped>,
    stop: Arc<AtomicBool>,
    priority: tether_transport::realtime::RtPriority,
) -> std::io::Result<(JoinHandle<()>, crossbeam_channel::Receiver<String>)> {
    let (status_tx, status) = crossbeam_channel::bounded(4);
    let h = std::thread::Builder::new()
        .name("tether-gamepad".into())
        .spawn(move || {
            let mut gilrs = match Gilrs::new() {
                Ok(g) => g,
                Err(e) => {
                    // The status line is for the UI; without one there is nobody to tell.
                    status_tx
                        .try_send(format!("no gamepad support ({e}); keyboard only"))
                        .ok();
                    return;
                }
            };
            // Above everything but the tick, once gilrs is set up: this thread only stamps the
            // pad's events and forwards them (refused: warned once, stays normal).
            tether_transport::realtime::promote_or_warn(priority, "tether-gamepad");
            let mut n = 0;
            for (id, pad) in gilrs.gamepads() {
                n += 1;
                let ev = InputEvent::Connected {
                    pad: usize::from(id),
                    name: pad.name().to_owned(),
                };
                if tx
                    .send(Stamped {
                        at: Instant::now(),
                        event: ev,
                    })
                    .is_err()
                {
                    return;
                }
            }
            // As above: a status line for the UI, if there is one.
            status_tx
                .try_send(if n == 0 {
                    "no gamepad connected (plug one in any time); keyboard flying".into()
                } else {
                    format!("{n} gamepad(s) connected")
                })
                .ok();
            while !stop.load(Ordering::Relaxed) {
                let Some(ev) = gilrs.next_event_blocking(Some(Duration::from_millis(50))) else {
                    continue;
                };
                let pad = usize::from(ev.id);
                let event = match ev.event {
                    EventType::AxisChanged(a, value, _) => match axis(a) {
                        Some(axis) => InputEvent::Axis { pad, axis, value },
                        None => continue,
                    },
                    EventType::ButtonPressed(b, _) | EventType::ButtonReleased(b, _) => {
                        match button(b) {
                            Some(button) => InputEvent::Button {
                                pad,
                                button,
                                pressed: matches!(ev.event, EventType::ButtonPressed(..)),
                            },
                            None => continue,
                        }
                    }
                    EventType::Connected => InputEvent::Connected {
                        pad,
                        name: gilrs.gamepad(ev.id).name().to_owned(),
                    },
                    EventType::Disconnected => InputEvent::Disconnected { pad },
                    _ => continue,
                };
                if tx
                    .send(Stamped {
                        at: Instant::now(),
                        event,
                    })
                    .is_err()
                {
                    return;
                }
            }
        })?;
    Ok((h, status))
}

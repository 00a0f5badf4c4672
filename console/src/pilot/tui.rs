//! The terminal UI (ratatui + crossterm) on the main thread: draws the newest snapshot at
//! 20 Hz and turns keys into [`Action`]s on the input channel. It never touches the link or the
//! core, so a slow terminal cannot slow the control tick. The terminal is restored on every
//! exit path (quit, error, panic).

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender};
use ratatui::Frame;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Clear, Paragraph, Wrap};
use tether_plant::Dof;

use super::core::Snapshot;

mod lines;
use super::gamepad::Stamped;
use super::input::{Action, InputEvent};
use lines::{battery_line, holds_line, nav_lines, tether_line};

/// Static facts the UI shows.
#[derive(Debug, Clone)]
pub struct UiInfo {
    /// Where the session is recorded ("none" without a sink).
    pub recording: String,
    /// Vehicle name.
    pub vehicle: String,
    /// The cameras' figures (`--video`).
    pub cameras: Option<Arc<super::video::VideoStatus>>,
}

/// Keyboard step per key press (normalised, latched).
pub const KEY_STEP: f64 = 0.25;

/// The key bindings, as shown in the help overlay and docs/piloting.md.
pub const HELP: &[(&str, &str)] = &[
    ("Enter", "arm (enters manual)"),
    ("Esc / Space", "disarm (Esc closes a prompt first)"),
    ("1 2 3 4", "manual · station keep · depth hold · stabilise"),
    (
        "w / s",
        "surge forward / back (+/− 25 % per press, latched)",
    ),
    ("d / a", "sway right / left"),
    ("r / f", "heave up / down"),
    ("e / q", "yaw right / left"),
    ("i / k", "pitch nose down / up"),
    ("l / j", "roll right / left"),
    ("x", "all keyboard axes neutral"),
    ("+ / -", "pilot gain up / down"),
    ("c", "next controller (bumpless)"),
    ("g", "goal: x y z [yaw°] (NED, m)"),
    ("m", "move: forward right down [yaw°] (m, heading frame)"),
    ("?", "this help"),
    ("Ctrl-C / Ctrl-Q", "quit (disarms, closes the recording)"),
];

/// What a key does.
#[derive(Debug, Clone, PartialEq)]
pub enum KeyOutcome {
    /// Send this action.
    Action(Action),
    /// Open the goal prompt (absolute) or the move prompt (relative).
    Prompt(PromptKind),
    /// Toggle the help overlay.
    Help,
    /// Quit.
    Quit,
    /// Nothing.
    None,
}

/// Which prompt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PromptKind {
    /// Absolute goal.
    Goal,
    /// Relative move.
    Move,
}

/// The key map (no prompt open).
pub fn key_outcome(code: KeyCode, mods: KeyModifiers) -> KeyOutcome {
    let nudge = |dof: Dof, sign: f64| {
        KeyOutcome::Action(Action::Nudge {
            dof,
            step: sign * KEY_STEP,
        })
    };
    if mods.contains(KeyModifiers::CONTROL) {
        return match code {
            KeyCode::Char('c') | KeyCode::Char('q') => KeyOutcome::Quit,
            _ => KeyOutcome::None,
        };
    }
    match code {
        KeyCode::Enter => KeyOutcome::Action(Action::Arm),
        KeyCode::Esc | KeyCode::Char(' ') => KeyOutcome::Action(Action::Disarm),
        KeyCode::Char('1') => KeyOutcome::Action(Action::Manual),
        KeyCode::Char('2') => KeyOutcome::Action(Action::StationKeep),
        KeyCode::Char('3') => KeyOutcome::Action(Action::DepthHold),
        KeyCode::Char('4') => KeyOutcome::Action(Action::Stabilise),
        KeyCode::Char('w') => nudge(Dof::Surge, 1.0),
        KeyCode::Char('s') => nudge(Dof::Surge, -1.0),
        KeyCode::Char('d') => nudge(Dof::Sway, 1.0),
        KeyCode::Char('a') => nudge(Dof::Sway, -1.0),
        KeyCode::Char('r') => nudge(Dof::Heave, -1.0),
        KeyCode::Char('f') => nudge(Dof::Heave, 1.0),
        KeyCode::Char('e') => nudge(Dof::Yaw, 1.0),
        KeyCode::Char('q') => nudge(Dof::Yaw, -1.0),
        KeyCode::Char('i') => nudge(Dof::Pitch, -1.0),
        KeyCode::Char('k') => nudge(Dof::Pitch, 1.0),
        KeyCode::Char('l') => nudge(Dof::Roll, 1.0),
        KeyCode::Char('j') => nudge(Dof::Roll, -1.0),
        KeyCode::Char('x') => KeyOutcome::Action(Action::Neutral),
        KeyCode::Char('+') | KeyCode::Char('=') => KeyOutcome::Action(Action::GainUp),
        KeyCode::Char('-') => KeyOutcome::Action(Action::GainDown),
        KeyCode::Char('c') => KeyOutcome::Action(Action::NextController),
        KeyCode::Char('g') => KeyOutcome::Prompt(PromptKind::Goal),
        KeyCode::Char('m') => KeyOutcome::Prompt(PromptKind::Move),
        KeyCode::Char('?') | KeyCode::Char('h') => KeyOutcome::Help,
        _ => KeyOutcome::None,
    }
}

/// A prompt line that is not 3 or 4 finite numbers.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{text:?}: {why}")]
pub struct PromptError {
    /// The line typed.
    pub text: String,
    /// What is wrong with it.
    pub why: String,
}

/// Parses a prompt line: `x y z [yaw_deg]` (goal, NED metres, keeps level attitude) or
/// `forward right down [yaw_deg]` (move).
pub fn parse_prompt(kind: PromptKind, text: &str, heading_rad: f64) -> Result<Action, PromptError> {
    let bad = |why: String| PromptError {
        text: text.to_owned(),
        why,
    };
    let nums: Result<Vec<f64>, _> = text.split_whitespace().map(str::parse::<f64>).collect();
    let nums = nums.map_err(|e| bad(e.to_string()))?;
    if !(3..=4).contains(&nums.len()) || nums.iter().any(|x| !x.is_finite()) {
        return Err(bad("expected 3 or 4 finite numbers".into()));
    }
    let yaw = nums.get(3).map(|d| d.to_radians());
    Ok(match kind {
        PromptKind::Goal => Action::Goal {
            eta: [
                nums[0],
                nums[1],
                nums[2],
                0.0,
                0.0,
                yaw.unwrap_or(heading_rad),
            ],
        },
        PromptKind::Move => Action::Move {
            delta: [nums[0], nums[1], nums[2], 0.0, 0.0, yaw.unwrap_or(0.0)],
        },
    })
}

struct Restore;
impl Drop for Restore {
    fn drop(&mut self) {
        // After a hang-up there is no terminal to restore (the write fails with EIO); there is
        // nobody to tell either, and `ratatui::restore` would print to the dead stderr.
        ratatui::try_restore().ok();
    }
}

/// Why the UI ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum UiEnd {
    /// The pilot quit (Ctrl-C / Ctrl-Q).
    Quit,
    /// `should_stop()` said so (a signal, `--duration`, the tick thread ended).
    Stopped,
    /// The terminal hung up or could not be read or written: what failed, once.
    TerminalLost(String),
}

/// What the key reader thread sends.
enum KeyMsg {
    Event(Event),
    Lost(String),
}

/// Waits up to `timeout_ms` for stdin: `Ok(true)` readable, `Ok(false)` nothing yet, `Err`
/// hung up (or closed, or in error).
#[allow(unsafe_code)]
fn wait_stdin(timeout_ms: i32) -> Result<bool, &'static str> {
    let mut fds = libc::pollfd {
        fd: libc::STDIN_FILENO,
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: poll(2) on one valid pollfd we own.
    let n = unsafe { libc::poll(&mut fds, 1, timeout_ms) };
    if n < 0 {
        // EINTR (a signal): nothing read, try again on the next turn.
        return Ok(false);
    }
    if fds.revents & libc::POLLNVAL != 0 {
        return Err("the terminal was closed");
    }
    if fds.revents & (libc::POLLHUP | libc::POLLERR) != 0 {
        return Err("the terminal hung up");
    }
    Ok(n > 0 && fds.revents & libc::POLLIN != 0)
}

/// `tether-keys`: reads the terminal with crossterm, but only once poll(2) says stdin is
/// readable and has not hung up. crossterm's own reader spins for ever on a hung-up tty
/// (read returns 0 and it retries), so it is never asked to wait; and should a hang-up land
/// between the two checks, only this thread is caught, while the UI, which checks stdin
/// itself every turn, shuts the session down and the process exits.
fn spawn_key_reader(
    tx: Sender<KeyMsg>,
    stop: Arc<std::sync::atomic::AtomicBool>,
) -> std::io::Result<std::thread::JoinHandle<()>> {
    std::thread::Builder::new()
        .name("tether-keys".into())
        .spawn(move || {
            use std::sync::atomic::Ordering;
            while !stop.load(Ordering::Relaxed) {
                let msg = match wait_stdin(50) {
                    Ok(false) => continue,
                    Err(why) => KeyMsg::Lost(why.into()),
                    Ok(true) => match event::poll(Duration::ZERO).and_then(|ready| {
                        if ready {
                            event::read().map(Some)
                        } else {
                            Ok(None)
                        }
                    }) {
                        Ok(Some(ev)) => KeyMsg::Event(ev),
                        Ok(None) => continue,
                        Err(e) => KeyMsg::Lost(format!("reading the terminal: {e}")),
                    },
                };
                let lost = matches!(msg, KeyMsg::Lost(_));
                if tx.send(msg).is_err() || lost {
                    return;
                }
            }
        })
}

/// True when the terminal on stdin has hung up (POLLHUP/POLLERR/POLLNVAL): a pty whose
/// multiplexer or SSH session went away.
fn stdin_hung_up() -> bool {
    wait_stdin(0).is_err()
}

struct Ui {
    info: UiInfo,
    help: bool,
    prompt: Option<(PromptKind, String)>,
    status: Vec<String>,
}

/// Runs the UI until quit, `should_stop()` or the terminal goes away. Terminal errors end it
/// once (never retried): the caller decides what a lost terminal means for the vehicle.
pub fn run(
    snapshot: Arc<Mutex<Option<Snapshot>>>,
    tx: Sender<Stamped>,
    info: UiInfo,
    pad_status: Option<Receiver<String>>,
    should_stop: &dyn Fn() -> bool,
) -> anyhow::Result<UiEnd> {
    let mut terminal = ratatui::try_init()?;
    let restore = Restore;
    let end = ui_loop(&mut terminal, snapshot, tx, info, pad_status, should_stop);
    if matches!(end, Ok(UiEnd::TerminalLost(_))) {
        // No terminal to restore: ratatui's drop would report its failed writes on the dead
        // stderr (a panic there). Nothing is held that the process needs.
        std::mem::forget(terminal);
        std::mem::forget(restore);
    }
    end
}

fn ui_loop(
    terminal: &mut ratatui::DefaultTerminal,
    snapshot: Arc<Mutex<Option<Snapshot>>>,
    tx: Sender<Stamped>,
    info: UiInfo,
    pad_status: Option<Receiver<String>>,
    should_stop: &dyn Fn() -> bool,
) -> anyhow::Result<UiEnd> {
    let mut ui = Ui {
        info,
        help: false,
        prompt: None,
        status: Vec::new(),
    };
    let mut last_draw = Instant::now() - Duration::from_secs(1);
    let mut snap: Option<Snapshot> = None;
    let (key_tx, keys) = crossbeam_channel::bounded::<KeyMsg>(64);
    let keys_stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    struct StopKeys(Arc<std::sync::atomic::AtomicBool>);
    impl Drop for StopKeys {
        fn drop(&mut self) {
            self.0.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    }
    let _stop_keys = StopKeys(keys_stop.clone());
    spawn_key_reader(key_tx, keys_stop)?;
    while !should_stop() {
        if let Some(rx) = &pad_status {
            while let Ok(s) = rx.try_recv() {
                ui.status.push(s);
            }
        }
        if stdin_hung_up() {
            return Ok(UiEnd::TerminalLost("the terminal hung up".into()));
        }
        let ev = match keys.recv_timeout(Duration::from_millis(20)) {
            Ok(KeyMsg::Event(ev)) => Some(ev),
            Ok(KeyMsg::Lost(why)) => return Ok(UiEnd::TerminalLost(why)),
            Err(crossbeam_channel::RecvTimeoutError::Timeout) => None,
            Err(crossbeam_channel::RecvTimeoutError::Disconnected) => {
                return Ok(UiEnd::TerminalLost("the key reader ended".into()));
            }
        };
        if let Some(Event::Key(k)) = ev {
            if k.kind == KeyEventKind::Release {
                continue;
            }
            let send = |a: Action| {
                // Fails only when the tick thread has ended: `should_stop` ends the UI on its
                // next turn and the session reports why.
                tx.send(Stamped {
                    at: Instant::now(),
                    event: InputEvent::Action { action: a },
                })
                .ok();
            };
            if let Some((kind, text)) = &mut ui.prompt {
                match k.code {
                    KeyCode::Esc => ui.prompt = None,
                    KeyCode::Enter => {
                        let heading = snap.as_ref().map_or(0.0, |s| s.eta[5]);
                        match parse_prompt(*kind, text, heading) {
                            Ok(a) => send(a),
                            Err(e) => ui.status.push(format!("not sent: {e}")),
                        }
                        ui.prompt = None;
                    }
                    KeyCode::Backspace => {
                        text.pop();
                    }
                    KeyCode::Char(c) => text.push(c),
                    _ => {}
                }
            } else {
                match key_outcome(k.code, k.modifiers) {
                    KeyOutcome::Action(a) => send(a),
                    KeyOutcome::Prompt(p) => ui.prompt = Some((p, String::new())),
                    KeyOutcome::Help => ui.help = !ui.help,
                    KeyOutcome::Quit => return Ok(UiEnd::Quit),
                    KeyOutcome::None => {}
                }
            }
        }
        if last_draw.elapsed() >= Duration::from_millis(50) {
            if let Ok(g) = snapshot.try_lock()
                && g.is_some()
            {
                snap.clone_from(&g);
            }
            if let Err(e) = terminal.draw(|f| draw(f, &ui, snap.as_ref())) {
                return Ok(UiEnd::TerminalLost(format!("drawing on the terminal: {e}")));
            }
            last_draw = Instant::now();
        }
    }
    Ok(UiEnd::Stopped)
}

fn bar(u: f64, half: usize) -> String {
    let n = ((u.abs().min(1.0) * half as f64).round()) as usize;
    let mut s = String::with_capacity(2 * half + 1);
    for i in 0..half {
        s.push(if u < 0.0 && half - i <= n {
            '█'
        } else {
            '·'
        });
    }
    s.push('|');
    for i in 0..half {
        s.push(if u > 0.0 && i < n { '█' } else { '·' });
    }
    s
}

fn draw(f: &mut Frame, ui: &Ui, snap: Option<&Snapshot>) {
    let area = f.area();
    let [top, mid, events, keys] = Layout::vertical([
        Constraint::Length(3),
        Constraint::Min(12),
        Constraint::Length(10),
        Constraint::Length(1),
    ])
    .areas(area);
    let Some(s) = snap else {
        f.render_widget(
            Paragraph::new("waiting for telemetry…").block(Block::bordered().title(" tether ")),
            area,
        );
        return;
    };
    f.render_widget(
        Paragraph::new(head_line(ui, s))
            .block(Block::bordered().title(format!(" tether · {} ", ui.info.vehicle))),
        top,
    );
    let [left, right] =
        Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(mid);
    f.render_widget(
        Paragraph::new(vehicle_lines(s)).block(Block::bordered().title(" vehicle ")),
        left,
    );
    let mut right_lines = thruster_lines(s);
    right_lines.extend(lines::camera_lines(ui.info.cameras.as_deref()));
    f.render_widget(
        Paragraph::new(right_lines).block(Block::bordered().title(" thrusters ")),
        right,
    );
    let mut ev: Vec<Line> = ui
        .status
        .iter()
        .rev()
        .take(2)
        .map(|x| Line::from(x.clone()))
        .collect();
    ev.extend(s.events.iter().map(|x| Line::from(x.clone())));
    f.render_widget(
        Paragraph::new(ev)
            .wrap(Wrap { trim: true })
            .block(Block::bordered().title(" events ")),
        events,
    );
    f.render_widget(
        Paragraph::new(
            " ? help · Enter arm · Esc disarm · 1 manual 2 station-keep 3 depth-hold 4 stabilise · wasd rf qe ik jl fly · Ctrl-C quit",
        ),
        keys,
    );
    draw_overlays(f, ui, area);
}

/// The top line: mode, arming, controller, link health, recording, time.
fn head_line(ui: &Ui, s: &Snapshot) -> Line<'static> {
    let mode_style = if !s.armed {
        Style::new().fg(Color::Yellow).add_modifier(Modifier::BOLD)
    } else {
        Style::new().fg(Color::Green).add_modifier(Modifier::BOLD)
    };
    let link = if s.link_lost {
        Span::styled(
            format!(" LINK LOST ({})", s.link),
            Style::new()
                .fg(Color::White)
                .bg(Color::Red)
                .add_modifier(Modifier::BOLD),
        )
    } else {
        let age = s
            .telemetry_age_s
            .map_or("-".into(), |a| format!("{:.0} ms", a * 1e3));
        let remote = s.link_health.map_or(String::new(), |h| {
            let wire = if h.has_wire() {
                format!(
                    ", lost {}, rtt {}",
                    h.lost,
                    h.last_rtt_s
                        .map_or("-".into(), |r| format!("{:.1} ms", r * 1e3))
                )
            } else {
                String::new()
            };
            format!("{wire}{}", lines::dropped_words(&h))
        });
        Span::raw(format!(" link {} ok, age {age}{remote}", s.link))
    };
    Line::from(vec![
        Span::styled(format!(" {} ", s.mode.to_uppercase()), mode_style),
        Span::raw(if s.armed { " ARMED " } else { " DISARMED " }),
        Span::raw(format!("│ controller {} │", s.controller)),
        link,
        Span::raw(format!(" │ rec {} │ t {:.1} s", ui.info.recording, s.t_s)),
    ])
}

/// The vehicle panel: pose, body velocity, holds, navigation, the goal error.
fn vehicle_lines(s: &Snapshot) -> Vec<Line<'static>> {
    let e = s.eta;
    let mut lines = vec![
        Line::from(format!(
            "depth   {:8.2} m      heading {:7.1}°",
            e[2],
            e[5].to_degrees()
        )),
        Line::from(format!(
            "roll    {:8.1}°      pitch   {:7.1}°",
            e[3].to_degrees(),
            e[4].to_degrees()
        )),
        Line::from(format!(
            "north   {:8.2} m      east    {:7.2} m",
            e[0], e[1]
        )),
        Line::from(format!(
            "u v w   {:6.2} {:6.2} {:6.2} m/s",
            s.nu[0], s.nu[1], s.nu[2]
        )),
    ];
    lines.push(holds_line(s));
    lines.extend(tether_line(s));
    lines.extend(battery_line(s));
    lines.extend(nav_lines(s));
    lines.push(Line::from(""));
    lines.push(Line::from(Span::styled(
        "error (goal − pose)",
        Style::new().add_modifier(Modifier::BOLD),
    )));
    match s.error {
        Some(err) => {
            for d in Dof::ALL {
                let v = err[d.index()];
                let (v, unit) = if d.is_rotation() {
                    (v.to_degrees(), "°")
                } else {
                    (v, " m")
                };
                lines.push(Line::from(format!("  {:<6} {v:8.3}{unit}", d.name())));
            }
        }
        None => lines.push(Line::from("  (no goal in this mode)")),
    }
    lines
}

/// The thrusters panel: each command as a bar, saturation, the observer, gain and gamepads.
fn thruster_lines(s: &Snapshot) -> Vec<Line<'static>> {
    let mut tl: Vec<Line> = (0..8)
        .map(|k| {
            let u = s.u[k];
            let sat = u.abs() >= 1.0 - 1e-9;
            let style = if sat {
                Style::new().fg(Color::Red)
            } else {
                Style::new()
            };
            Line::from(vec![
                Span::raw(format!("T{} ", k + 1)),
                Span::styled(bar(u, 10), style),
                Span::raw(format!(" {u:+.2}{}", if sat { " SAT" } else { "" })),
            ])
        })
        .collect();
    tl.push(Line::from(format!("saturated {}/8", s.saturated)));
    if let Some(d) = &s.disturbance {
        let c = d.current_ned_m_s;
        let w = d.wrench_body;
        tl.push(Line::from(format!(
            "observer: current ({:+.2}, {:+.2}, {:+.2}) m/s NED  d̂ [{:+.1} {:+.1} {:+.1} N {:+.2} {:+.2} {:+.2} N·m]",
            c.x, c.y, c.z, w[0], w[1], w[2], w[3], w[4], w[5]
        )));
    }
    tl.push(Line::from(format!(
        "pilot gain {:.0} %   pilot {}",
        s.gain * 100.0,
        s.pilot
            .iter()
            .map(|x| format!("{x:+.2}"))
            .collect::<Vec<_>>()
            .join(" ")
    )));
    tl.push(Line::from(if s.pads.is_empty() {
        "gamepad: none (keyboard)".to_string()
    } else {
        format!("gamepad: {}", s.pads.join(", "))
    }));
    tl
}

/// The goal/move prompt and the help, over the rest.
fn draw_overlays(f: &mut Frame, ui: &Ui, area: Rect) {
    if let Some((kind, text)) = &ui.prompt {
        let r = centered(area, 60, 3);
        f.render_widget(Clear, r);
        let title = match kind {
            PromptKind::Goal => " goal: x y z [yaw°] (NED m) — Enter sends, Esc cancels ",
            PromptKind::Move => " move: forward right down [yaw°] — Enter sends, Esc cancels ",
        };
        f.render_widget(
            Paragraph::new(format!("> {text}")).block(Block::bordered().title(title)),
            r,
        );
    }
    if ui.help {
        let r = centered(area, 72, HELP.len() as u16 + 2);
        f.render_widget(Clear, r);
        let lines: Vec<Line> = HELP
            .iter()
            .map(|(k, v)| Line::from(format!(" {k:<16} {v}")))
            .collect();
        f.render_widget(
            Paragraph::new(lines).block(Block::bordered().title(" keys (? closes) ")),
            r,
        );
    }
}

fn centered(area: Rect, w: u16, h: u16) -> Rect {
    let w = w.min(area.width);
    let h = h.min(area.height);
    Rect::new(
        area.x + (area.width - w) / 2,
        area.y + (area.height - h) / 2,
        w,
        h,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_fly_every_dof_and_prompts_parse() {
        let none = KeyModifiers::NONE;
        let mut seen = [false; 6];
        for c in "wsdarfeqikljx".chars() {
            if let KeyOutcome::Action(Action::Nudge { dof, .. }) =
                key_outcome(KeyCode::Char(c), none)
            {
                seen[dof.index()] = true;
            }
        }
        assert_eq!(seen, [true; 6]);
        assert_eq!(
            key_outcome(KeyCode::Char('c'), KeyModifiers::CONTROL),
            KeyOutcome::Quit
        );
        assert_eq!(
            key_outcome(KeyCode::Char('r'), none),
            KeyOutcome::Action(Action::Nudge {
                dof: Dof::Heave,
                step: -KEY_STEP
            }),
            "r = up = −Z"
        );
        assert_eq!(
            parse_prompt(PromptKind::Goal, "1 2 10", 0.5),
            Ok(Action::Goal {
                eta: [1.0, 2.0, 10.0, 0.0, 0.0, 0.5]
            })
        );
        let a = parse_prompt(PromptKind::Move, "2 0 0 90", 0.0).unwrap();
        let Action::Move { delta } = a else { panic!() };
        assert!((delta[5] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!(parse_prompt(PromptKind::Goal, "1 2", 0.0).is_err());
        assert!(parse_prompt(PromptKind::Goal, "1 two 3", 0.0).is_err());
    }

    #[test]
    fn thrust_bars_grow_from_the_middle() {
        assert_eq!(bar(0.0, 4), "····|····");
        assert_eq!(bar(0.5, 4), "····|██··");
        assert_eq!(bar(-1.0, 4), "████|····");
    }
}

//! Input scripts: timed pilot events as JSON lines, the format of `--input` and
//! `--record-input`. One event per line: `{"t_s": 1.5, "kind": "axis", "pad": 0, "axis":
//! "right-stick-y", "value": 0.8}`; blank lines and lines starting with `#` are skipped.

use std::io::{BufRead, BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};

use super::input::InputEvent;
use tether_plant::input_file::cap;

/// Latest event time a script may hold (24 h), s.
pub const MAX_T_S: f64 = 86_400.0;

/// One scripted event at `t_s` seconds after the start of the session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimedEvent {
    /// Seconds since the session started (non-decreasing through a file).
    pub t_s: f64,
    /// The event.
    #[serde(flatten)]
    pub event: InputEvent,
}

/// Reads a script a line at a time through the bounded reader (at most
/// [`cap::SCRIPT`], a line at most [`cap::SCRIPT_LINE`]); errors name the file, the line and
/// the reason.
pub fn load(path: &Path) -> anyhow::Result<Vec<TimedEvent>> {
    use tether_plant::input_file::for_each_line;
    let file = path.display().to_string();
    let mut out = Vec::new();
    for_each_line::<anyhow::Error>(
        path,
        "input script",
        (cap::SCRIPT, cap::SCRIPT_LINE),
        |n, line| push_line(&mut out, &file, n, line),
    )?;
    Ok(out)
}

/// Parses a script from `reader` (named `file` in errors).
pub fn parse(reader: impl BufRead, file: &str) -> anyhow::Result<Vec<TimedEvent>> {
    let mut out: Vec<TimedEvent> = Vec::new();
    for (i, line) in reader.lines().enumerate() {
        let n = i + 1;
        let line = line.with_context(|| format!("{file}:{n}: reading"))?;
        push_line(&mut out, file, n, &line)?;
    }
    Ok(out)
}

/// Line `n` of a script: an event appended to `out`, or nothing (blank, a comment), or why not.
fn push_line(out: &mut Vec<TimedEvent>, file: &str, n: usize, line: &str) -> anyhow::Result<()> {
    let text = line.trim();
    if text.is_empty() || text.starts_with('#') {
        return Ok(());
    }
    let ev = event_of(text).map_err(|why| anyhow::anyhow!("{file}:{n}: {why}"))?;
    if !(ev.t_s.is_finite() && (0.0..=MAX_T_S).contains(&ev.t_s)) {
        bail!(
            "{file}:{n}: t_s = {}: expected a time in 0..{MAX_T_S} s",
            ev.t_s
        );
    }
    if let Some(prev) = out.last()
        && ev.t_s < prev.t_s
    {
        bail!(
            "{file}:{n}: t_s = {} goes back in time (previous event at {} s)",
            ev.t_s,
            prev.t_s
        );
    }
    out.push(ev);
    Ok(())
}

/// One line's event, or why not, naming the key at fault where there is one (serde cannot:
/// the event is flattened, and a number out of range fails before any key is known).
fn event_of(text: &str) -> Result<TimedEvent, String> {
    let v: serde_json::Value =
        serde_json::from_str(text).map_err(|e| match key_before(text, e.column()) {
            Some(key) => format!("not an input event: {key}: {e}"),
            None => format!("not an input event: {e}"),
        })?;
    serde_json::from_value::<TimedEvent>(v.clone()).map_err(|e| {
        // The numeric key whose value, set to 0, makes the event valid is the one at fault.
        let culprit = v.as_object().and_then(|m| {
            m.iter().find(|(k, x)| {
                let mut fixed = m.clone();
                fixed.insert((*k).clone(), serde_json::json!(0));
                x.is_number() && serde_json::from_value::<TimedEvent>(fixed.into()).is_ok()
            })
        });
        match culprit {
            Some((k, x)) => format!("not an input event: {k} = {x}: {e}"),
            None => format!("not an input event: {e}"),
        }
    })
}

/// The JSON key whose value ends before column `col` (1-based) of `text`, if any.
fn key_before(text: &str, col: usize) -> Option<&str> {
    let head = text.get(..col.min(text.len()))?;
    let colon = head.rfind("\":")?;
    let open = head[..colon].rfind('"')?;
    Some(&head[open + 1..colon])
}

/// Appends events to a script file as they happen (`--record-input`).
#[derive(Debug)]
pub struct ScriptWriter {
    path: PathBuf,
    out: BufWriter<std::fs::File>,
    written: u64,
}

impl ScriptWriter {
    /// Creates (truncates) `path`.
    pub fn create(path: &Path) -> anyhow::Result<ScriptWriter> {
        let f = std::fs::File::create(path)
            .with_context(|| format!("creating the input record {}", path.display()))?;
        let mut out = BufWriter::new(f);
        writeln!(
            out,
            "# tether pilot input record (JSON lines; replay with --input)"
        )?;
        Ok(ScriptWriter {
            path: path.to_owned(),
            out,
            written: 0,
        })
    }

    /// Writes one event.
    pub fn write(&mut self, ev: &TimedEvent) -> anyhow::Result<()> {
        let line = serde_json::to_string(ev)?;
        writeln!(self.out, "{line}").with_context(|| format!("writing {}", self.path.display()))?;
        self.written += 1;
        Ok(())
    }

    /// Flushes and closes; returns the number of events written.
    pub fn finish(mut self) -> anyhow::Result<u64> {
        self.out
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))?;
        Ok(self.written)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pilot::input::{Action, PadAxis};

    #[test]
    fn scripts_round_trip_and_errors_name_the_line() {
        let events = vec![
            TimedEvent {
                t_s: 0.0,
                event: InputEvent::Action {
                    action: Action::Arm,
                },
            },
            TimedEvent {
                t_s: 0.5,
                event: InputEvent::Axis {
                    pad: 0,
                    axis: PadAxis::RightStickY,
                    value: 0.8,
                },
            },
        ];
        let text: String = events
            .iter()
            .map(|e| serde_json::to_string(e).unwrap() + "\n")
            .collect();
        let text = format!("# comment\n\n{text}");
        assert_eq!(parse(text.as_bytes(), "s.jsonl").unwrap(), events);
        let bad = format!("{text}{{\"t_s\": 0.1, \"kind\": \"action\", \"action\": \"arm\"}}\n");
        let e = parse(bad.as_bytes(), "s.jsonl").unwrap_err().to_string();
        assert!(e.contains("s.jsonl:5") && e.contains("back in time"), "{e}");
        let late = "{\"t_s\": 1e6, \"kind\": \"action\", \"action\": \"arm\"}\n";
        let e = parse(late.as_bytes(), "s.jsonl").unwrap_err().to_string();
        assert!(
            e.contains("s.jsonl:1: t_s = 1000000: expected a time in 0..86400 s"),
            "{e}"
        );
        let bad = "{\"t_s\": 1, \"kind\": \"warp\"}\n";
        let e = format!("{:#}", parse(bad.as_bytes(), "s.jsonl").unwrap_err());
        assert!(e.contains("s.jsonl:1") && e.contains("warp"), "{e}");
    }

    #[test]
    fn a_bad_number_in_a_script_names_its_key() {
        let negative = "{\"t_s\": 0.5, \"kind\": \"button\", \"pad\": -1, \"button\": \"start\", \"pressed\": true}\n";
        let e = parse(negative.as_bytes(), "s.jsonl")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("s.jsonl:1: not an input event: pad = -1: "),
            "{e}"
        );
        let huge = "{\"t_s\": 1e999, \"kind\": \"action\", \"action\": \"arm\"}\n";
        let e = parse(huge.as_bytes(), "s.jsonl").unwrap_err().to_string();
        assert!(
            e.starts_with("s.jsonl:1: not an input event: t_s: number out of range"),
            "{e}"
        );
        assert_eq!(
            key_before("{\"a\": 1, \"value\": 1e999}", 24),
            Some("value")
        );
        assert_eq!(key_before("[1e999]", 6), None);
    }
}

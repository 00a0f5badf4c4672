//! The vehicle panel's status lines: what the pilot's holds hold, and the navigation filter.

use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};

use super::Snapshot;

/// The navigation lines: the suite and the position σ, then each instrument's age (red:
/// stale).
pub(super) fn nav_lines(s: &Snapshot) -> Vec<Line<'static>> {
    let Some(n) = s.navigation.as_ref() else {
        return Vec::new();
    };
    let mut spans = vec![Span::raw(format!("nav     {}", n.label))];
    if let Some(w) = n.waiting_for {
        spans.push(Span::styled(
            format!(" · starting: waiting for {w}"),
            Style::new().fg(Color::Yellow),
        ));
        return vec![Line::from(spans)];
    }
    let st = &n.status;
    let sigma_style = if st.position_ok {
        Style::new()
    } else {
        Style::new().fg(Color::Red)
    };
    spans.push(Span::styled(
        format!(
            " · σ_h {:.2} m{}",
            st.sigma_horizontal_m,
            if st.position_ok { "" } else { " LOST" }
        ),
        sigma_style,
    ));
    if st.dead_reckoning_on_model {
        spans.push(Span::styled(
            " dead reckoning on the model",
            Style::new().fg(Color::Yellow),
        ));
    }
    let mut ages = vec![Span::raw("sensors")];
    for k in tether_plant::sensors::SensorKind::ALL {
        let i = &st.instruments[k];
        if !i.fitted {
            continue;
        }
        let age = i.age_s.map_or("-".to_owned(), |a| format!("{a:.1}"));
        let style = if i.fresh {
            Style::new()
        } else {
            Style::new().fg(Color::Red)
        };
        ages.push(Span::styled(format!(" {} {age}", k.name()), style));
    }
    ages.push(Span::raw(" s old"));
    vec![Line::from(spans), Line::from(ages)]
}

/// The held targets of stabilise, depth hold and station keeping, and which sticks override
/// them: "hold ψ 123.4° (yaw stick) · z 10.52 m · at (1.20, −0.40) m".
pub(super) fn holds_line(s: &Snapshot) -> Line<'static> {
    if s.vehicle_flies {
        return Line::from("hold    flown by the vehicle (its own targets)");
    }
    let Some(h) = s.holds else {
        return Line::from("hold    —");
    };
    let tag = |on: bool, what: &str| {
        if on {
            format!(" ({what} stick)")
        } else {
            String::new()
        }
    };
    let o = h.overrides;
    let mut parts = vec![format!(
        "ψ {:.1}°{}",
        h.heading_rad.to_degrees().rem_euclid(360.0),
        tag(o.heading, "yaw")
    )];
    if let Some(z) = h.depth_m {
        let surface = if h.at_surface { " AT SURFACE" } else { "" };
        parts.push(format!("z {z:.2} m{}{surface}", tag(o.depth, "heave")));
    }
    if let Some([x, y]) = h.position_ned_m {
        parts.push(format!(
            "at ({x:.2}, {y:.2}) m{}",
            tag(o.position, "translation")
        ));
    }
    if o.lean {
        parts.push("leaning (roll/pitch stick)".into());
    }
    let style = if o.heading || o.depth || o.position || o.lean {
        Style::new().fg(Color::Yellow)
    } else {
        Style::new()
    };
    Line::from(Span::styled(
        format!("hold    {}", parts.join(" · ")),
        style,
    ))
}

/// The umbilical: its tension at the vehicle, where it pulls (horizontal and vertical parts,
/// NED) and how much is paid out; None without one.
/// One line per camera: source, fps, kbit/s, losses, the newest picture's age (kept from the
/// last read when the video thread holds the figures).
pub(super) fn camera_lines(
    status: Option<&crate::pilot::video::VideoStatus>,
) -> Vec<Line<'static>> {
    let Some(status) = status else {
        return Vec::new();
    };
    let Ok(cams) = status.cameras.try_lock() else {
        return Vec::new();
    };
    let mut out = vec![Line::from("")];
    for c in cams.iter() {
        let age = c.age_s.map_or("-".into(), |a| format!("{:.0} ms", a * 1e3));
        let text = format!(
            "cam {} {:4.1} fps {:6.0} kbit/s lost {} age {age}",
            c.source,
            c.fps,
            c.kbit_s,
            c.counts.lost_packets + c.counts.broken_frames + c.counts.queue_dropped,
        );
        let stale = c.age_s.is_none_or(|a| a > crate::pilot::video::STALL_S);
        out.push(if stale {
            Line::from(Span::styled(text, Style::new().fg(Color::Yellow)))
        } else {
            Line::from(text)
        });
    }
    out
}

/// The battery: voltage, current, charge, and BATTERY LOW once its failsafe fired.
pub(super) fn battery_line(s: &Snapshot) -> Option<Line<'static>> {
    let (b, low) = s.battery?;
    let current = b
        .current_a
        .map_or(String::new(), |a| format!("  {a:5.1} A"));
    let charge = b
        .remaining
        .map_or(String::new(), |r| format!("  {:3.0} %", r * 100.0));
    let used = b
        .consumed_ah
        .map_or(String::new(), |ah| format!("  {ah:.2} Ah used"));
    let text = format!("battery {:6.2} V{current}{charge}{used}", b.voltage_v);
    Some(if low || b.low {
        Line::from(vec![
            Span::raw(text),
            Span::styled(
                "  BATTERY LOW",
                Style::new()
                    .fg(Color::White)
                    .bg(Color::Red)
                    .add_modifier(Modifier::BOLD),
            ),
        ])
    } else {
        Line::from(text)
    })
}

pub(super) fn tether_line(s: &Snapshot) -> Option<Line<'static>> {
    let t = s.tether?;
    let [x, y, z] = t.pull_ned_n;
    let horizontal = x.hypot(y);
    let bearing = y.atan2(x).to_degrees().rem_euclid(360.0);
    let vertical = if z < 0.0 { "up" } else { "down" };
    let payout = if t.payout_m.is_finite() {
        format!("{:.0} m out", t.payout_m)
    } else {
        "length unknown".to_owned()
    };
    Some(Line::from(format!(
        "tether  {:6.1} N pull  ({horizontal:.1} N toward {bearing:03.0}°, {:.1} N {vertical})  {payout}",
        t.tension_at_vehicle_n(),
        z.abs()
    )))
}

/// The sensor samples the link's queue dropped, for the status line: empty when none, else
/// ", dropped 37 (imu 30, dvl 7)".
pub(crate) fn dropped_words(h: &tether_transport::LinkHealth) -> String {
    let total = h.samples_dropped_total();
    if total == 0 {
        return String::new();
    }
    let per: Vec<String> = h
        .samples_dropped
        .iter()
        .filter(|(_, n)| **n > 0)
        .map(|(k, n)| format!("{} {n}", k.name()))
        .collect();
    format!(", dropped {total} ({})", per.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_battery_line_gives_voltage_current_charge_and_the_failsafe() {
        let mut s = Snapshot::default();
        assert!(battery_line(&s).is_none());
        let b = tether_transport::Battery {
            voltage_v: 14.84,
            current_a: Some(74.6),
            consumed_ah: Some(1.75),
            remaining: Some(0.9),
            low: false,
        };
        s.battery = Some((b, false));
        let text = |l: Line<'static>| {
            l.spans
                .iter()
                .map(|x| x.content.to_string())
                .collect::<String>()
        };
        assert_eq!(
            text(battery_line(&s).unwrap()),
            "battery  14.84 V   74.6 A   90 %  1.75 Ah used"
        );
        s.battery = Some((b, true));
        assert!(text(battery_line(&s).unwrap()).ends_with("BATTERY LOW"));
    }

    #[test]
    fn the_tether_line_gives_the_pull_its_direction_and_the_payout() {
        let mut s = Snapshot::default();
        assert!(tether_line(&s).is_none());
        s.tether = Some(tether_plant::cable::CableSnapshot {
            pull_ned_n: [0.0, 3.0, -4.0],
            payout_m: 50.0,
            ..Default::default()
        });
        let line = tether_line(&s).unwrap().to_string();
        assert_eq!(
            line,
            "tether     5.0 N pull  (3.0 N toward 090°, 4.0 N up)  50 m out"
        );
        s.tether = Some(tether_plant::cable::CableSnapshot {
            pull_ned_n: [-1.0, 0.0, 0.5],
            payout_m: f64::NAN,
            ..Default::default()
        });
        let line = tether_line(&s).unwrap().to_string();
        assert!(
            line.contains("toward 180°")
                && line.contains("0.5 N down")
                && line.contains("length unknown"),
            "{line}"
        );
    }
}

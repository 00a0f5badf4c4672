//! MANUAL_CONTROL as ArduSub reads it and turns it into RC channels (ArduSub/joystick.cpp),
//! the wrench ↔ axis-input maps, and the sigma-delta quantiser of stick commands.

use super::*;

/// MANUAL_CONTROL as ArduSub reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Sticks {
    /// Forward, −1000..1000.
    pub x: i16,
    /// Lateral, −1000..1000.
    pub y: i16,
    /// Throttle, 0..1000, 500 neutral.
    pub z: i16,
    /// Yaw, −1000..1000.
    pub r: i16,
    /// Pitch (extension field `s`), −1000..1000, 0 when absent.
    pub s: i16,
    /// Roll (extension field `t`), −1000..1000, 0 when absent.
    pub t: i16,
    /// Button bits.
    pub buttons: u16,
}

impl Sticks {
    /// Sticks centred (z = 500).
    pub const NEUTRAL: Sticks = Sticks {
        x: 0,
        y: 0,
        z: 500,
        r: 0,
        s: 0,
        t: 0,
        buttons: 0,
    };

    /// A MAVLink MANUAL_CONTROL's axes: INT16_MAX marks an axis invalid (taken as neutral),
    /// anything else outside the ranges is refused (the message must not move the vehicle).
    pub fn from_message(
        x: i16,
        y: i16,
        z: i16,
        r: i16,
        s: Option<i16>,
        t: Option<i16>,
        buttons: u16,
    ) -> Result<Sticks, ArduSubError> {
        let axis = |axis: &'static str, v: i16, lo: i16, neutral: i16| {
            if v == i16::MAX {
                Ok(neutral)
            } else if (lo..=1000).contains(&v) {
                Ok(v)
            } else {
                Err(ArduSubError::StickOutOfRange { axis, value: v, lo })
            }
        };
        Ok(Sticks {
            x: axis("x", x, -1000, 0)?,
            y: axis("y", y, -1000, 0)?,
            z: axis("z", z, 0, 500)?,
            r: axis("r", r, -1000, 0)?,
            s: s.map_or(Ok(0), |v| axis("s", v, -1000, 0))?,
            t: t.map_or(Ok(0), |v| axis("t", v, -1000, 0))?,
            buttons,
        })
    }
}

/// RC channels 1..6 (pitch, roll, throttle, yaw, forward, lateral), µs, from MANUAL_CONTROL at
/// pilot gain `gain` (ArduSub's transform_manual_control_to_rc_override): x, y, r scale by
/// 0.4·gain around 1500; throttle = z·0.8·gain + 1500 − 500·0.8·gain; the pitch (s) and roll
/// (t) extensions are added to 1500 unscaled; each clamped to 1100..1900.
pub fn rc_channels(sticks: &Sticks, gain: f64) -> [u16; 6] {
    let rpy = 0.4 * gain;
    let thr = 0.8 * gain;
    let ch = |v: f64| v.round().clamp(1100.0, 1900.0) as u16;
    [
        ch(1500.0 + f64::from(sticks.s)),
        ch(1500.0 + f64::from(sticks.t)),
        ch(1500.0 - 500.0 * thr + f64::from(sticks.z) * thr),
        ch(1500.0 + f64::from(sticks.r) * rpy),
        ch(1500.0 + f64::from(sticks.x) * rpy),
        ch(1500.0 + f64::from(sticks.y) * rpy),
    ]
}

/// The mixer's inputs ([`axis`] order) in MANUAL mode from RC channels 1..6: each
/// channel's norm_input, (pwm − 1500)/400.
pub fn axis_inputs(rc: &[u16; 6]) -> [f64; 6] {
    let n = |pwm: u16| ((f64::from(pwm) - 1500.0) / 400.0).clamp(-1.0, 1.0);
    let mut a = [0.0; 6];
    a[axis::PITCH] = n(rc[0]);
    a[axis::ROLL] = n(rc[1]);
    a[axis::THROTTLE] = n(rc[2]);
    a[axis::YAW] = n(rc[3]);
    a[axis::FORWARD] = n(rc[4]);
    a[axis::LATERAL] = n(rc[5]);
    a
}

/// The mixer inputs ([`axis`] order) of a normalised BODY wrench [X Y Z K M N] (each −1..1):
/// forward = X, lateral = Y, throttle = −Z (Z is down), roll = K, pitch = M, yaw = N.
pub fn axis_inputs_of_wrench(w: &Vector6<f64>) -> [f64; 6] {
    let mut a = [0.0; 6];
    a[axis::FORWARD] = w[0];
    a[axis::LATERAL] = w[1];
    a[axis::THROTTLE] = -w[2];
    a[axis::ROLL] = w[3];
    a[axis::PITCH] = w[4];
    a[axis::YAW] = w[5];
    a.map(|x| {
        if x.is_finite() {
            x.clamp(-1.0, 1.0)
        } else {
            0.0
        }
    })
}

/// The normalised BODY wrench of mixer inputs, the inverse of [`axis_inputs_of_wrench`].
pub fn wrench_of_axis_inputs(a: &[f64; 6]) -> Vector6<f64> {
    Vector6::new(
        a[axis::FORWARD],
        a[axis::LATERAL],
        -a[axis::THROTTLE],
        a[axis::ROLL],
        a[axis::PITCH],
        a[axis::YAW],
    )
}

/// The MANUAL_CONTROL that makes ArduSub (MANUAL mode, pilot gain `gain`) feed its mixer the
/// inputs of the normalised wrench `w`: x, y, r = axis·1000/gain and z = 500 + throttle·500/gain,
/// which saturate at |axis| = gain (full stick); s, t = axis·400, not scaled by the gain. The
/// inverse of [`rc_channels`] ∘ [`axis_inputs`] up to rounding and saturation.
pub fn sticks_for_wrench(w: &Vector6<f64>, gain: f64) -> Sticks {
    let a = axis_inputs_of_wrench(w);
    let g = if gain.is_finite() && gain > 0.0 {
        gain
    } else {
        0.5
    };
    let q = |v: f64, lo: f64| v.round().clamp(lo, 1000.0) as i16;
    Sticks {
        x: q(a[axis::FORWARD] * 1000.0 / g, -1000.0),
        y: q(a[axis::LATERAL] * 1000.0 / g, -1000.0),
        z: q(500.0 + a[axis::THROTTLE] * 500.0 / g, 0.0),
        r: q(a[axis::YAW] * 1000.0 / g, -1000.0),
        s: q(a[axis::PITCH] * 400.0, -400.0),
        t: q(a[axis::ROLL] * 400.0, -400.0),
        buttons: 0,
    }
}

/// The MANUAL_CONTROL of pilot sticks `w` (normalised BODY wrench, each −1..1), as
/// QGroundControl sends a joystick: x, y, r = w·1000, z = 500 − w_Z·500 (up = −Z), s, t =
/// w·400; the vehicle applies its own gain, trims and input hold.
pub fn pilot_sticks(w: &Vector6<f64>) -> Sticks {
    let c = |x: f64| {
        if x.is_finite() {
            x.clamp(-1.0, 1.0)
        } else {
            0.0
        }
    };
    Sticks {
        x: (c(w[0]) * 1000.0).round() as i16,
        y: (c(w[1]) * 1000.0).round() as i16,
        z: (500.0 - c(w[2]) * 500.0).round() as i16,
        r: (c(w[5]) * 1000.0).round() as i16,
        s: (c(w[4]) * 400.0).round() as i16,
        t: (c(w[3]) * 400.0).round() as i16,
        buttons: 0,
    }
}

/// Sticks whose RC channels are whole microseconds on the vehicle, with the fraction carried
/// to the next message (first-order sigma-delta per axis).
///
/// ArduSub turns MANUAL_CONTROL into RC channels of whole µs and those into mixer inputs of
/// 1/400: on the thesis vehicle one step of yaw is 0.076 N·m, more than the model-based PID asks
/// to hold a heading, so a quantised yaw command would sit at zero and let the vehicle coast.
/// Carrying the rounding residual makes the mean over successive messages exact (to 1/400 of a
/// step per message), at a ripple of one step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StickQuantizer {
    /// Residual per RC channel offset (pitch, roll, throttle, yaw, forward, lateral), µs.
    residual: [f64; 6],
}

impl StickQuantizer {
    /// Forgets the residuals (the vehicle was disarmed).
    pub fn reset(&mut self) {
        self.residual = [0.0; 6];
    }

    /// The sticks for mixer inputs `v` (wrench-axis order, see [`axis_inputs_of_wrench`]) at
    /// pilot gain `gain`, each chosen so that [`rc_channels`] gives exactly the whole µs the
    /// residual asks for.
    pub fn sticks(&mut self, v: &Vector6<f64>, gain: f64) -> Sticks {
        let a = axis_inputs_of_wrench(v);
        let g = if gain.is_finite() && gain > 0.0 {
            gain
        } else {
            0.5
        };
        // Desired RC offsets from 1500, µs, in RC channel order (pitch, roll, throttle, yaw,
        // forward, lateral), each within what its stick can reach.
        let reach = [400.0, 400.0, 400.0 * g, 400.0 * g, 400.0 * g, 400.0 * g];
        let want = [
            a[axis::PITCH],
            a[axis::ROLL],
            a[axis::THROTTLE],
            a[axis::YAW],
            a[axis::FORWARD],
            a[axis::LATERAL],
        ];
        let mut q = [0i32; 6];
        for k in 0..6 {
            let d = (want[k] * 400.0).clamp(-reach[k], reach[k]);
            let acc = d + self.residual[k];
            let whole = acc.round().clamp(-reach[k].floor(), reach[k].floor());
            self.residual[k] = (acc - whole).clamp(-1.0, 1.0);
            q[k] = whole as i32;
        }
        // The stick value whose channel rounds to the chosen offset: the nearest, else a
        // neighbour (the scale is 0.4·gain or 0.8·gain µs per count).
        let pick = |offset: i32, per_count: f64, centre: f64, lo: f64| -> i16 {
            let want = f64::from(offset);
            let guess = (want / per_count).round();
            let hits = |c: f64| (c * per_count).round() == want;
            let c = [guess, guess - 1.0, guess + 1.0, guess - 2.0, guess + 2.0]
                .into_iter()
                .find(|&c| hits(c) && (lo..=1000.0).contains(&(c + centre)))
                .unwrap_or(guess);
            (c + centre).clamp(lo, 1000.0) as i16
        };
        let rpy = 0.4 * g;
        let thr = 0.8 * g;
        Sticks {
            s: q[0].clamp(-400, 400) as i16,
            t: q[1].clamp(-400, 400) as i16,
            z: pick(q[2], thr, 500.0, 0.0),
            r: pick(q[3], rpy, 0.0, -1000.0),
            x: pick(q[4], rpy, 0.0, -1000.0),
            y: pick(q[5], rpy, 0.0, -1000.0),
            buttons: 0,
        }
    }
}

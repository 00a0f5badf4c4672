//! References and goals: a desired pose with rates, per-DoF hold masks, and the waypoint path
//! of thesis 6.13.

use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};
use tether_plant::Dof;
use tether_plant::kinematics::wrap_angle;

/// Desired state for one tick: η_d (NED), ν_d and ν̇_d (BODY of the desired pose).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// η_d = [x y z φ θ ψ], m and rad.
    pub eta_d: Vector6<f64>,
    /// ν_d, m/s and rad/s.
    pub nu_d: Vector6<f64>,
    /// ν̇_d, m/s² and rad/s².
    pub nu_d_dot: Vector6<f64>,
}

impl Reference {
    /// Hold a fixed pose (a step goal, station keeping).
    pub fn hold(eta_d: Vector6<f64>) -> Reference {
        Reference {
            eta_d,
            nu_d: Vector6::zeros(),
            nu_d_dot: Vector6::zeros(),
        }
    }
}

/// A goal step shaped into a smooth move: every DoF from `from` to `to` along the same cubic
/// s(τ) = 3τ² − 2τ³ (τ = (t − t0)/T), so position, velocity and acceleration are continuous
/// and all DoFs arrive together. T is set by the slowest DoF at its rate limit: the peak rate
/// of the cubic is 1.5 Δ/T, so T = 1.5 max_i |Δ_i| / rate_i (translations at `rate_m_s`, angles
/// at `rate_rad_s`), at least 1 s. Issue #32: a raw step of 2 m and 1.6 rad in a 0.9 m/s cross
/// current asks for the impossible in the first second.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalRamp {
    from: Vector6<f64>,
    delta: Vector6<f64>,
    t0_s: f64,
    duration_s: f64,
}

impl GoalRamp {
    /// The move from `from` to `to` starting at `t0_s` with the rate limits.
    pub fn new(
        from: &Vector6<f64>,
        to: &Vector6<f64>,
        t0_s: f64,
        rate_m_s: f64,
        rate_rad_s: f64,
    ) -> GoalRamp {
        let delta = Vector6::from_fn(|i, _| {
            if i < 3 {
                to[i] - from[i]
            } else {
                wrap_angle(to[i] - from[i])
            }
        });
        let mut t = 1.0f64;
        for i in 0..6 {
            let rate = if i < 3 { rate_m_s } else { rate_rad_s };
            if rate > 0.0 {
                t = t.max(1.5 * delta[i].abs() / rate);
            }
        }
        GoalRamp {
            from: *from,
            delta,
            t0_s,
            duration_s: t,
        }
    }

    /// How long the move takes, s.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// The reference at `t_s`: η_d on the cubic, ν_d its rate (translation turned into BODY of
    /// the desired attitude), ν̇_d its acceleration (likewise, the frame's rotation neglected).
    pub fn at(&self, t_s: f64) -> Reference {
        let tau = ((t_s - self.t0_s) / self.duration_s).clamp(0.0, 1.0);
        let s = tau * tau * (3.0 - 2.0 * tau);
        let inside = (0.0..1.0).contains(&tau);
        let ds = if inside {
            6.0 * tau * (1.0 - tau) / self.duration_s
        } else {
            0.0
        };
        let dds = if inside {
            (6.0 - 12.0 * tau) / (self.duration_s * self.duration_s)
        } else {
            0.0
        };
        let eta_d = self.from + self.delta * s;
        let q = nalgebra::UnitQuaternion::from_euler_angles(eta_d[3], eta_d[4], eta_d[5]);
        let body = |k: f64| {
            let v = q.inverse_transform_vector(&(self.delta.fixed_rows::<3>(0) * k));
            Vector6::new(
                v.x,
                v.y,
                v.z,
                self.delta[3] * k,
                self.delta[4] * k,
                self.delta[5] * k,
            )
        };
        Reference {
            eta_d: Vector6::from_fn(|i, _| {
                if i < 3 {
                    eta_d[i]
                } else {
                    wrap_angle(eta_d[i])
                }
            }),
            nu_d: body(ds),
            nu_d_dot: body(dds),
        }
    }
}

/// Which DoFs the autopilot holds; the others are free (pilot or zero).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct HoldMask(pub [bool; 6]);

impl HoldMask {
    /// All six held (station keeping, goals).
    pub const ALL: HoldMask = HoldMask([true; 6]);
    /// None held.
    pub const NONE: HoldMask = HoldMask([false; 6]);
    /// Depth hold (ArduSub ALT_HOLD): heave, roll, pitch and yaw held; surge and sway free.
    pub const DEPTH: HoldMask = HoldMask([false, false, true, true, true, true]);
    /// Stabilise (ArduSub STABILIZE): roll, pitch and yaw held.
    pub const STABILISE: HoldMask = HoldMask([false, false, false, true, true, true]);

    /// Mask from a list of DoFs.
    pub fn of(dofs: &[Dof]) -> HoldMask {
        let mut m = [false; 6];
        for d in dofs {
            m[d.index()] = true;
        }
        HoldMask(m)
    }

    /// True if `dof` is held.
    pub fn holds(&self, dof: Dof) -> bool {
        self.0[dof.index()]
    }

    /// Zeroes the components of `v` that are not held.
    #[inline]
    pub fn apply(&self, v: &Vector6<f64>) -> Vector6<f64> {
        let mut out = *v;
        for (o, held) in out.iter_mut().zip(self.0) {
            if !held {
                *o = 0.0;
            }
        }
        out
    }
}

/// Thesis path 6.13: (0,0,10) → (5,0,10) → (5,5,10) → (0,5,10), level, heading north.
pub fn thesis_path() -> Vec<Vector6<f64>> {
    [[0.0, 0.0], [5.0, 0.0], [5.0, 5.0], [0.0, 5.0]]
        .iter()
        .map(|[x, y]| Vector6::new(*x, *y, 10.0, 0.0, 0.0, 0.0))
        .collect()
}

/// A reference that moves along straight legs between waypoints at a constant speed and then
/// holds the last waypoint. Position in NED; ν_d is the leg velocity rotated into the BODY frame
/// of the desired attitude; attitude is interpolated linearly (wrapped).
#[derive(Debug, Clone, PartialEq)]
pub struct PathReference {
    waypoints: Vec<Vector6<f64>>,
    /// Start time of each leg, s; the last entry is the arrival time.
    leg_start_s: Vec<f64>,
    speed_m_s: f64,
}

impl PathReference {
    /// Path through `waypoints` (at least one) at `speed_m_s` (> 0) along each leg. A leg with no
    /// translation (pure rotation) takes |Δangle| / (speed per rad = `speed_m_s`) seconds.
    pub fn new(waypoints: Vec<Vector6<f64>>, speed_m_s: f64) -> PathReference {
        let mut leg_start_s = vec![0.0];
        for w in waypoints.windows(2) {
            let d = (w[1].fixed_rows::<3>(0) - w[0].fixed_rows::<3>(0)).norm();
            let a = (0..3)
                .map(|i| wrap_angle(w[1][3 + i] - w[0][3 + i]).abs())
                .fold(0.0, f64::max);
            let last = leg_start_s.last().copied().unwrap_or(0.0);
            leg_start_s.push(last + d.max(a) / speed_m_s);
        }
        PathReference {
            waypoints,
            leg_start_s,
            speed_m_s,
        }
    }

    /// Waypoints.
    pub fn waypoints(&self) -> &[Vector6<f64>] {
        &self.waypoints
    }

    /// Times at which the reference starts each leg (and, last, reaches the last waypoint), s
    /// since the start of the path.
    pub fn leg_start_s(&self) -> &[f64] {
        &self.leg_start_s
    }

    /// Time at which the reference reaches the last waypoint, s.
    pub fn arrival_s(&self) -> f64 {
        self.leg_start_s.last().copied().unwrap_or(0.0)
    }

    /// The reference at time `t_s` since the start of the path.
    pub fn at(&self, t_s: f64) -> Reference {
        let n = self.waypoints.len();
        let Some(last) = self.waypoints.last() else {
            return Reference::hold(Vector6::zeros());
        };
        if n == 1 || t_s >= self.arrival_s() {
            return Reference::hold(*last);
        }
        let leg = self
            .leg_start_s
            .windows(2)
            .position(|w| t_s < w[1])
            .unwrap_or(n - 2);
        let (a, b) = (self.waypoints[leg], self.waypoints[leg + 1]);
        let (t0, t1) = (self.leg_start_s[leg], self.leg_start_s[leg + 1]);
        let duration = t1 - t0;
        if duration <= 0.0 {
            return Reference::hold(b);
        }
        let s = ((t_s - t0) / duration).clamp(0.0, 1.0);
        let mut eta_d = a;
        let mut rates = Vector6::zeros();
        for i in 0..6 {
            let delta = if i < 3 {
                b[i] - a[i]
            } else {
                wrap_angle(b[i] - a[i])
            };
            eta_d[i] = a[i] + s * delta;
            rates[i] = delta / duration;
        }
        // NED velocity → BODY of the desired attitude (Euler rates ≈ body rates near level).
        let q = nalgebra::UnitQuaternion::from_euler_angles(eta_d[3], eta_d[4], eta_d[5]);
        let v_b = q.inverse_transform_vector(&Vector3::new(rates[0], rates[1], rates[2]));
        let nu_d = Vector6::new(v_b.x, v_b.y, v_b.z, rates[3], rates[4], rates[5]);
        Reference {
            eta_d,
            nu_d,
            nu_d_dot: Vector6::zeros(),
        }
    }

    /// Speed along the legs, m/s.
    pub fn speed_m_s(&self) -> f64 {
        self.speed_m_s
    }

    /// Horizontal-and-vertical distance from `p` to the polyline of the path, m (cross-track).
    pub fn cross_track_m(&self, p: &Vector3<f64>) -> f64 {
        let pts: Vec<Vector3<f64>> = self
            .waypoints
            .iter()
            .map(|w| w.fixed_rows::<3>(0).into_owned())
            .collect();
        distance_to_polyline_m(&pts, p)
    }
}

/// Distance from `p` to the polyline through `points` (NED, m): the nearest of its segments, or
/// the distance to the only point. The cross-track of a path, here and in `tether review`.
pub fn distance_to_polyline_m(points: &[Vector3<f64>], p: &Vector3<f64>) -> f64 {
    if points.len() == 1 {
        return (p - points[0]).norm();
    }
    points
        .windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let ab = b - a;
            let len2 = ab.norm_squared();
            let s = if len2 > 0.0 {
                ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p - (a + ab * s)).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_goal_ramp_starts_and_ends_at_rest_on_its_poses_at_its_rate_limit() {
        let from = Vector6::new(1.0, -1.0, 12.0, 0.0, 0.0, 3.0);
        let to = Vector6::new(3.0, 1.0, 11.0, 0.0, 0.0, -3.0);
        let r = GoalRamp::new(&from, &to, 5.0, 0.25, 0.25);
        // The longest DoF: 2 m at 0.25 m/s peak → T = 1.5 · 2 / 0.25 = 12 s (the heading
        // goes the short way, 0.28 rad, and is not the binding one).
        assert!((r.duration_s() - 12.0).abs() < 1e-12);
        let at = |t: f64| r.at(t);
        assert_eq!(at(4.0).eta_d, from);
        assert_eq!(at(5.0).nu_d, Vector6::zeros());
        let end = at(17.0);
        for i in 0..6 {
            let d = if i < 3 {
                end.eta_d[i] - to[i]
            } else {
                wrap_angle(end.eta_d[i] - to[i])
            };
            assert!(d.abs() < 1e-12, "{i}: {d}");
        }
        assert_eq!(end.nu_d, Vector6::zeros());
        // Midway: the peak rate 1.5 Δ/T (BODY of the desired heading, |v| preserved), zero
        // acceleration; the heading between the two the short way round (through ±π).
        let mid = at(11.0);
        let v = mid.nu_d.fixed_rows::<3>(0).norm();
        let want = 1.5 * (2.0f64 * 2.0 + 2.0 * 2.0 + 1.0).sqrt() / 12.0;
        assert!((v - want).abs() < 1e-12, "{v} vs {want}");
        assert!(mid.nu_d_dot.norm() < 1e-12);
        assert!(mid.eta_d[5].abs() > 3.0, "{}", mid.eta_d[5]);
        // A pure turn of π at 0.25 rad/s: 1.5 π / 0.25 ≈ 18.8 s.
        let turn = GoalRamp::new(
            &from,
            &Vector6::new(1.0, -1.0, 12.0, 0.0, 0.0, 3.0 - 3.1),
            0.0,
            0.25,
            0.25,
        );
        assert!((turn.duration_s() - 1.5 * 3.1 / 0.25).abs() < 1e-9);
    }

    #[test]
    fn path_reference_moves_at_speed_and_holds_at_the_end() {
        let p = PathReference::new(thesis_path(), 0.5);
        assert!((p.arrival_s() - 30.0).abs() < 1e-12);
        let r = p.at(5.0);
        assert!((r.eta_d[0] - 2.5).abs() < 1e-12 && r.eta_d[1] == 0.0);
        assert!((r.nu_d[0] - 0.5).abs() < 1e-12);
        let r = p.at(15.0);
        assert!((r.eta_d[0] - 5.0).abs() < 1e-12 && (r.eta_d[1] - 2.5).abs() < 1e-12);
        assert!((r.nu_d[1] - 0.5).abs() < 1e-12);
        let r = p.at(100.0);
        assert_eq!(r.eta_d, Vector6::new(0.0, 5.0, 10.0, 0.0, 0.0, 0.0));
        assert_eq!(r.nu_d, Vector6::zeros());
    }

    #[test]
    fn cross_track_is_distance_to_nearest_leg() {
        let p = PathReference::new(thesis_path(), 0.5);
        assert!((p.cross_track_m(&Vector3::new(2.0, 0.3, 10.0)) - 0.3).abs() < 1e-12);
        assert!((p.cross_track_m(&Vector3::new(5.4, 2.0, 10.0)) - 0.4).abs() < 1e-12);
        assert!((p.cross_track_m(&Vector3::new(2.0, 2.0, 10.0)) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn masks() {
        let m = HoldMask::of(&[Dof::Heave, Dof::Roll, Dof::Pitch]);
        assert_eq!(
            HoldMask::of(&[Dof::Heave, Dof::Roll, Dof::Pitch, Dof::Yaw]),
            HoldMask::DEPTH
        );
        assert!(m.holds(Dof::Heave) && !m.holds(Dof::Yaw));
        let v = m.apply(&Vector6::repeat(1.0));
        assert_eq!(v, Vector6::new(0.0, 0.0, 1.0, 1.0, 1.0, 0.0));
    }
}

//! `tether experiment navigation`: the EKF's consistency and accuracy over a Monte Carlo of
//! step goals in every DoF, flown on the estimate in untold currents with model error.

use std::process::ExitCode;
use std::time::Instant;

use anyhow::bail;
use clap::Args;
use serde_json::json;
use tether_autopilot::experiments::navigation::{NavResult, NavStudy, run_nav_consistency};
use tether_autopilot::navigation::ekf::Channel;
use tether_transport::CancelToken;

use super::{ControlArgs, check_seconds, progress};

#[derive(Debug, Args)]
pub struct NavArgs {
    #[command(flatten)]
    control: ControlArgs,
    /// Number of trials (trial i steps DoF i mod 6 by the thesis's 1 m / 0.5 rad).
    #[arg(long, default_value_t = NavStudy::DEFAULT.trials)]
    trials: usize,
    /// Seed: trial i depends only on (seed, i), whatever --threads.
    #[arg(long, default_value_t = NavStudy::DEFAULT.seed)]
    seed: u64,
    /// Simulated seconds per trial.
    #[arg(long, default_value_t = NavStudy::DEFAULT.seconds)]
    seconds: f64,
    /// The goal steps at this time (the filter has converged on the start), s.
    #[arg(long, default_value_t = NavStudy::DEFAULT.step_at_s)]
    step_at: f64,
    /// The filter is judged from this time on, s.
    #[arg(long, default_value_t = NavStudy::DEFAULT.judge_from_s)]
    judge_from: f64,
    /// Largest current, m/s (speed U(0, max), horizontal direction uniform; not told).
    #[arg(long, default_value_t = NavStudy::DEFAULT.max_current_m_s)]
    max_current: f64,
    /// Hydrodynamic uncertainty of the plant (0.1: ±10 %; the filter predicts with the
    /// controller's nominal model).
    #[arg(long, default_value_t = NavStudy::DEFAULT.uncertainty)]
    uncertainty: f64,
    /// Print JSON: {"controller", "suite", "study", "mean_nees", "nees_bounds", "mean_nis",
    /// "rejected", "resets", "position_rms_m", "attitude_rms_rad", "worst_current_error_m_s",
    /// "trials": [..], "wall_seconds"}.
    #[arg(long)]
    json: bool,
}

/// `tether experiment navigation`.
pub fn plan<'a>(a: &'a NavArgs, cancel: &'a CancelToken) -> anyhow::Result<crate::plan::Plan<'a>> {
    check_seconds("--seconds", a.seconds)?;
    super::check_trials(a.trials)?;
    for (flag, v) in [("--step-at", a.step_at), ("--judge-from", a.judge_from)] {
        if !(v.is_finite() && v >= 0.0 && v < a.seconds) {
            bail!(
                "{flag} {v}: expected a time in [0, --seconds {})",
                a.seconds
            );
        }
    }
    if !(a.max_current.is_finite() && (0.0..=2.0).contains(&a.max_current)) {
        bail!(
            "--max-current {}: expected a speed in [0, 2] m/s (the DVL A50 tracks up to 2 m/s)",
            a.max_current
        );
    }
    super::check_uncertainty(a.uncertainty)?;
    let mut s = a.control.setup(cancel)?;
    if !s.spec.navigation.is_ekf() {
        if !a.control.nav.is_default() {
            bail!(
                "--navigation truth: the navigation experiment measures the EKF (use --navigation ekf or --sensors SUITE|FILE)"
            );
        }
        s.spec.navigation = tether_autopilot::navigation::NavigationSpec::ekf(
            tether_plant::sensors::SensorSuite::full(),
        )?;
    }
    let study = NavStudy {
        trials: a.trials,
        seed: a.seed,
        seconds: a.seconds,
        step_at_s: a.step_at,
        judge_from_s: a.judge_from,
        max_current_m_s: a.max_current,
        uncertainty: a.uncertainty,
    };
    Ok(crate::plan::Plan::new(move |_: &CancelToken| {
        let bar = progress(a.trials as u64, "navigation", a.json);
        let t0 = Instant::now();
        let r = run_nav_consistency(&s.spec, &s.cfg, &s.plant, &study, &s.parallel(&bar))?;
        bar.finish_and_clear();
        crate::control_args::print_study(a.json, json!(r), t0, || print_nav(&r))?;
        Ok(ExitCode::SUCCESS)
    }))
}

fn verdict(x: f64, (lo, hi): (f64, f64)) -> &'static str {
    if x.is_nan() {
        "—"
    } else if x < lo {
        "below (conservative)"
    } else if x > hi {
        "ABOVE (overconfident)"
    } else {
        "inside"
    }
}

/// Human summary: NEES and NIS against their bounds, accuracy.
pub fn print_nav(r: &NavResult) {
    let st = &r.study;
    println!(
        "{} on ekf/{}, {} trials (seed {}): step goals in every DoF at {} s, {} s each, judged from {} s; currents up to {} m/s not told, ±{:.0} % hydrodynamics",
        r.controller,
        r.suite,
        st.trials,
        st.seed,
        st.step_at_s,
        st.seconds,
        st.judge_from_s,
        st.max_current_m_s,
        st.uncertainty * 100.0
    );
    let (lo, hi) = r.nees_bounds;
    println!(
        "  mean NEES (3 when consistent; 95 % bounds of a {}-trial mean [{lo:.2}, {hi:.2}]):",
        st.trials
    );
    for (name, x) in ["position", "attitude", "velocity"].iter().zip(r.mean_nees) {
        println!("    {name:9} {x:6.2}  {}", verdict(x, r.nees_bounds));
    }
    println!("  mean NIS per stream (its dimension when consistent):");
    for k in Channel::ALL {
        let (x, dof, b) = r.mean_nis[k.index()];
        if k.is_input() {
            println!(
                "    {:8} the filter's input (ω̂ = gyro − b̂_g; no innovation): {} samples",
                k.name(),
                r.trials.iter().map(|t| t.nis[k.index()].1).sum::<u64>()
            );
            continue;
        }
        if x.is_nan() {
            println!("    {:8} not fitted", k.name());
            continue;
        }
        let note = verdict(x, b);
        println!(
            "    {:8} {x:6.2} of {dof}  [{:.2}, {:.2}]  {note}; rejected {}, resets {}",
            k.name(),
            b.0,
            b.1,
            r.rejected[k.index()],
            r.resets[k.index()]
        );
    }
    println!(
        "  estimate error RMS: position {:.4} m, attitude {:.4} rad; worst end-of-run current error {:.4} m/s",
        r.position_rms_m, r.attitude_rms_rad, r.worst_current_error_m_s
    );
    let worst_hold = r
        .trials
        .iter()
        .map(|t| t.hold_error_m)
        .fold(0.0f64, f64::max);
    println!("  worst true distance from the goal over the last 5 s: {worst_hold:.4} m");
}

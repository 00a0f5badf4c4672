//! `tether simulate`: open-loop runs of the plant.

use std::time::Instant;

use anyhow::{Context, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::{Vector3, Vector6};
use serde_json::json;
use tether_plant::{Actuation, Environment, Simulator, State, Vector8};
use tether_transport::CancelToken;

use crate::args::{VehicleArgs, parse6, parse8, row};

/// Run the plant open loop from a pose, with a constant BODY wrench or constant normalised
/// thruster commands, in a constant NED current. Prints the final η and ν.
#[derive(Debug, Args)]
pub struct SimulateCmd {
    #[command(flatten)]
    vehicle: VehicleArgs,
    /// Simulated duration, s: up to 10⁶ s (11.6 days; ≈ 6 min of wall clock at 1 ms steps —
    /// a progress bar with the time left shows on runs of a few seconds and more).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    seconds: f64,
    /// Plant time step, ms (RK4): 0.01–100, at most 10⁹ steps a run (≈ 5 min of wall clock).
    #[arg(long, value_name = "D", default_value_t = 1.0)]
    dt_ms: f64,
    /// Constant wrench τ in BODY: X,Y,Z (N), K,M,N (N·m), applied directly. Each within
    /// ±1000 (five times the eight thrusters together).
    #[arg(long, value_name = "X,Y,Z,K,M,N", value_parser = parse6, allow_hyphen_values = true, conflicts_with = "thrust")]
    wrench: Option<[f64; 6]>,
    /// Constant thruster commands u1..u8, normalised −1..1, through the thrust curve and T.
    #[arg(long, value_name = "u1,..,u8", value_parser = parse8, allow_hyphen_values = true)]
    thrust: Option<[f64; 8]>,
    /// Constant current in NED, m/s.
    /// Each component within ±3 m/s (beyond any water a ROV meets; the vehicle holds ≈ 1.2 m/s).
    #[arg(long, value_name = "cx,cy,cz", value_parser = crate::args::parse_current, allow_hyphen_values = true, default_value = "0,0,0")]
    current: [f64; 3],
    /// Initial pose η: x,y,z (m, NED) and φ,θ,ψ (rad). Within x, y ±10 km, z −10…6000 m (the DVL's seabed bound), angles ±2π.
    #[arg(long, value_name = "x,y,z,phi,theta,psi", value_parser = parse6, allow_hyphen_values = true, default_value = "0,0,10,0,0,0")]
    eta: [f64; 6],
    /// Initial body velocity ν: u,v,w (m/s), p,q,r (rad/s). Each within ±10 (the vehicle's top
    /// speed is ≈ 1.5 m/s).
    #[arg(long, value_name = "u,v,w,p,q,r", value_parser = parse6, allow_hyphen_values = true, default_value = "0,0,0,0,0,0")]
    nu: [f64; 6],
    /// Scale each hydrodynamic parameter by U(1−F, 1+F) (thesis §6.3.1 uses 0.1); needs --seed.
    #[arg(long, value_name = "F", requires = "seed")]
    uncertainty: Option<f64>,
    /// Seed for --uncertainty and --current-noise.
    #[arg(long, value_name = "S")]
    seed: Option<u64>,
    /// Scale the current by (1 + δ), δ ~ U(−F, F) (thesis 6.15 uses 0.1); needs --seed.
    #[arg(long, value_name = "F", requires = "seed")]
    current_noise: Option<f64>,
    /// No water surface: a rising vehicle goes through z = 0 (the thesis's unbounded water).
    #[arg(long)]
    no_surface: bool,
    #[command(flatten)]
    tether: crate::tether_args::TetherArgs,
    #[command(flatten)]
    record: crate::record::RecordArgs,
    /// Print JSON: {"final":{"eta":[6],"nu":[6]},"steps","sim_seconds","wall_seconds",...}.
    #[arg(long)]
    json: bool,
}

/// Logging period of `simulate --rrd`, s (100 Hz, like the controller).
const RECORD_PERIOD_S: f64 = 0.01;

fn frame(
    sim: &Simulator,
    t_s: f64,
    tick: u64,
    actuation: &Actuation,
    params: &tether_plant::Params,
) -> tether_recordings::Frame {
    let (s, env) = (sim.state(), sim.env());
    let curve = params.thrust_curve();
    let forces = sim.thrust_n(actuation);
    let (tau, pwm) = match actuation {
        Actuation::Thrusters(u) => (params.t() * forces, u.map(|x| curve.pwm_us(x))),
        Actuation::ThrusterForces(_) | Actuation::BodyWrench(_) => {
            (actuation.tau(params), Vector8::repeat(curve.pwm_neutral_us))
        }
    };
    let q = s.ned_from_body.coords;
    let c = env.current_ned_m_s;
    tether_recordings::Frame {
        tick,
        t_s,
        eta: s.eta(),
        nu: s.nu,
        quaternion_xyzw: [q[0], q[1], q[2], q[3]],
        goal: None,
        tau_commanded: tau.into(),
        tau_achieved: tau.into(),
        thrust_n: forces.into(),
        pwm_us: pwm.into(),
        saturated: 0,
        saturated_mask: 0,
        current_ned_m_s: [c.x, c.y, c.z],
        link_rtt_s: None,
        link_lost: None,
        samples_dropped: None,
        disturbance_body: None,
        current_estimate_ned_m_s: None,
        integral_body: None,
        tau_feedforward: None,
        tau_feedback: None,
        navigation: None,
        tether: sim.tether().map(|t| t.snapshot(env)),
        pilot: None,
        battery: sim
            .actuators()
            .zip(params.propulsion())
            .and_then(|(a, p)| tether_recordings::BatteryFrame::of_actuators(a, p)),
    }
}

/// The longest `--seconds`, s.
const MAX_SECONDS: f64 = 1e6;

/// The most plant steps of one run (`--seconds` / `--dt-ms`): ≈ 5 min at 3.5·10⁶ steps/s.
const MAX_STEPS: f64 = 1e9;

/// The largest `--wrench` component, N or N·m.
const MAX_WRENCH: f64 = 1000.0;

/// The flags' ranges: a run time, a step of at most 100 ms, fractions in [0, 1), thruster
/// commands in −1..1.
fn check_args(cmd: &SimulateCmd) -> anyhow::Result<()> {
    if !(cmd.seconds.is_finite() && cmd.seconds > 0.0 && cmd.seconds <= MAX_SECONDS) {
        bail!(
            "--seconds {}: expected a duration in (0, {MAX_SECONDS:e}] s (longer runs are split into several)",
            cmd.seconds
        );
    }
    if !(cmd.dt_ms.is_finite() && cmd.dt_ms >= 0.01 && cmd.dt_ms <= 100.0) {
        bail!("--dt-ms {}: expected a step in [0.01, 100] ms", cmd.dt_ms);
    }
    let steps = cmd.seconds / (cmd.dt_ms / 1000.0);
    if steps > MAX_STEPS {
        bail!(
            "--seconds {} at --dt-ms {}: {steps:.3e} steps, more than {MAX_STEPS:e} (≈ 5 min of wall clock)",
            cmd.seconds,
            cmd.dt_ms
        );
    }
    crate::args::check_pose("--eta", &cmd.eta)?;
    crate::args::check_velocity("--nu", &cmd.nu)?;
    if let Some(w) = cmd.wrench
        && let Some(i) = w.iter().position(|x| x.abs() > MAX_WRENCH)
    {
        bail!(
            "--wrench: component {} = {} is outside ±{MAX_WRENCH} N (N·m): five times the eight thrusters' together",
            i + 1,
            w[i]
        );
    }
    for (flag, v) in [
        ("--uncertainty", cmd.uncertainty),
        ("--current-noise", cmd.current_noise),
    ] {
        if let Some(f) = v
            && !(0.0..1.0).contains(&f)
        {
            bail!("{flag} {f}: expected a fraction in [0, 1)");
        }
    }
    if let Some(u) = cmd.thrust
        && let Some(i) = u.iter().position(|x| x.abs() > 1.0)
    {
        bail!("--thrust: u{} = {} is outside −1..1", i + 1, u[i]);
    }
    Ok(())
}

/// A progress bar for runs of 5·10⁶ steps and more (≈ 2 s of wall clock; hidden for shorter runs
/// and with --json).
fn progress_bar(steps: u64, json: bool) -> ProgressBar {
    if steps >= 5_000_000 && !json {
        let b = ProgressBar::new(steps);
        b.set_style(
            ProgressStyle::with_template("{bar:40} {percent:>3}% simulated {msg} ETA {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    } else {
        ProgressBar::hidden()
    }
}

/// What an open-loop run ended with, for its summary.
struct RunEnd<'a> {
    params: &'a tether_plant::Params,
    env: &'a Environment,
    /// The final state.
    s: &'a State,
    /// The wrench applied, BODY (N, N·m).
    tau: Vector6<f64>,
    /// The umbilical's pull at the end, NED (N), with a cable.
    tether_force: Option<Vector3<f64>>,
    /// RK4 steps run, of `dt_s`.
    steps: u64,
    dt_s: f64,
    wall_seconds: f64,
    /// The thrusters and battery at the end, when the vehicle models them.
    actuators: Option<&'a tether_plant::propulsion::ActuatorState>,
}

/// The run's summary: as JSON with `--json`, else a table.
fn print_result(cmd: &SimulateCmd, end: &RunEnd<'_>) -> anyhow::Result<()> {
    let RunEnd {
        params,
        env,
        s,
        tau,
        tether_force,
        steps,
        dt_s,
        wall_seconds,
        actuators,
    } = *end;
    let battery = actuators.map(|a| {
        json!({
            "voltage_v": a.voltage_v,
            "current_a": a.current_a,
            "charge_drawn_ah": a.charge_drawn_ah,
            "charge": params.propulsion().map(|p| a.charge(p)),
            "brownout": a.brownout,
            "thrust_n": a.thrust_n.as_slice(),
        })
    });
    let tau = &tau;
    let sim_seconds = steps as f64 * dt_s;
    let eta = s.eta();
    if cmd.json {
        let doc = json!({
            "vehicle": params.name(),
            "dt_s": dt_s,
            "steps": steps,
            "sim_seconds": sim_seconds,
            "wall_seconds": wall_seconds,
            "tau": tau.as_slice(),
            "current_ned_m_s": env.current_ned_m_s.as_slice(),
            "surface": env.surface,
            "tether_force_ned_n": tether_force.map(|f| [f.x, f.y, f.z]),
            "actuators": battery,
            "initial": {"eta": cmd.eta, "nu": cmd.nu},
            "final": {
                "eta": eta.as_slice(),
                "nu": s.nu.as_slice(),
                "quaternion_wxyz": [s.ned_from_body.w, s.ned_from_body.i, s.ned_from_body.j, s.ned_from_body.k],
            },
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!(
            "{}: {steps} RK4 steps of {} ms = {sim_seconds:.3} s simulated in {wall_seconds:.3} s",
            params.name(),
            cmd.dt_ms
        );
        println!("  tau [X Y Z K M N]     {}", row(tau.as_slice(), 9, 3));
        println!(
            "  current NED (m/s)     {}",
            row(env.current_ned_m_s.as_slice(), 9, 3)
        );
        println!(
            "  final position (m)    {}",
            row(&eta.as_slice()[..3], 9, 4)
        );
        let deg: Vec<f64> = eta.as_slice()[3..].iter().map(|a| a.to_degrees()).collect();
        println!("  final attitude (deg)  {}", row(&deg, 9, 3));
        println!("  final nu              {}", row(s.nu.as_slice(), 9, 4));
        if let Some(f) = tether_force {
            println!("  tether pull NED (N)   {}", row(f.as_slice(), 9, 3));
        }
        if let (Some(a), Some(p)) = (actuators, params.propulsion()) {
            println!(
                "  thrust now (N)        {}",
                row(a.thrust_n.as_slice(), 8, 2)
            );
            println!(
                "  supply                {:.2} V, {:.1} A, {:.3} Ah drawn, charge {:.1} %{}",
                a.voltage_v,
                a.current_a,
                a.charge_drawn_ah,
                100.0 * a.charge(p),
                if a.brownout { " (brown-out)" } else { "" }
            );
        }
    }
    Ok(())
}

/// Runs `tether simulate`; `cancel` stops it early (exit 130, recording complete).
pub fn plan(cmd: &SimulateCmd) -> anyhow::Result<crate::plan::Plan<'_>> {
    check_args(cmd)?;
    let mut params = cmd.vehicle.load()?;
    let seed = cmd.seed.unwrap_or(0);
    if let Some(f) = cmd.uncertainty {
        params = params.with_uncertainty(f, seed);
    }
    let current = Vector3::from(cmd.current);
    let mut env = match cmd.current_noise {
        Some(f) => Environment::with_noisy_current(current, f, seed),
        None => Environment::with_current(current),
    };
    if cmd.no_surface {
        env = env.without_surface();
    }
    let actuation = match (cmd.wrench, cmd.thrust) {
        (Some(w), _) => Actuation::BodyWrench(Vector6::from(w)),
        (None, Some(u)) => Actuation::Thrusters(Vector8::from(u)),
        (None, None) => Actuation::NONE,
    };
    let dt_s = cmd.dt_ms / 1000.0;
    let steps = (cmd.seconds / dt_s).round() as u64;
    let start = State::from_eta(&Vector6::from(cmd.eta), &Vector6::from(cmd.nu));
    let mut sim = Simulator::new(params.clone(), env, start, dt_s)?;
    if let Some(t) = cmd.tether.spec(&params)? {
        sim.set_tether(Some(t.lay(&start, &env).map_err(|e| cmd.tether.error(e))?));
    }
    Ok(crate::plan::Plan::new(move |cancel: &CancelToken| {
        let bar = progress_bar(steps, cmd.json);
        let mut recorder = cmd.record.start("simulate", &params)?;
        let every = ((RECORD_PERIOD_S / dt_s).round() as u64).max(1);
        let wall = Instant::now();
        let chunk = 100_000;
        let mut done = 0;
        if let Some(r) = recorder.as_mut() {
            r.log_frame(&frame(&sim, 0.0, 0, &actuation, &params))?;
        }
        for i in 0..steps {
            sim.step(&actuation)
                .with_context(|| format!("at t = {:.3} s (step {i})", i as f64 * dt_s))?;
            done = i + 1;
            if let Some(r) = recorder.as_mut()
                && done % every == 0
            {
                r.log_frame(&frame(
                    &sim,
                    done as f64 * dt_s,
                    done / every,
                    &actuation,
                    &params,
                ))?;
            }
            if i % chunk == chunk - 1 {
                bar.set_position(i + 1);
                if cancel.is_cancelled() {
                    break;
                }
            }
        }
        let s = *sim.state();
        bar.finish_and_clear();
        let stopped = done < steps;
        let serving = match recorder {
            Some(r) => crate::record::finish_unless_web(r)?,
            None => None,
        };
        let steps = done;
        let wall_seconds = wall.elapsed().as_secs_f64();
        let tau = match &actuation {
            Actuation::Thrusters(_) => params.t() * sim.thrust_n(&actuation),
            other => other.tau(&params),
        };
        let tether_force = sim.tether().map(|t| t.force_ned_n(&env));
        print_result(
            cmd,
            &RunEnd {
                params: &params,
                env: &env,
                s: &s,
                tau,
                tether_force,
                steps,
                dt_s,
                wall_seconds,
                actuators: sim.actuators(),
            },
        )?;
        crate::record::linger_and_finish(serving, cancel)?;
        if stopped {
            eprintln!(
                "stopped by signal after {:.3} s simulated",
                steps as f64 * dt_s
            );
            return Ok(std::process::ExitCode::from(130));
        }
        Ok(std::process::ExitCode::SUCCESS)
    }))
}

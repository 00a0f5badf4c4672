//! Sharded Monte Carlo runs for clusters: `--shard K/N --out part-K.json` runs every N-th trial
//! (K−1, K−1+N, …) with the whole run's per-trial seeds; `tether experiment merge part-*.json`
//! checks that the parts are one run's complete, non-overlapping shards and computes the same
//! statistics as the whole run, bit for bit. The schedulers (Slurm job arrays, Kubernetes
//! Indexed Jobs) do the distribution; tether only shards and merges deterministically.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::str::FromStr;

use anyhow::{Context, bail};
use clap::Args;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use tether_autopilot::experiments::{McResult, McScenario, StepRun, mc_result_from_trials};

use super::montecarlo::{mc_json, print_mc};

/// Format tag of a part file.
pub const PART_FORMAT: &str = "tether-montecarlo-part/1";

/// `K/N`: shard K (1-based) of N.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, 1..=n.
    pub k: usize,
    /// Number of shards.
    pub n: usize,
}

impl Shard {
    /// The whole run as one shard.
    pub const WHOLE: Shard = Shard { k: 1, n: 1 };

    /// The trial indices of this shard among `trials`: K−1, K−1+N, …
    pub fn indices(&self, trials: usize) -> Vec<usize> {
        (self.k - 1..trials).step_by(self.n).collect()
    }
}

impl FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || format!("{s:?}: expected K/N with whole numbers 1 <= K <= N (e.g. 3/8)");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let k: usize = k.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if k == 0 || n == 0 || k > n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
}

/// One trial of a part: its index and its six step runs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PartTrial {
    /// Trial index in the whole run.
    pub trial: usize,
    /// The six thesis steps, in DoF order.
    pub runs: Vec<StepRun>,
}

/// A part file.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Part {
    /// [`PART_FORMAT`].
    pub format: String,
    /// Everything that determines the trials' results (must match across parts).
    pub settings: Value,
    /// Which shard.
    pub shard: Shard,
    /// The shard's trials, in index order.
    pub trials: Vec<PartTrial>,
}

/// Writes a part file.
pub fn write_part(path: &Path, part: &Part) -> anyhow::Result<()> {
    let text = serde_json::to_string(part)?;
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// Format tag of a sweep part file.
pub const SWEEP_PART_FORMAT: &str = "tether-sweep-part/1";

/// One level of a sweep part.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PartLevel {
    /// Level index k (c = k·step).
    pub level: u64,
    /// Its six runs.
    pub result: tether_autopilot::experiments::SweepLevel,
}

/// A sweep part file.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SweepPart {
    /// [`SWEEP_PART_FORMAT`].
    pub format: String,
    /// Everything that determines the levels (must match across parts).
    pub settings: Value,
    /// Which shard: levels K, K+N, …
    pub shard: Shard,
    /// The shard's levels in order, up to its first that did not settle.
    pub levels: Vec<PartLevel>,
}

/// Merges sweep parts: the whole sweep's levels in order up to the first that did not settle,
/// as `sweep --json` gives them (without wall time and hold limits).
pub fn merge_sweep(paths: &[PathBuf]) -> anyhow::Result<Value> {
    let mut parts: Vec<(PathBuf, SweepPart)> = Vec::new();
    for p in paths {
        let text =
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
        let part: SweepPart = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a tether sweep part file", p.display()))?;
        parts.push((p.clone(), part));
    }
    let order = check_shards(
        &parts
            .iter()
            .map(|(p, part)| (p.as_path(), &part.settings, part.shard))
            .collect::<Vec<_>>(),
    )?;
    let first = &parts[0].1;
    let n = first.shard.n;
    let step = first.settings["step_m_s"]
        .as_f64()
        .context("settings.step_m_s")?;
    let max = first.settings["max_m_s"]
        .as_f64()
        .context("settings.max_m_s")?;
    let mut levels = Vec::new();
    let mut limit = 0.0;
    let mut k = 1u64;
    while (k as f64 * step * 1e9).round() / 1e9 <= max + 1e-12 {
        let shard = ((k - 1) as usize % n) + 1;
        let (path, part) = &parts[order[shard - 1]];
        let Some(l) = part.levels.iter().find(|l| l.level == k) else {
            bail!(
                "{}: shard {shard}/{n} lacks level {k} ({:.2} m/s) though no earlier level failed",
                path.display(),
                k as f64 * step
            );
        };
        levels.push(l.result.clone());
        if !l.result.settled {
            break;
        }
        limit = l.result.current_m_s;
        k += 1;
    }
    Ok(serde_json::json!({
        "controller": first.settings["controller"],
        "limit_m_s": limit,
        "step_m_s": step,
        "seconds": first.settings["seconds"],
        "settings": first.settings,
        "shards": n,
        "levels": super::sweep::levels_json(&levels),
    }))
}

/// `tether experiment merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Part files written by `tether experiment montecarlo|sweep --shard K/N --out FILE` (all N
    /// of one run, any order).
    #[arg(required = true, value_name = "PART.json")]
    parts: Vec<PathBuf>,
    /// Write the merged result (the JSON of `montecarlo --json`, without the wall time) here.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Print the merged result as JSON instead of the table.
    #[arg(long)]
    json: bool,
}

fn load(path: &Path) -> anyhow::Result<Part> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let part: Part = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a tether Monte Carlo part file", path.display()))?;
    if part.format != PART_FORMAT {
        bail!(
            "{}: format {:?}, expected {PART_FORMAT:?}",
            path.display(),
            part.format
        );
    }
    Ok(part)
}

/// The first setting in which `a` and `b` differ, as "key: a vs b".
fn first_difference(a: &Value, b: &Value) -> String {
    if let (Value::Object(x), Value::Object(y)) = (a, b) {
        for (k, v) in x {
            match y.get(k) {
                Some(w) if w == v => {}
                Some(w) => return format!("{k}: {v} vs {w}"),
                None => return format!("{k}: {v} vs (absent)"),
            }
        }
        for k in y.keys() {
            if !x.contains_key(k) {
                return format!("{k}: (absent) vs {}", y[k]);
            }
        }
    }
    format!("{a} vs {b}")
}

/// Checks that `parts` (file, settings, shard) are all N shards of one run: equal settings, one
/// N, each K once, none missing. Returns, for K = 1..=N, the index of shard K's part.
fn check_shards(parts: &[(&Path, &Value, Shard)]) -> anyhow::Result<Vec<usize>> {
    let (first_path, first_settings, first_shard) = parts[0];
    let n = first_shard.n;
    let mut seen: Vec<Option<usize>> = vec![None; n];
    for (i, &(path, settings, shard)) in parts.iter().enumerate() {
        if settings != first_settings {
            bail!(
                "{} and {} are parts of different runs ({})",
                first_path.display(),
                path.display(),
                first_difference(first_settings, settings)
            );
        }
        if shard.n != n {
            bail!(
                "{} is shard {}/{} but {} is shard {}/{n}: parts of one run share N",
                path.display(),
                shard.k,
                shard.n,
                first_path.display(),
                first_shard.k
            );
        }
        let k = shard.k;
        if k == 0 || k > n {
            bail!("{}: shard {k}/{n} is out of range", path.display());
        }
        if let Some(other) = seen[k - 1] {
            bail!(
                "shard {k}/{n} given twice: {} and {} (overlapping parts)",
                parts[other].0.display(),
                path.display()
            );
        }
        seen[k - 1] = Some(i);
    }
    let missing: Vec<String> = (1..=n)
        .filter(|k| seen[k - 1].is_none())
        .map(|k| format!("{k}/{n}"))
        .collect();
    if !missing.is_empty() {
        bail!("missing shards {} (give all {n} parts)", missing.join(", "));
    }
    Ok(seen.into_iter().flatten().collect())
}

/// Merges parts into the whole run's result, its settings and the shard count.
pub fn merge_result(paths: &[PathBuf]) -> anyhow::Result<(McResult, Value, usize)> {
    let mut parts: Vec<(PathBuf, Part)> = Vec::with_capacity(paths.len());
    for p in paths {
        parts.push((p.clone(), load(p)?));
    }
    let (first_path, first) = &parts[0];
    let n = first.shard.n;
    let trials = first.settings["trials"]
        .as_u64()
        .with_context(|| format!("{}: settings.trials missing", first_path.display()))?
        as usize;
    let order = check_shards(
        &parts
            .iter()
            .map(|(p, part)| (p.as_path(), &part.settings, part.shard))
            .collect::<Vec<_>>(),
    )?;
    for (path, part) in &parts {
        let Shard { k, n } = part.shard;
        let want = part.shard.indices(trials);
        let got: Vec<usize> = part.trials.iter().map(|t| t.trial).collect();
        if got != want {
            bail!(
                "{}: shard {k}/{n} of {trials} trials should hold trials {:?}…, holds {:?}…",
                path.display(),
                &want[..want.len().min(4)],
                &got[..got.len().min(4)]
            );
        }
    }
    // Trial i of the whole run is in shard (i mod N) + 1 at position i / N.
    let by_shard: Vec<&Part> = order.iter().map(|&i| &parts[i].1).collect();
    let per_trial: Vec<Vec<StepRun>> = (0..trials)
        .map(|i| by_shard[i % n].trials[i / n].runs.clone())
        .collect();
    let s = &first.settings;
    let scenario: McScenario =
        serde_json::from_value(s["scenario"].clone()).context("settings.scenario")?;
    let r = mc_result_from_trials(
        s["controller"].as_str().unwrap_or("?"),
        scenario,
        &per_trial,
        s["seed"].as_u64().context("settings.seed")?,
        s["seconds"].as_f64().context("settings.seconds")?,
    );
    Ok((r, s.clone(), n))
}

/// The merged result's JSON: `montecarlo --json`'s document without the wall time, with the
/// settings and the shard count (deterministic: the same parts give the same bytes).
pub fn merged_json(r: &McResult, settings: &Value, shards: usize) -> Value {
    let mut doc = mc_json(r, 0.0);
    if let Value::Object(m) = &mut doc {
        m.remove("wall_seconds");
        m.insert("settings".into(), settings.clone());
        m.insert("shards".into(), Value::from(shards));
    }
    doc
}

/// `tether experiment merge`.
pub fn run_merge(a: &MergeArgs) -> anyhow::Result<ExitCode> {
    let head = std::fs::read_to_string(&a.parts[0])
        .with_context(|| format!("reading {}", a.parts[0].display()))?;
    if head.contains(SWEEP_PART_FORMAT) {
        let doc = merge_sweep(&a.parts)?;
        if let Some(out) = &a.out {
            let text = serde_json::to_string_pretty(&doc)?;
            std::fs::write(out, text + "\n")
                .with_context(|| format!("writing {}", out.display()))?;
        }
        if a.json {
            println!("{}", serde_json::to_string_pretty(&doc)?);
        } else {
            println!(
                "{} current sweep, merged from {} parts: limit {} m/s ({} levels)",
                doc["controller"].as_str().unwrap_or("?"),
                a.parts.len(),
                doc["limit_m_s"],
                doc["levels"].as_array().map_or(0, Vec::len)
            );
        }
        return Ok(ExitCode::SUCCESS);
    }
    let (r, settings, n) = merge_result(&a.parts)?;
    let doc = merged_json(&r, &settings, n);
    if let Some(out) = &a.out {
        let text = serde_json::to_string_pretty(&doc)?;
        std::fs::write(out, text + "\n").with_context(|| format!("writing {}", out.display()))?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        print_mc(&r);
        println!("  (merged from {n} parts)");
    }
    Ok(ExitCode::SUCCESS)
}

//! Every input file refuses what it cannot be (issue #44): `/dev/zero`, a FIFO nobody writes
//! to, a directory and a 1 GB (sparse) file given to each file option end the command with exit
//! 2 within a second, the file named (and, for the endless and the huge, the size cap). The
//! options are walked from the command line's own definition, as `cli_bounds.rs` walks the
//! numbers: a new file option fails this test until it is classified here as read or written.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use common::repo;

use std::any::TypeId;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use clap::CommandFactory;
use tether_console::cli::Cli;

/// The files a command reads, by (command words, option; `""` for its file argument), with the
/// arguments it needs around the bad file: `{}` is where the file goes.
fn inputs() -> Vec<(&'static [&'static str], &'static str, Vec<String>)> {
    let mission = repo("missions/station-keeping-in-current.toml");
    let s = |v: &[&str]| v.iter().map(|x| (*x).to_owned()).collect::<Vec<_>>();
    vec![
        (&["run"], "", s(&["run", "--check-args", "{}"])),
        (&["review"], "", s(&["review", "{}"])),
        (
            &["experiment", "merge"],
            "",
            s(&["experiment", "merge", "--check-args", "{}"]),
        ),
        (
            &["vehicle"],
            "vehicle",
            s(&["vehicle", "--check-args", "--vehicle", "{}"]),
        ),
        (
            &["pilot"],
            "vehicle",
            s(&["pilot", "--check-args", "--headless", "--vehicle", "{}"]),
        ),
        (
            &["pilot"],
            "mapping",
            s(&["pilot", "--check-args", "--mapping", "{}"]),
        ),
        (
            &["pilot"],
            "input",
            s(&["pilot", "--check-args", "--headless", "--input", "{}"]),
        ),
        (
            &["pilot"],
            "sensors",
            s(&["pilot", "--check-args", "--headless", "--sensors", "{}"]),
        ),
        (
            &["pilot"],
            "tether",
            s(&["pilot", "--check-args", "--headless", "--tether", "{}"]),
        ),
        (
            &["run"],
            "mavlink-key",
            s(&[
                "run",
                "--check-args",
                &mission,
                "--link",
                "mavlink:udpout:127.0.0.1:9",
                "--mavlink-key",
                "{}",
            ]),
        ),
        (
            &["experiment", "step"],
            "model-vehicle",
            s(&[
                "experiment",
                "step",
                "--check-args",
                "--model-vehicle",
                "{}",
            ]),
        ),
        (
            &["sysid"],
            "from",
            s(&["sysid", "--check-args", "--from", "{}"]),
        ),
        (
            &["sim"],
            "mavlink-key",
            s(&[
                "sim",
                "--check-args",
                "--mavlink",
                "udpin:127.0.0.1:9",
                "--mavlink-key",
                "{}",
            ]),
        ),
    ]
}

/// Every (command words, option or `""`) of the command line whose value is a path.
fn path_options() -> Vec<(Vec<String>, String)> {
    fn walk(cmd: &clap::Command, path: &mut Vec<String>, out: &mut Vec<(Vec<String>, String)>) {
        for arg in cmd.get_arguments() {
            if arg.get_value_parser().type_id() == TypeId::of::<PathBuf>() {
                let name = arg.get_long().map_or(String::new(), str::to_owned);
                out.push((path.clone(), name));
            }
        }
        for s in cmd.get_subcommands().filter(|s| s.get_name() != "help") {
            path.push(s.get_name().to_owned());
            walk(s, path, out);
            path.pop();
        }
    }
    let mut cmd = Cli::command();
    cmd.build();
    let mut out = Vec::new();
    walk(&cmd, &mut Vec::new(), &mut out);
    out
}

/// Path options that name what a command writes (or a folder it reads whole): not input files.
fn is_output(path: &[String], option: &str) -> bool {
    let words: Vec<&str> = path.iter().map(String::as_str).collect();
    matches!(
        (words.as_slice(), option),
        (
            _,
            "rrd" | "report" | "out" | "record-input" | "trace" | "plot" | "export-video"
        ) | (["run"], "all")
            | (["sysid"], "write-vehicle")
    )
}

/// Path options read when a link or a session opens, not while the options are checked: the
/// zenoh configuration (read bounded by the transport, `transport/src/zenoh/mod.rs`; its
/// test is there).
fn read_when_connecting(option: &str) -> bool {
    option == "zenoh-config"
}

#[test]
fn every_file_option_is_read_bounded_or_classified_as_written() {
    let inputs = inputs();
    let mut unclassified = Vec::new();
    for (path, option) in path_options() {
        let tested = inputs
            .iter()
            .any(|(p, o, _)| p.iter().copied().eq(path.iter().map(String::as_str)) && *o == option);
        // One leaf tested per kind of file is enough where several commands share the reader
        // (`--vehicle`, `--sensors`, `--tether`, `--mavlink-key` are one flag each, shared).
        let shared = [
            "vehicle",
            "model-vehicle",
            "sensors",
            "tether",
            "mavlink-key",
            "mapping",
            "input",
        ]
        .contains(&option.as_str());
        if !(tested || shared || is_output(&path, &option) || read_when_connecting(&option)) {
            unclassified.push(format!("tether {} --{option}", path.join(" ")));
        }
    }
    assert!(
        unclassified.is_empty(),
        "path options neither tested as input files nor classified as written:\n{}",
        unclassified.join("\n")
    );
}

/// The bad files: (name, path, what the error must say besides the file's name).
fn bad_files(dir: &Path) -> Vec<(&'static str, PathBuf, &'static str)> {
    let fifo = dir.join("fifo.toml");
    let _ = std::fs::remove_file(&fifo);
    let ok = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    assert!(ok, "mkfifo {}", fifo.display());
    let big = dir.join("huge.toml");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(1 << 30)
        .unwrap();
    let folder = dir.join("folder.toml");
    std::fs::create_dir_all(&folder).unwrap();
    vec![
        ("/dev/zero", PathBuf::from("/dev/zero"), ""),
        ("a FIFO", fifo, ""),
        ("a directory", folder, "directory"),
        ("1 GB", big, ""),
    ]
}

#[test]
fn dev_zero_a_fifo_a_directory_and_a_gigabyte_end_every_input_file_option_within_a_second() {
    let dir = common::temp_dir("input-files");
    let bad = bad_files(&dir);
    let mut failures = Vec::new();
    for (_, option, args) in inputs() {
        for (name, file, says) in &bad {
            let args: Vec<String> = args
                .iter()
                .map(|a| {
                    if a == "{}" {
                        file.display().to_string()
                    } else {
                        a.clone()
                    }
                })
                .collect();
            let start = Instant::now();
            let mut proc = common::Proc::spawn(
                common::tether_cmd()
                    .args(&args)
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped()),
                "tether with a bad input file",
            );
            let status = proc.wait_timeout(Duration::from_secs(10));
            let took = start.elapsed();
            if status.is_none() {
                // Stopped by its PID (and its group's) before the error is read.
                proc.stop();
            }
            let mut err = String::new();
            std::io::Read::read_to_string(proc.child().stderr.as_mut().unwrap(), &mut err).unwrap();
            let what = format!("tether {} ({name} as --{option})", args.join(" "));
            let shown = file.display().to_string();
            if status.and_then(|s| s.code()) != Some(2) {
                failures.push(format!("{what}: exit {status:?}: {err}"));
            } else if took > Duration::from_secs(1) {
                failures.push(format!("{what}: took {took:?}"));
            } else if !err.contains(&shown) || !err.contains(says) {
                failures.push(format!("{what}: the error does not name it: {err}"));
            } else if (*name == "/dev/zero" || (*name == "1 GB" && args[0] != "review"))
                && !(err.contains("larger than the")
                    || err.contains("longer than the")
                    || err.contains("not a regular file"))
            {
                // (A recording has no cap: it is read streaming; 1 GB of zeros is not one.)
                failures.push(format!("{what}: the error does not say the cap: {err}"));
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    assert!(
        failures.is_empty(),
        "{} failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

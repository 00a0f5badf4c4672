//! The files of `cli_bounds.rs`: each numeric key of a TOML or JSON-lines file set to each of
//! the walk's values in turn, one variant file per (key shape, value).
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

/// One step of a path into a TOML or JSON document.
#[derive(Debug, Clone, PartialEq)]
pub enum Seg {
    Key(String),
    Index(usize),
}

/// The path without array indices (`step[].at_s`): one case per key, not per array item.
fn shape(path: &[Seg]) -> String {
    path.iter()
        .map(|s| match s {
            Seg::Key(k) => format!(".{k}"),
            Seg::Index(_) => "[]".to_owned(),
        })
        .collect()
}

/// The last key of `path`: what an error about it must name.
fn last_key(path: &[Seg]) -> String {
    path.iter()
        .rev()
        .find_map(|s| match s {
            Seg::Key(k) => Some(k.clone()),
            Seg::Index(_) => None,
        })
        .unwrap_or_default()
}

/// Every numeric leaf of a TOML document: (path, is an integer).
fn toml_numbers(v: &toml::Value, path: &mut Vec<Seg>, out: &mut Vec<(Vec<Seg>, bool)>) {
    match v {
        toml::Value::Integer(_) => out.push((path.clone(), true)),
        toml::Value::Float(_) => out.push((path.clone(), false)),
        toml::Value::Table(t) => {
            for (k, x) in t {
                path.push(Seg::Key(k.clone()));
                toml_numbers(x, path, out);
                path.pop();
            }
        }
        toml::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(Seg::Index(i));
                toml_numbers(x, path, out);
                path.pop();
            }
        }
        _ => {}
    }
}

fn toml_at<'a>(v: &'a mut toml::Value, path: &[Seg]) -> &'a mut toml::Value {
    path.iter().fold(v, |v, s| match s {
        Seg::Key(k) => v.get_mut(k.as_str()).unwrap(),
        Seg::Index(i) => v.get_mut(*i).unwrap(),
    })
}

/// The six values as TOML: integers stay integers where TOML can say so.
fn toml_values(integer: bool) -> [toml::Value; 6] {
    use toml::Value::{Float, Integer};
    if integer {
        [
            Integer(0),
            Integer(-1),
            Float(1e12),
            Float(f64::NAN),
            Float(f64::INFINITY),
            Integer(i64::MAX),
        ]
    } else {
        [
            Float(0.0),
            Float(-1.0),
            Float(1e12),
            Float(f64::NAN),
            Float(f64::INFINITY),
            Float(i64::MAX as f64),
        ]
    }
}

/// A file one command reads, and every variant of it with one numeric key set to one value.
pub struct FileCase {
    pub file: PathBuf,
    pub what: String,
    pub key: String,
}

/// The variants of the TOML file `template`: each numeric key (the first of each shape, over
/// every template) set to each value in turn, written to `dir`.
pub fn toml_variants(kind: &str, templates: &[PathBuf], dir: &Path) -> Vec<FileCase> {
    let mut seen = Vec::new();
    let mut out = Vec::new();
    for t in templates {
        let doc: toml::Value =
            toml::Value::Table(std::fs::read_to_string(t).unwrap().parse().unwrap());
        let mut numbers = Vec::new();
        toml_numbers(&doc, &mut Vec::new(), &mut numbers);
        for (path, integer) in numbers {
            let s = shape(&path);
            if seen.contains(&s) {
                continue;
            }
            seen.push(s.clone());
            for (j, value) in toml_values(integer).into_iter().enumerate() {
                let mut d = doc.clone();
                let shown = value.to_string();
                *toml_at(&mut d, &path) = value;
                let file = dir.join(format!("{kind}-{}-{j}.toml", out.len()));
                std::fs::write(&file, toml::to_string(&d).unwrap()).unwrap();
                out.push(FileCase {
                    what: format!(
                        "{kind} {} with {s} = {shown}",
                        t.file_name().unwrap().to_string_lossy()
                    ),
                    key: last_key(&path),
                    file,
                });
            }
        }
    }
    out
}

/// The variants of a JSON-lines input script: each numeric key of each event kind set to
/// each value JSON can hold (NaN and ∞ cannot be written in JSON; 1e999 is the nearest).
pub fn jsonl_variants(template: &Path, dir: &Path) -> Vec<FileCase> {
    let text = std::fs::read_to_string(template).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut seen = Vec::new();
    let mut out = Vec::new();
    for (n, line) in lines.iter().enumerate() {
        let Ok(serde_json::Value::Object(ev)) = serde_json::from_str(line) else {
            continue;
        };
        let kind = ev
            .get("kind")
            .and_then(|k| k.as_str())
            .unwrap_or("?")
            .to_owned();
        for (key, v) in &ev {
            if !v.is_number() || seen.contains(&(kind.clone(), key.clone())) {
                continue;
            }
            seen.push((kind.clone(), key.clone()));
            for (j, value) in ["0", "-1", "1e12", "1e999", "-1e999", "9223372036854775807"]
                .iter()
                .enumerate()
            {
                let mut e = ev.clone();
                e.insert(key.clone(), serde_json::Value::Null);
                let edited = serde_json::to_string(&e)
                    .unwrap()
                    .replace(&format!("\"{key}\":null"), &format!("\"{key}\":{value}"));
                let mut all: Vec<String> = lines.iter().map(|l| (*l).to_owned()).collect();
                all[n] = edited;
                let file = dir.join(format!("input-{}-{j}.jsonl", out.len()));
                std::fs::write(&file, all.join("\n") + "\n").unwrap();
                out.push(FileCase {
                    what: format!("input script line {} ({kind}) with {key} = {value}", n + 1),
                    key: key.clone(),
                    file,
                });
            }
        }
    }
    out
}

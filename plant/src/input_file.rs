//! One bounded reader for every input file tether reads: vehicle, sensor and cable files here;
//! missions, mappings, input scripts, signing keys and study part files in the console.
//!
//! Each kind of file has a size cap, said in the error ("… is larger than the 1 MiB a vehicle
//! file may be"); a regular file over it is refused before a byte is read, anything else
//! (`/dev/zero`, a pipe) is read up to the cap and no further. It is opened without waiting for
//! a writer (a FIFO nobody writes to reads as empty), a writer that stops sending for
//! [`STALL_S`] seconds is an error, and a directory is named as one. No input file can make
//! tether allocate without bound or wait without end.

use std::io::{BufRead, Read};
use std::path::Path;
use std::time::{Duration, Instant};

/// A writer silent this long (a FIFO or pipe that sends nothing more) ends the read, s.
pub const STALL_S: f64 = 2.0;

/// Caps, by kind of file.
pub mod cap {
    /// Mission, vehicle, sensor, cable and mapping files (TOML a person writes).
    pub const CONFIG: u64 = 1 << 20;
    /// A MAVLink signing key file.
    pub const KEY: u64 = 4 << 10;
    /// An input script (one JSON event a line; hours of a pilot's stick at 50 Hz).
    pub const SCRIPT: u64 = 256 << 20;
    /// One line of an input script.
    pub const SCRIPT_LINE: u64 = 64 << 10;
    /// A study's part file or a system-identification CSV (an hour of 100 Hz logs is ≈ 70 MB
    /// of CSV: longer logs are split or given as a recording, which is streamed).
    pub const DATA: u64 = 128 << 20;
}

/// Why an input file was not read.
#[derive(Debug, thiserror::Error)]
pub enum InputFileError {
    /// The OS refused (missing, no permission, an I/O error).
    #[error("{file}: cannot read {what}: {source}")]
    Io {
        /// The file.
        file: String,
        /// What it was to be.
        what: &'static str,
        /// The OS's error.
        #[source]
        source: std::io::Error,
    },
    /// Over its kind's cap.
    #[error("{file} is larger than the {} {} may be", cap_text(*.cap_bytes), a(what))]
    TooLarge {
        /// The file.
        file: String,
        /// What it was to be.
        what: &'static str,
        /// The cap, bytes.
        cap_bytes: u64,
    },
    /// A line over the line cap (input scripts).
    #[error("{file}:{line}: longer than the {} a line of {} may be", cap_text(*.cap_bytes), a(what))]
    LineTooLong {
        /// The file.
        file: String,
        /// What it was to be.
        what: &'static str,
        /// The line, 1-based.
        line: usize,
        /// The cap, bytes.
        cap_bytes: u64,
    },
    /// A directory.
    #[error("{file} is a directory, not {}", a(what))]
    Directory {
        /// The path.
        file: String,
        /// What it was to be.
        what: &'static str,
    },
    /// A pipe, FIFO or device that gave nothing at all (a FIFO nobody writes to).
    #[error(
        "{file}: nothing came from it (a pipe or FIFO without a writer?): not {}",
        a(what)
    )]
    Empty {
        /// The file.
        file: String,
        /// What it was to be.
        what: &'static str,
    },
    /// A pipe or FIFO whose writer stopped sending.
    #[error("{file}: nothing more came for {STALL_S} s (a pipe or FIFO whose writer stalled)")]
    Stalled {
        /// The file.
        file: String,
    },
    /// Not UTF-8.
    #[error("{file} is not UTF-8 text (byte {offset}): not {}", a(what))]
    NotText {
        /// The file.
        file: String,
        /// What it was to be.
        what: &'static str,
        /// The first byte that is not.
        offset: usize,
    },
}

impl InputFileError {
    /// What went wrong without the file's name, for errors that name the file themselves.
    pub fn reason(&self) -> String {
        match self {
            InputFileError::Io { what, source, .. } => format!("cannot read {what}: {source}"),
            InputFileError::TooLarge {
                what, cap_bytes, ..
            } => format!(
                "larger than the {} {} may be",
                cap_text(*cap_bytes),
                a(what)
            ),
            InputFileError::LineTooLong {
                what,
                line,
                cap_bytes,
                ..
            } => format!(
                "line {line} is longer than the {} a line of {} may be",
                cap_text(*cap_bytes),
                a(what)
            ),
            InputFileError::Directory { what, .. } => format!("a directory, not {}", a(what)),
            InputFileError::Empty { what, .. } => format!(
                "nothing came from it (a pipe or FIFO without a writer?): not {}",
                a(what)
            ),
            InputFileError::Stalled { .. } => {
                format!("nothing more came for {STALL_S} s (a pipe or FIFO whose writer stalled)")
            }
            InputFileError::NotText { what, offset, .. } => {
                format!("not UTF-8 text (byte {offset}): not {}", a(what))
            }
        }
    }
}

/// `what` with its article: "a vehicle file", "an input script".
fn a(what: &str) -> String {
    let vowel = what.starts_with(['a', 'e', 'i', 'o', 'u']);
    format!("{} {what}", if vowel { "an" } else { "a" })
}

/// A cap in words: "1 MiB", "4 KiB", "1 GiB".
pub fn cap_text(bytes: u64) -> String {
    match bytes {
        b if b >= 1 << 30 && b % (1 << 30) == 0 => format!("{} GiB", b >> 30),
        b if b >= 1 << 20 && b % (1 << 20) == 0 => format!("{} MiB", b >> 20),
        b if b >= 1 << 10 && b % (1 << 10) == 0 => format!("{} KiB", b >> 10),
        b => format!("{b} bytes"),
    }
}

/// An input file open for reading: never past its cap, never waiting without end.
#[derive(Debug)]
pub struct InputReader {
    file: std::fs::File,
    name: String,
    what: &'static str,
    cap_bytes: u64,
    read: u64,
    regular: bool,
}

impl InputReader {
    /// Opens `path` as a `what` of at most `cap_bytes` (a regular file, or a pipe, FIFO or
    /// device read like one; a pipe that gives nothing at all is an error).
    pub fn open(path: &Path, what: &'static str, cap_bytes: u64) -> Result<Self, InputFileError> {
        use std::os::unix::fs::OpenOptionsExt;
        let name = path.display().to_string();
        let io = |source| InputFileError::Io {
            file: name.clone(),
            what,
            source,
        };
        let meta = std::fs::metadata(path).map_err(io)?;
        if meta.is_dir() {
            return Err(InputFileError::Directory { file: name, what });
        }
        if meta.is_file() && meta.len() > cap_bytes {
            return Err(InputFileError::TooLarge {
                file: name,
                what,
                cap_bytes,
            });
        }
        // O_NONBLOCK: opening a FIFO does not wait for a writer (reads below wait, bounded).
        let file = std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(O_NONBLOCK)
            .open(path)
            .map_err(io)?;
        Ok(InputReader {
            file,
            name,
            what,
            cap_bytes,
            read: 0,
            regular: meta.is_file(),
        })
    }

    /// The file's name, as errors give it.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The error of going over the cap.
    fn too_large(&self) -> InputFileError {
        InputFileError::TooLarge {
            file: self.name.clone(),
            what: self.what,
            cap_bytes: self.cap_bytes,
        }
    }
}

/// `O_NONBLOCK` on Linux (x86-64, aarch64, arm, riscv: 0o4000).
const O_NONBLOCK: i32 = 0o4000;

impl Read for InputReader {
    /// Reads, waiting (in 5 ms naps, at most [`STALL_S`]) while a pipe has nothing yet; an
    /// error past the cap.
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.read > self.cap_bytes {
            return Err(std::io::Error::other(self.too_large()));
        }
        // One byte past the cap is allowed in, so that a file of exactly the cap is whole.
        let room = (self.cap_bytes + 1 - self.read).min(buf.len() as u64) as usize;
        let since = Instant::now();
        loop {
            match self.file.read(&mut buf[..room]) {
                Ok(0) if self.read == 0 && !self.regular && !buf.is_empty() => {
                    return Err(std::io::Error::other(InputFileError::Empty {
                        file: self.name.clone(),
                        what: self.what,
                    }));
                }
                Ok(n) => {
                    self.read += n as u64;
                    if self.read > self.cap_bytes {
                        return Err(std::io::Error::other(self.too_large()));
                    }
                    return Ok(n);
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    if since.elapsed().as_secs_f64() >= STALL_S {
                        return Err(std::io::Error::other(InputFileError::Stalled {
                            file: self.name.clone(),
                        }));
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(e) => return Err(e),
            }
        }
    }
}

/// The [`InputFileError`] a read error carries, or the OS error as one.
fn classify(e: std::io::Error, name: &str, what: &'static str) -> InputFileError {
    let e = match e.downcast::<InputFileError>() {
        Ok(ours) => return ours,
        Err(e) => e,
    };
    if e.raw_os_error() == Some(EISDIR) {
        return InputFileError::Directory {
            file: name.to_owned(),
            what,
        };
    }
    InputFileError::Io {
        file: name.to_owned(),
        what,
        source: e,
    }
}

/// `EISDIR` on Linux.
const EISDIR: i32 = 21;

/// The whole of `path`, a `what` of at most `cap_bytes`.
pub fn read_bytes(
    path: &Path,
    what: &'static str,
    cap_bytes: u64,
) -> Result<Vec<u8>, InputFileError> {
    let mut r = InputReader::open(path, what, cap_bytes)?;
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes)
        .map_err(|e| classify(e, &path.display().to_string(), what))?;
    Ok(bytes)
}

/// The whole of `path` as text, a `what` of at most `cap_bytes`.
pub fn read_text(
    path: &Path,
    what: &'static str,
    cap_bytes: u64,
) -> Result<String, InputFileError> {
    let bytes = read_bytes(path, what, cap_bytes)?;
    String::from_utf8(bytes).map_err(|e| InputFileError::NotText {
        file: path.display().to_string(),
        what,
        offset: e.utf8_error().valid_up_to(),
    })
}

/// Reads `path` a line at a time (a `what` of at most `cap_bytes`, each line at most
/// `line_cap` bytes), giving `each(line_number, line)` every line without its end; stops at the
/// first error `each` returns.
pub fn for_each_line<E: From<InputFileError>>(
    path: &Path,
    what: &'static str,
    (cap_bytes, line_cap): (u64, u64),
    mut each: impl FnMut(usize, &str) -> Result<(), E>,
) -> Result<(), E> {
    let r = InputReader::open(path, what, cap_bytes)?;
    let name = r.name().to_owned();
    let mut reader = std::io::BufReader::new(r);
    let mut buf = Vec::new();
    let mut line = 0;
    loop {
        buf.clear();
        line += 1;
        let n = (&mut reader)
            .take(line_cap + 1)
            .read_until(b'\n', &mut buf)
            .map_err(|e| classify(e, &name, what))?;
        if n == 0 {
            return Ok(());
        }
        if buf.last() == Some(&b'\n') {
            buf.pop();
        } else if n as u64 > line_cap {
            return Err(InputFileError::LineTooLong {
                file: name,
                what,
                line,
                cap_bytes: line_cap,
            }
            .into());
        }
        let text = std::str::from_utf8(&buf).map_err(|e| InputFileError::NotText {
            file: format!("{name}:{line}"),
            what,
            offset: e.valid_up_to(),
        })?;
        each(line, text.trim_end_matches('\r'))?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("tether-input-file-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    #[test]
    fn a_file_within_its_cap_reads_whole_and_one_over_is_refused_with_the_cap() {
        let p = temp("cap.toml");
        std::fs::write(&p, "a".repeat(1024)).unwrap();
        assert_eq!(read_text(&p, "vehicle file", 1024).unwrap().len(), 1024);
        let e = read_text(&p, "vehicle file", 1023).unwrap_err();
        assert!(matches!(
            e,
            InputFileError::TooLarge {
                cap_bytes: 1023,
                ..
            }
        ));
        assert!(
            e.to_string()
                .contains("larger than the 1023 bytes a vehicle file may be")
        );
    }

    #[test]
    fn dev_zero_stops_at_the_cap() {
        let t = Instant::now();
        let e = read_text(Path::new("/dev/zero"), "mission file", cap::CONFIG).unwrap_err();
        assert!(matches!(e, InputFileError::TooLarge { .. }), "{e}");
        assert_eq!(
            e.to_string(),
            "/dev/zero is larger than the 1 MiB a mission file may be"
        );
        assert!(t.elapsed() < Duration::from_secs(1));
    }

    #[test]
    fn a_sparse_gigabyte_is_refused_before_reading() {
        let p = temp("big.toml");
        let f = std::fs::File::create(&p).unwrap();
        f.set_len(1 << 30).unwrap();
        let t = Instant::now();
        let e = read_text(&p, "vehicle file", cap::CONFIG).unwrap_err();
        assert!(matches!(e, InputFileError::TooLarge { .. }));
        assert!(t.elapsed() < Duration::from_millis(100));
        std::fs::remove_file(&p).unwrap();
    }

    #[test]
    fn a_directory_and_a_missing_file_are_named() {
        let d = std::env::temp_dir();
        let e = read_text(&d, "sensors file", cap::CONFIG).unwrap_err();
        assert!(
            e.to_string()
                .ends_with("is a directory, not a sensors file"),
            "{e}"
        );
        let e = read_text(Path::new("/no/such/file.toml"), "cable file", cap::CONFIG).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("/no/such/file.toml: cannot read cable file"),
            "{e}"
        );
    }

    #[test]
    fn a_fifo_without_a_writer_is_refused_at_once() {
        let p = temp("fifo");
        let _ = std::fs::remove_file(&p);
        let ok = std::process::Command::new("mkfifo")
            .arg(&p)
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            eprintln!("skipped: mkfifo unavailable");
            return;
        }
        let t = Instant::now();
        let e = read_text(&p, "mission file", cap::CONFIG).unwrap_err();
        assert!(matches!(e, InputFileError::Empty { .. }), "{e}");
        assert!(e.to_string().contains("nothing came from it"), "{e}");
        assert!(t.elapsed() < Duration::from_secs(1));
        std::fs::remove_file(&p).unwrap();
    }

    #[test]
    fn binary_bytes_are_not_text() {
        let p = temp("bin.toml");
        std::fs::write(&p, b"ok\n\xff\xfe").unwrap();
        let e = read_text(&p, "mapping file", cap::CONFIG).unwrap_err();
        assert!(
            matches!(e, InputFileError::NotText { offset: 3, .. }),
            "{e}"
        );
    }

    #[test]
    fn lines_come_one_at_a_time_and_a_line_over_its_cap_is_named() {
        let p = temp("script.jsonl");
        std::fs::write(&p, "one\r\ntwo\n\nthree").unwrap();
        let mut got = Vec::new();
        for_each_line::<InputFileError>(&p, "input script", (1 << 20, 16), |n, l| {
            got.push((n, l.to_owned()));
            Ok(())
        })
        .unwrap();
        assert_eq!(
            got,
            [
                (1, "one".to_owned()),
                (2, "two".to_owned()),
                (3, String::new()),
                (4, "three".to_owned())
            ]
        );
        let e = for_each_line::<InputFileError>(
            Path::new("/dev/zero"),
            "input script",
            (cap::SCRIPT, cap::SCRIPT_LINE),
            |_, _| Ok(()),
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "/dev/zero:1: longer than the 64 KiB a line of an input script may be"
        );
    }

    #[test]
    fn caps_read_in_words() {
        assert_eq!(cap_text(1 << 20), "1 MiB");
        assert_eq!(cap_text(256 << 20), "256 MiB");
        assert_eq!(cap_text(4 << 10), "4 KiB");
        assert_eq!(cap_text(1 << 30), "1 GiB");
        assert_eq!(cap_text(1000), "1000 bytes");
    }
}

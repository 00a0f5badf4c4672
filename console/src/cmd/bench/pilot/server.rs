//! `--rerun serve`: a `rerun --serve-grpc` of the bench's own (rerun-sdk's viewer server from
//! PATH) on a free loopback port, in its own process group, stopped with the bench.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};

/// A running `rerun --serve-grpc`; dropping it stops the whole process group.
#[derive(Debug)]
pub struct ViewerServer {
    child: Child,
    /// Where the console streams to.
    pub url: String,
}

impl ViewerServer {
    /// Starts it and waits (up to 30 s) until it accepts connections.
    pub fn start() -> anyhow::Result<ViewerServer> {
        use std::os::unix::process::CommandExt;
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .context("finding a free port for the viewer server")?
            .port();
        let child = Command::new("rerun")
            .args(["--serve-grpc", "--bind", "127.0.0.1", "--port", &port.to_string()])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .process_group(0)
            .spawn()
            .context(
                "--rerun serve: starting `rerun --serve-grpc` (install: pip install rerun-sdk==0.36.3)",
            )?;
        let mut server = ViewerServer {
            child,
            url: format!("rerun+http://127.0.0.1:{port}/proxy"),
        };
        let deadline = Instant::now() + Duration::from_secs(30);
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            if let Some(st) = server.child.try_wait().context("watching rerun")? {
                bail!("--rerun serve: `rerun --serve-grpc` exited ({st}) before listening");
            }
            if Instant::now() >= deadline {
                bail!("--rerun serve: `rerun --serve-grpc` not listening on {port} after 30 s");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        Ok(server)
    }
}

impl Drop for ViewerServer {
    #[allow(unsafe_code)]
    fn drop(&mut self) {
        let pgid = self.child.id() as i32;
        // SAFETY: kill(2) on the process group we created; no memory is touched.
        unsafe {
            libc::kill(-pgid, libc::SIGTERM);
        }
        let deadline = Instant::now() + Duration::from_secs(3);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        // SAFETY: as above.
        unsafe {
            libc::kill(-pgid, libc::SIGKILL);
        }
        // Reaped so no zombie is left; its status does not matter any more.
        self.child.wait().ok();
    }
}

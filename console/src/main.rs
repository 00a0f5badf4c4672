//! `tether`: topside console and autopilot for the BlueROV2 Heavy.

fn main() -> std::process::ExitCode {
    tether_console::cli::main()
}

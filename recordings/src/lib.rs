//! Rerun recordings: the entity layout (one module of constants), the logging sink (live viewer
//! or `.rrd`, never blocking the control tick) and reading `.rrd` files back for review.
//! Built by issue #4; this skeleton fixes the crate's place (`plant` + `autopilot` ←
//! `recordings` ← `console`).

pub use tether_autopilot as autopilot;

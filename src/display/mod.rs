//! The progressive display: the render cache and the session that feeds it.
//!
//! - [`session`]: the solver thread -> snapshot slot -> display pool -> render cache loop
//!   that `stream` and `view` share, and a converged solution for probes and benches.
//! - [`pacer`]: fits each frame's samples to a frame-time target.
//! - [`stats`]: the crate's quantile helper, the frame-time and latency summary, the
//!   per-frame records as files.
//! - [`cache`]: the Render Cache of Walter et al., a cloud of shaded points reprojected into
//!   each frame, with the requests for new samples chosen by priority.
//!
//! The display knows the solver only through the snapshots it is given and the solver
//! thread's news of them.

pub mod cache;
pub mod pacer;
pub mod session;
pub mod stats;

pub use session::{
    cores, run, run_from, Converged, Display, DisplayOptions, FrameRecord, SessionError, Source,
};

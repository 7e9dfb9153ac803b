//! Hierarchical radiosity with clustering (HRC): the diffuse solver and its snapshots.
//!
//! The paper's §3.1 (Granier, Drettakis & Walter 2000), after Hanrahan et al. 1991 (links,
//! BFA refinement, multigridding), Sillion 1995 (isotropic clusters) and Haines & Wallace
//! (shaft culling):
//!
//! - [`hierarchy`]: clusters over whole objects, (u, v) elements below, in one arena;
//! - [`transfer`]: the oracle's estimate, the accurate form factor, visibility by rays
//!   against a blocker list;
//! - [`formfactor`]: the exact point-to-polygon form factor and closed-form references;
//! - [`shaft`]: the shaft between two boxes;
//! - [`links`]: links and their blocker lists;
//! - [`particles`]: particles along links to non-diffuse receivers (the paper's §3.2);
//! - [`solver`]: refine, gather, particles, placement, push-pull, statistics;
//! - [`snapshot`]: the immutable solution a display thread reads;
//! - [`reconstruct`]: the snapshot's display grids, the smooth radiance the final render shows.
//!
//! Data flow: a [`Scene`](crate::scene::Scene) goes in; [`Snapshot`]s come out. Nothing here
//! knows of cameras or pixels.

pub mod formfactor;
pub mod hierarchy;
pub mod links;
pub mod particles;
pub mod reconstruct;
pub mod shaft;
pub mod snapshot;
pub mod solver;
pub mod transfer;

pub use hierarchy::{Hierarchy, NodeId};
pub use snapshot::{Snapshot, SnapshotSlot};
pub use solver::{DirectLight, Named, Quality, SolveStats, Solver, SolverParams};

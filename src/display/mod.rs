//! The progressive display: the render cache and, around it, the session that feeds it.
//!
//! [`cache`] is the Render Cache of Walter et al.: a cloud of shaded points reprojected into
//! each frame, with the requests for new samples chosen by priority. It knows the solver only
//! through the snapshots it is given.

pub mod cache;

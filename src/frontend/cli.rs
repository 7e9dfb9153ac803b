//! Command-line syntax.
use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// radcast: global illumination including caustics, shown while you walk through a scene.
#[derive(Parser, Debug)]
#[command(name = "radcast", version, about)]
pub struct Cli {
    /// Worker threads for parallel work (default: all cores).
    #[arg(long, global = true)]
    pub threads: Option<usize>,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Print what a scene holds: primitives by shape, materials, emitters, bounds.
    Info {
        /// Scene file (.toml or .mgf).
        scene: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Render the ground truth with the reference path tracer.
    Reference {
        /// Scene file (.toml or .mgf).
        scene: PathBuf,
        /// Samples per pixel.
        #[arg(long, default_value_t = 64)]
        spp: u32,
        /// Output image (.exr linear, .png sRGB).
        #[arg(short, long)]
        output: PathBuf,
        /// Random seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Image width (default: the scene camera's).
        #[arg(long)]
        width: Option<u32>,
        /// Image height (default: the scene camera's).
        #[arg(long)]
        height: Option<u32>,
        /// Exposure multiplier for PNG output (default: the scene camera's `exposure`).
        #[arg(long)]
        exposure: Option<f32>,
        /// Write the render statistics (paths, rays, throughput) as JSON.
        #[arg(long)]
        stats: Option<PathBuf>,
    },
    /// Compare a test image against a reference: RMSE, relMSE, mean ratio per channel.
    Compare {
        /// Reference image (.exr or .png).
        reference: PathBuf,
        /// Test image (.exr or .png).
        test: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

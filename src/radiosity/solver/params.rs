//! The solver's settings: [`SolverParams`], the named [`Quality`] presets and the ladder of
//! settings between them that `bench-error` walks.
//!
//! Invariants: a preset is a rung of the ladder (draft, default and high are rungs 1, 3 and
//! 5), so the presets and the ladder cannot drift apart; every threshold is relative (to the
//! total emitted power, or the minimum area to the scene's surface area), so a preset means
//! the same on any scene scale.

use crate::radiosity::transfer::Quadrature;
use crate::scene::Scene;
use serde::Serialize;

/// The solver's settings. `eps` is relative: the absolute BFA threshold is
/// `eps * total emitted power`, so presets mean the same on any scene scale.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct SolverParams {
    /// BFA threshold as a fraction of the total emitted power.
    pub eps: f32,
    /// Minimum element area (m^2, absolute) where light varies smoothly; a receiver crossed
    /// by a shadow may go below it, down to a floor its blockers set (see `shadow`).
    pub min_area: f32,
    /// The global floor (m^2, absolute): no element is split below it, whatever crosses
    /// it. A guard against runaway memory, not an accuracy setting; the statistics count
    /// the links it stopped.
    pub guard_area: f32,
    /// Quadrature of the accurate form factor.
    #[serde(skip)]
    pub quadrature: Quadrature,
    /// Visibility rays of a partially visible link's first batch.
    pub visibility_rays: u32,
    /// The most visibility rays a link casts over all its batches.
    pub visibility_max_rays: u32,
    /// The relative error of a receiver's irradiance that its links' visibility rays may
    /// leave (1 sigma): batches are added to a link until its share of it is met.
    pub visibility_tolerance: f32,
    /// Convergence: stop when the largest change of a leaf radiosity in an iteration is below
    /// this fraction of the largest leaf radiosity.
    pub tolerance: f32,
    /// Iteration cap.
    pub max_iterations: u32,
    /// Multigridding: solve first at `eps * 4^levels`, dividing by 4 per level.
    pub multigrid_levels: u32,
    /// Threshold of the criteria beyond BFA, as a fraction of the BFA threshold: a link is
    /// split where a linear push would misplace more light than this, or where a cluster end
    /// of a partly blocked link carries more. Stricter than BFA because misplaced light adds
    /// up over the many links of a receiver's ancestors, all just under the threshold, near
    /// the same edges.
    pub misfit: f32,
    /// Threshold of splitting a receiver below `min_area` where a shadow crosses it (a
    /// partly blocked link whose receiver points disagree), as a fraction of the BFA
    /// threshold, compared with the source radiosity times the link's misfit.
    pub shadow: f32,
    /// Power per particle (`phi_ct`) as a fraction of the total emitted power.
    pub phi_ct: f32,
    /// Particles a link accumulates over iterations, in units of its current `n_RS`.
    pub particle_passes: u32,
    /// Placement also pushes particles down where they land unevenly on an element's
    /// children beyond noise, not only where the spread-factor rule (eq. 1) finds them
    /// concentrated.
    pub uneven_split: bool,
    /// Extra smoothing passes of the snapshots' display grids.
    pub smoothing: u32,
    /// Seed of the visibility rays and particles.
    pub seed: u64,
    /// Where the emitters' direct light is computed: in the radiosity, or by the final
    /// renderers with shadow rays (then the snapshots also carry the reflected light without
    /// it, see [`DirectLight`]).
    pub direct: DirectLight,
    /// Bytes the solver may hold in nodes, links and particles (half each); past it the
    /// solution coarsens with a warning instead of growing (see `budget`). The presets use
    /// [`default_memory_limit`](super::default_memory_limit).
    pub memory_limit: u64,
}

/// A setting chosen by name (the presets, the direct-light choice): the command line lists
/// [`Named::CHOICES`] and parses a name back; `Display` prints the name.
pub trait Named: Copy + 'static {
    /// Every choice, in the order the command line lists them.
    const CHOICES: &'static [Self];
    /// What a choice is, for the error message ("quality", ...).
    const WHAT: &'static str;
    /// The choice's name, as it is parsed and printed.
    fn name(self) -> &'static str;

    /// The choice named `s`; the error lists the names.
    fn from_name(s: &str) -> Result<Self, String> {
        Self::CHOICES
            .iter()
            .copied()
            .find(|q| q.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Self::CHOICES.iter().map(|q| q.name()).collect();
                format!("unknown {} {s:?}: one of {}", Self::WHAT, names.join(", "))
            })
    }
}

/// `Display` and `FromStr` of a [`Named`] type, by its names.
macro_rules! named_text {
    ($t:ty) => {
        impl std::fmt::Display for $t {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(Named::name(*self))
            }
        }

        impl std::str::FromStr for $t {
            type Err = String;

            fn from_str(s: &str) -> Result<Self, String> {
                <$t as Named>::from_name(s)
            }
        }
    };
}

/// Where the direct light of the emitters (one bounce, emitter to diffuse surface) is
/// computed.
///
/// The hierarchy represents light at the size of its elements: a small object's shadow, a
/// contact shadow or the edge of a wall is as sharp as the elements there, and an element
/// that straddles a wall takes light from both sides. Direct light from small emitters is
/// what those errors are made of, and a shadow ray per eye sample computes it exactly at
/// each pixel. Emitters that cover much of the scene (a glowing ceiling, a furnace) light
/// smoothly and are sampled poorly by shadow rays; there the radiosity is better.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DirectLight {
    /// [`DirectLight::Render`] when the emitters' total area is at most
    /// [`SMALL_EMITTERS`] of the scene's surface area, else [`DirectLight::Radiosity`].
    #[default]
    Auto,
    /// All light in the radiosity (the paper's method).
    Radiosity,
    /// The final renderers sample the emitters; the snapshots carry the rest.
    Render,
}

/// The share of the scene's surface area the emitters may cover for
/// [`DirectLight::Auto`] to sample them at render time.
pub const SMALL_EMITTERS: f64 = 0.05;

impl DirectLight {
    /// Every choice, as the command line lists them.
    pub const ALL: [DirectLight; 3] = [
        DirectLight::Auto,
        DirectLight::Radiosity,
        DirectLight::Render,
    ];

    /// The choice's name, as it is parsed and printed.
    pub const fn name(self) -> &'static str {
        match self {
            DirectLight::Auto => "auto",
            DirectLight::Radiosity => "radiosity",
            DirectLight::Render => "render",
        }
    }

    /// True when the renderers sample the emitters of `scene` themselves. A scene without
    /// emitters has no direct light to sample.
    pub fn at_render(self, scene: &Scene) -> bool {
        let (mut emit, mut total) = (0.0f64, 0.0f64);
        for o in &scene.objects {
            let a = o.shape.area() as f64;
            total += a;
            if scene.materials[o.material.0 as usize].is_emissive() {
                emit += a;
            }
        }
        match self {
            _ if emit <= 0.0 => false,
            DirectLight::Radiosity => false,
            DirectLight::Render => true,
            DirectLight::Auto => emit <= SMALL_EMITTERS * total,
        }
    }
}

impl Named for DirectLight {
    const CHOICES: &'static [Self] = &DirectLight::ALL;
    const WHAT: &'static str = "direct-light choice";
    fn name(self) -> &'static str {
        DirectLight::name(self)
    }
}
named_text!(DirectLight);

/// Named settings. Parsed from and printed as their lowercase names (`draft`, `default`,
/// `high`), which the command line and the statistics files use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Quality {
    /// Fast preview.
    Draft,
    /// The balance the benchmarks target.
    Default,
    /// Slow and fine.
    High,
}

impl Quality {
    /// Every preset, coarse to fine.
    pub const ALL: [Quality; 3] = [Quality::Draft, Quality::Default, Quality::High];

    /// The preset's name, as it is parsed and printed.
    pub const fn name(self) -> &'static str {
        match self {
            Quality::Draft => "draft",
            Quality::Default => "default",
            Quality::High => "high",
        }
    }

    /// The preset's rung of the ladder ([`Quality::ladder`]).
    pub const fn rung(self) -> usize {
        match self {
            Quality::Draft => 1,
            Quality::Default => 3,
            Quality::High => 5,
        }
    }

    /// The settings of a preset for a scene (the minimum area scales with the scene's
    /// total surface area).
    pub fn params(self, scene: &Scene) -> SolverParams {
        ladder_params(scene, LADDER[self.rung()])
    }

    /// The quality ladder of `bench-error`, coarse to fine: the three presets (rungs 1, 3
    /// and 5) and the settings between and below them, named.
    pub fn ladder(scene: &Scene) -> Vec<(String, SolverParams)> {
        LADDER
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let name = Quality::ALL
                    .iter()
                    .find(|q| q.rung() == i)
                    .map_or_else(|| format!("rung {i}"), |q| q.name().to_string());
                (name, ladder_params(scene, *r))
            })
            .collect()
    }
}

impl Named for Quality {
    const CHOICES: &'static [Self] = &Quality::ALL;
    const WHAT: &'static str = "quality";
    fn name(self) -> &'static str {
        Quality::name(self)
    }
}
named_text!(Quality);

/// One rung of the quality ladder: eps, minimum area as a fraction of the scene's surface
/// area, quadrature points per axis, visibility rays, phi_ct.
type Rung = (f32, f64, usize, u32, f32);

/// The ladder, coarse to fine; rungs 1, 3 and 5 are the presets. Rung 6, above `high`, is
/// for when time is worth more error than `high` buys (a final frame, a long walk).
const LADDER: [Rung; 7] = [
    (8e-3, 8e-3, 2, 4, 4e-5),
    (2e-3, 2e-3, 2, 4, 1e-5),
    (1e-3, 1e-3, 3, 8, 5e-6),
    (4e-4, 4e-4, 3, 8, 2e-6),
    (2e-4, 2e-4, 4, 16, 1e-6),
    (1e-4, 1e-4, 4, 16, 5e-7),
    (4e-5, 4e-5, 4, 32, 2e-7),
];

fn ladder_params(scene: &Scene, (eps, area_frac, k, rays, phi_ct): Rung) -> SolverParams {
    let total: f64 = scene.objects.iter().map(|o| o.shape.area() as f64).sum();
    SolverParams {
        eps,
        min_area: (total * area_frac) as f32,
        guard_area: (total * area_frac / GUARD_DIVISOR) as f32,
        quadrature: Quadrature {
            element: k,
            cluster: 2,
        },
        visibility_rays: rays,
        visibility_max_rays: rays * VISIBILITY_MAX_FACTOR,
        visibility_tolerance: VISIBILITY_TOLERANCE,
        tolerance: 1e-3,
        max_iterations: 100,
        multigrid_levels: 2,
        misfit: MISFIT_FACTOR,
        shadow: SHADOW_FACTOR,
        phi_ct,
        particle_passes: PARTICLE_PASSES,
        uneven_split: true,
        smoothing: 0,
        seed: 1,
        direct: DirectLight::Auto,
        memory_limit: super::default_memory_limit(),
    }
}

/// The guard floor is the preset's minimum area divided by this (an eighth of its edge).
const GUARD_DIVISOR: f64 = 64.0;

/// The presets' most visibility rays a link, in units of the first batch.
const VISIBILITY_MAX_FACTOR: u32 = 16;

/// The presets' visibility tolerance (see [`SolverParams::visibility_tolerance`]).
const VISIBILITY_TOLERANCE: f32 = 0.01;

/// The presets' shadow threshold (see [`SolverParams::shadow`]).
const SHADOW_FACTOR: f32 = 0.3;

/// The presets' misfit threshold (see [`SolverParams::misfit`]).
const MISFIT_FACTOR: f32 = 0.01;

/// The presets' particle passes (see [`SolverParams::particle_passes`]).
const PARTICLE_PASSES: u32 = 4;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_read_back_from_their_names_and_name_their_rungs() {
        for q in Quality::ALL {
            assert_eq!(q.name().parse::<Quality>(), Ok(q));
            assert_eq!(q.to_string(), q.name());
        }
        let e = "hgh".parse::<Quality>().unwrap_err();
        assert!(e.contains("draft, default, high"), "{e}");
        let scene = crate::scene::fixtures::furnace_sphere(1.0, 0.5, 8);
        let names: Vec<String> = Quality::ladder(&scene)
            .into_iter()
            .map(|(n, _)| n)
            .collect();
        assert_eq!(
            names,
            ["rung 0", "draft", "rung 2", "default", "rung 4", "high", "rung 6"]
        );
    }
}

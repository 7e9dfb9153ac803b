//! Light transfer between two nodes: the oracle's cheap estimate, the accurate form factor,
//! and visibility against a blocker list.
//!
//! Conventions. A link gathers at its receiver R from its source S. Its form factor is the
//! 2x2 matrix `ff[rs][ss]`: the irradiance R's side `rs` receives per unit radiosity of S's
//! side `ss`, so that `I_R[rs] = sum_ss ff[rs][ss] * B_S[ss]` (side 0 is the front). Clusters
//! have one isotropic side, index 0. Point pairs pick their sides by the signs of the cosines
//! (a receiver point sees the source through its front when the source lies in front of it).
//!
//! Cluster ends follow Sillion 1995: the end's measure is its [`Node::cluster_area`] (4 k V)
//! spread over its box, with factor 1 in place of the cosine and a scale factor 1/4 (the mean
//! projected area of randomly oriented surfaces is a quarter of their area).
//!
//! Spheres are closed: seen from a box entirely outside the ball only their front exists,
//! from a box entirely inside only their back; otherwise both, and the sphere may hide part of
//! itself, so it joins the blocker list. Open curved shapes (cylinder, cone) may always hide
//! part of themselves (the inside of a tube), so they are their own blockers.

use super::formfactor;
use super::hierarchy::{Hierarchy, Kind, Node, NodeId};
use crate::geometry::{offset_origin, Aabb, Ray, Shape};
use crate::sampling::Rng;
use crate::scene::Scene;
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// Sillion's scale factor at a cluster end.
pub const CLUSTER_SCALE: f32 = 0.25;

/// One quadrature point of a link end.
#[derive(Clone, Copy, Debug)]
pub struct EndPoint {
    /// Position.
    pub p: Vec3,
    /// Front normal; zero for a cluster point.
    pub n: Vec3,
    /// Error bound of `p` (for ray offsets).
    pub err: f32,
    /// Measure carried by the point (area, or cluster area share).
    pub w: f32,
    /// Surface parameters (zero for a cluster point).
    pub uv: Vec2,
}

/// What one end of a link may use: which of its sides exist for this link, and whether its
/// own object can hide part of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EndPolicy {
    /// Sides taking part (front, back). A cluster uses side 0 only.
    pub sides: [bool; 2],
    /// The end's own object belongs on the blocker list.
    pub self_blocker: bool,
}

/// The policy of end `id` towards the link's other end `other_id`.
pub fn end_policy(scene: &Scene, h: &Hierarchy, id: NodeId, other_id: NodeId) -> EndPolicy {
    let node = h.node(id);
    let Kind::Element { object, .. } = node.kind else {
        return EndPolicy {
            sides: [true, false],
            self_blocker: false,
        };
    };
    let other_node = h.node(other_id);
    let other = &other_node.bounds;
    let other_is_cluster = other_node.is_cluster();
    match &scene.objects[object.0 as usize].shape {
        // Two parts of one sphere see each other only through its inside, all of it.
        Shape::Sphere(_) if h.object_of(other_id) == Some(object) => EndPolicy {
            sides: [false, true],
            self_blocker: false,
        },
        Shape::Sphere(s) => {
            let (c, r) = (s.center(), s.radius());
            let nearest = c.clamp(other.min, other.max);
            let far = Vec3::select((c - other.min).cmpgt(other.max - c), other.min, other.max);
            // A little slack so that a box touching the sphere counts as straddling.
            let slack = 1e-5 * (r + c.abs().max_element());
            if other_is_cluster {
                // A cluster's points fill its box, which may overlap the ball while its
                // contents do not: side by the box centre, never self-occlusion.
                let inside = (other.center() - c).length() < r;
                return EndPolicy {
                    sides: [!inside, inside],
                    self_blocker: false,
                };
            }
            if (nearest - c).length() > r + slack {
                EndPolicy {
                    sides: [true, false],
                    self_blocker: false,
                }
            } else if (far - c).length() < r - slack {
                EndPolicy {
                    sides: [false, true],
                    self_blocker: false,
                }
            } else {
                EndPolicy {
                    sides: [true, true],
                    self_blocker: true,
                }
            }
        }
        Shape::Cylinder(_) | Shape::Cone(_) => EndPolicy {
            sides: [true, true],
            self_blocker: true,
        },
        _ => EndPolicy {
            sides: [true, true],
            self_blocker: false,
        },
    }
}

/// Quadrature points of a node: a `k x k` stratified grid (cell centres, uniform by area) on
/// an element, a `k x k x k` grid of cell centres in a cluster's box.
pub fn end_points(scene: &Scene, node: &Node, k: usize, out: &mut Vec<EndPoint>) {
    out.clear();
    let k = k.max(1);
    match node.kind {
        Kind::Element { object, rect } => {
            let shape = &scene.objects[object.0 as usize].shape;
            let w = node.area / (k * k) as f32;
            for j in 0..k {
                for i in 0..k {
                    let u = Vec2::new((i as f32 + 0.5) / k as f32, (j as f32 + 0.5) / k as f32);
                    let sp = shape.sample_uv_rect(rect[0], rect[1], rect[2], rect[3], u);
                    out.push(EndPoint {
                        p: sp.point,
                        n: sp.normal,
                        err: sp.error,
                        w,
                        uv: sp.uv,
                    });
                }
            }
        }
        Kind::Cluster => {
            let w = node.cluster_area / (k * k * k) as f32;
            let (lo, ext) = (node.bounds.min, node.bounds.extent());
            for l in 0..k {
                for j in 0..k {
                    for i in 0..k {
                        let f =
                            Vec3::new(i as f32 + 0.5, j as f32 + 0.5, l as f32 + 0.5) / k as f32;
                        out.push(EndPoint {
                            p: lo + ext * f,
                            n: Vec3::ZERO,
                            err: 0.0,
                            w,
                            uv: Vec2::ZERO,
                        });
                    }
                }
            }
        }
    }
}

/// The point of a node at uniform coordinates `u` in `[0,1)^3`: `u.xy` through the element's
/// area-uniform map, or `u` scaled to a cluster's box.
pub fn point_at(scene: &Scene, node: &Node, u: Vec3) -> EndPoint {
    match node.kind {
        Kind::Element { object, rect } => {
            let shape = &scene.objects[object.0 as usize].shape;
            let sp = shape.sample_uv_rect(rect[0], rect[1], rect[2], rect[3], u.truncate());
            EndPoint {
                p: sp.point,
                n: sp.normal,
                err: sp.error,
                w: node.area,
                uv: sp.uv,
            }
        }
        Kind::Cluster => EndPoint {
            p: node.bounds.min + node.bounds.extent() * u,
            n: Vec3::ZERO,
            err: 0.0,
            w: node.cluster_area,
            uv: Vec2::ZERO,
        },
    }
}

/// The cosine factor of a point towards unit direction `d` (pointing away from it) and the
/// side it uses: `(|cos|, side)` for a surface point, `(1/4, 0)` for a cluster point. The
/// factor is 0 when the side is masked off.
#[inline]
fn cos_factor(e: &EndPoint, d: Vec3, sides: [bool; 2]) -> (f32, usize) {
    if e.n == Vec3::ZERO {
        return (CLUSTER_SCALE, 0);
    }
    let c = e.n.dot(d);
    let side = (c < 0.0) as usize;
    if sides[side] {
        (c.abs(), side)
    } else {
        (0.0, side)
    }
}

/// The vertices of a planar polygonal element (quad or polygon piece), or `None` when the
/// element is curved or has curved edges (disc).
fn polygon_of(scene: &Scene, node: &Node) -> Option<[Vec3; 4]> {
    let Kind::Element { object, rect } = node.kind else {
        return None;
    };
    let shape = &scene.objects[object.0 as usize].shape;
    match shape {
        // Iso-parameter lines of a parallelogram and of a planar bilinear patch are straight,
        // so a (u, v) rectangle is the quadrilateral of its corners.
        Shape::Quad(_) | Shape::Polygon(_) => {
            let [u0, u1, v0, v1] = rect;
            let p = |u: f32, v: f32| shape.at_uv(Vec2::new(u, v)).point;
            Some([p(u0, v0), p(u1, v0), p(u1, v1), p(u0, v1)])
        }
        _ => None,
    }
}

/// Settings of the accurate form factor.
#[derive(Clone, Copy, Debug)]
pub struct Quadrature {
    /// Points per axis on an element end (`k x k`).
    pub element: usize,
    /// Points per axis in a cluster end (`k^3`).
    pub cluster: usize,
}

/// The accurate unoccluded form factor of a link and how it varies over the receiver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FormFactor {
    /// The matrix `[receiver side][source side]`, averaged over the receiver.
    pub ff: [[f32; 2]; 2],
    /// Least-squares slope of the point form factor (all sides summed) across the receiver's
    /// (u, v) rectangle, per unit of the rectangle's normalised coordinates (each running
    /// over `[-1/2, 1/2]`). Zero for a cluster receiver, whose irradiance is isotropic.
    pub grad: [f32; 2],
    /// Largest distance of a point form factor from the fitted linear function, at the
    /// quadrature points and, on a curved receiver, at its edges: what a linear push would
    /// misplace. Zero for a cluster receiver.
    pub misfit: f32,
    /// Kernel-weighted mean of the unit directions from receiver points to source points
    /// (length at most 1): the first moment cluster ends need (see the solver).
    pub mean_dir: Vec3,
    /// Visible fraction of the form factor (1 without blockers).
    pub visibility: f32,
    /// Standard error of the visible `F A` (receiver area times form factor) that the
    /// visibility rays left (0 without blockers).
    pub vis_err: f32,
    /// The unoccluded `F A` the visibility rays' tolerance was measured against.
    pub vis_fa: f32,
    /// The receiver points disagree: some see much more of the source than others (a
    /// shadow boundary or a blocker crosses the receiver).
    pub vis_varies: bool,
    /// Visibility rays cast.
    pub rays: u32,
}

/// Visibility settings of one link: its blockers, the rays per receiver point, the random
/// numbers, and when to stop adding rays.
///
/// Rays are cast in batches: a first batch of `rays_per_point` rays from every receiver
/// point, then batches that double each point's count while the standard error of the
/// link's visible transfer (`F A`, area units) exceeds its tolerance, up to
/// `max_rays_per_point`. A link whose points all agree stops after the first batch; a link
/// half in shadow and carrying much light gets the most rays.
pub struct LinkVisibility<'a> {
    /// Nodes that may block the link (never empty: an empty list needs no rays).
    pub blockers: &'a [NodeId],
    /// Rays from each receiver quadrature point in the first batch.
    pub rays_per_point: u32,
    /// The most rays a receiver point casts over all batches.
    pub max_rays_per_point: u32,
    /// When to stop adding rays: once the standard error of the visible `F A` (the
    /// receiver area times its form factor) is at most `sqrt(tolerance * F A)`, with the
    /// unoccluded `F A` (see the solver's refinement for why a square root); infinite: one
    /// batch.
    pub tolerance: f32,
    /// Seeded per link.
    pub rng: Rng,
    /// Side of the stratification grid over the source (set by [`form_factor`]).
    pub grid: usize,
    /// The grid's cells in a random order, one per visibility sample.
    pub cells: Vec<u32>,
}

impl<'a> LinkVisibility<'a> {
    /// Visibility of a link against `blockers`, `rays_per_point` rays per receiver point,
    /// random numbers from `rng`, one batch (see [`LinkVisibility::adaptive`]).
    pub fn new(blockers: &'a [NodeId], rays_per_point: u32, rng: Rng) -> Self {
        LinkVisibility {
            blockers,
            rays_per_point,
            max_rays_per_point: rays_per_point,
            tolerance: f32::INFINITY,
            rng,
            grid: 1,
            cells: Vec::new(),
        }
    }

    /// More batches, up to `max_rays_per_point` rays a point, while the standard error of
    /// the visible `F A` exceeds `sqrt(tolerance * F A)`.
    pub fn adaptive(mut self, max_rays_per_point: u32, tolerance: f32) -> Self {
        self.max_rays_per_point = max_rays_per_point.max(self.rays_per_point);
        self.tolerance = tolerance;
        self
    }

    /// Prepares the random stratification for `samples` samples.
    fn stratify(&mut self, samples: usize) {
        let g = (samples as f64).sqrt().ceil().max(1.0) as usize;
        self.grid = g;
        self.cells = (0..(g * g) as u32).collect();
        for i in (1..self.cells.len()).rev() {
            let j = (self.rng.next_u32() as usize) % (i + 1);
            self.cells.swap(i, j);
        }
    }
}

/// The accurate unoccluded form factor matrix of the link `recv <- src` (see the module doc),
/// with its linear variation over the receiver.
///
/// Polygonal sources seen from surface receivers use the exact point-to-polygon form factor at
/// each receiver point; everything else a double quadrature of the point-to-disc kernel
/// `cos_r cos_s w_s / (pi d^2 + w_s)`, which stays bounded for touching elements. A self-link
/// (same node) skips coincident point pairs. Ends nearer than their size get twice the
/// points per axis. A whole sphere seen entirely above every receiver point's horizon uses
/// the exact point-to-sphere form factor.
#[allow(clippy::too_many_arguments)]
pub fn form_factor(
    scene: &Scene,
    h: &Hierarchy,
    recv: NodeId,
    src: NodeId,
    pr: EndPolicy,
    ps: EndPolicy,
    q: Quadrature,
    mut vis: Option<LinkVisibility>,
    scratch: &mut (Vec<EndPoint>, Vec<EndPoint>),
) -> FormFactor {
    let (rn, sn) = (h.node(recv), h.node(src));
    // Ends closer than their size see each other's form factor vary fastest (touching
    // elements: a logarithmic singularity at the shared edge): twice the points per axis.
    let gap = (rn.bounds.center() - sn.bounds.center()).length();
    let size = 0.5 * (rn.bounds.extent().length() + sn.bounds.extent().length());
    let near = if gap < size { 2 } else { 1 };
    let kr = if rn.is_cluster() {
        q.cluster
    } else {
        q.element * near
    };
    let ks = if sn.is_cluster() {
        q.cluster
    } else {
        q.element * near
    };
    let (rpts, spts) = scratch;
    end_points(scene, rn, kr, rpts);
    let mut acc = [[0.0f64; 2]; 2];
    let wsum: f64 = rpts.iter().map(|r| r.w as f64).sum();
    if wsum <= 0.0 {
        return FormFactor {
            ff: [[0.0; 2]; 2],
            grad: [0.0; 2],
            misfit: 0.0,
            visibility: 1.0,
            vis_err: 0.0,
            vis_fa: 0.0,
            vis_varies: false,
            rays: 0,
            mean_dir: Vec3::ZERO,
        };
    }
    // Per receiver point: the form factor summed over sides, for the slope.
    let mut totals = Vec::with_capacity(rpts.len());
    let (mut dir_acc, mut dir_w) = (glam::DVec3::ZERO, 0.0f64);
    let analytic = if rn.is_cluster() || recv == src {
        None
    } else {
        polygon_of(scene, sn)
    };
    let whole_sphere = match (sn.kind, recv == src, ps.sides) {
        (
            Kind::Element {
                object,
                rect: [0.0, 1.0, 0.0, 1.0],
            },
            false,
            [true, false],
        ) => match &scene.objects[object.0 as usize].shape {
            Shape::Sphere(sp) => Some((sp.center(), sp.radius())),
            _ => None,
        },
        _ => None,
    };
    // How one receiver point sees the source, before visibility: the exact point-to-sphere
    // or point-to-polygon form factor where it applies, else the point-to-disc quadrature.
    let sphere = whole_sphere.filter(|&(c, r)| {
        // Exact only when every receiver point sees the whole sphere above its horizon.
        rpts.iter().all(|p| {
            let d = c - p.p;
            p.n == Vec3::ZERO || p.n.dot(d).abs() > r * 1.0001
        }) && rpts.iter().all(|p| (c - p.p).length() > r * 1.0001)
    });
    let kernel = if let Some((c, radius)) = sphere {
        Kernel::Sphere {
            c,
            r2: (radius as f64).powi(2),
        }
    } else if let Some(verts) = analytic {
        let n_s = match sn.kind {
            Kind::Element { object, .. } => {
                scene.objects[object.0 as usize]
                    .shape
                    .at_uv(Vec2::splat(0.5))
                    .normal
            }
            Kind::Cluster => Vec3::ZERO,
        };
        let centre = (verts[0] + verts[1] + verts[2] + verts[3]) * 0.25;
        Kernel::Polygon { verts, n_s, centre }
    } else {
        end_points(scene, sn, ks, spts);
        Kernel::Quadrature
    };
    // The hidden part must be measured with the kernel `f` was: plain for the exact form
    // factors, point-to-disc (regularised by a quadrature point's measure) for quadrature.
    let reg = match kernel {
        Kernel::Quadrature => spts.first().map_or(0.0, |p| p.w as f64),
        _ => 0.0,
    };
    let skip_self = recv == src;
    let locals: Vec<([[f64; 2]; 2], glam::DVec3)> = rpts
        .iter()
        .enumerate()
        .map(|(i, r)| kernel.eval(r, [pr, ps], spts, skip_self.then_some(i)))
        .collect();
    let mut unoccluded = 0.0f64;
    let mut rays_cast = 0u32;
    let points = rpts.len();
    // Visibility: each receiver point casts a few rays (stratified over the source across
    // the link, in a random pairing of points and cells), estimating the hidden part of its
    // form factor per receiver side (the two sides of a surface among clutter are hidden
    // unequally). Batches double every point's rays while the link's standard error is
    // above the tolerance (see [`LinkVisibility`]); each batch is stratified on its own, and
    // the estimate pools them. Each point's visible fraction, clipped to [0, 1], gives the
    // link its shape (where the shadow falls, for the linear push); the link's total per
    // side is then rescaled to the unclipped sum, which is unbiased. (Clipped sums are
    // biased upwards: light created, amplified 1/(1 - rho) times by the bounces.)
    let mut v_point = vec![[1.0f64; 2]; points];
    let mut rescale = [1.0f64; 2];
    let mut vis_err = 0.0f64;
    let mut vis_fa = 0.0f64;
    let mut vis_varies = false;
    if let Some(vis) = vis.as_mut() {
        let f_sides: Vec<[f64; 2]> = locals
            .iter()
            .map(|(l, _)| [l[0][0] + l[0][1], l[1][0] + l[1][1]])
            .collect();
        // Per point: blocked kernel sums per side, blocked rays, rays.
        let mut sums = vec![[0.0f64; 2]; points];
        let mut blocked = vec![0u32; points];
        let mut cast = vec![0u32; points];
        let mut batch = vis.rays_per_point.max(1);
        let scale = area_factor(sn) as f64;
        loop {
            vis.stratify(points * batch as usize);
            for (i, r) in rpts.iter().enumerate() {
                if f_sides[i][0] + f_sides[i][1] <= 0.0 {
                    continue;
                }
                let (s, k) = point_visibility(scene, h, r, i, sn, [pr, ps], vis, batch, reg);
                sums[i][0] += s[0];
                sums[i][1] += s[1];
                blocked[i] += k;
                cast[i] += batch;
                rays_cast += batch;
            }
            // Binomial standard error per point (blocked fraction, with half a ray of prior
            // on either side so that a point whose rays all agree is not taken as certain),
            // times the point's share of the unoccluded transfer; points independent.
            let var: f64 = (0..points)
                .filter(|&i| cast[i] > 0)
                .map(|i| {
                    let n = cast[i] as f64;
                    let p = (blocked[i] as f64 + 0.5) / (n + 1.0);
                    let wf = rpts[i].w as f64 * (f_sides[i][0] + f_sides[i][1]);
                    wf * wf * p * (1.0 - p) / n
                })
                .sum();
            vis_err = var.sqrt();
            let total = cast.iter().copied().max().unwrap_or(0);
            let fa: f64 = (0..points)
                .map(|i| rpts[i].w as f64 * (f_sides[i][0] + f_sides[i][1]))
                .sum();
            vis_fa = fa;
            let tol = (vis.tolerance as f64 * fa).sqrt();
            if vis_err <= tol || total >= vis.max_rays_per_point || total == 0 {
                break;
            }
            batch = total.min(vis.max_rays_per_point - total);
        }
        let (mut clipped, mut unbiased) = ([0.0f64; 2], [0.0f64; 2]);
        let (mut vmin, mut vmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for (i, r) in rpts.iter().enumerate() {
            let f_side = f_sides[i];
            if cast[i] == 0 {
                continue;
            }
            let hidden = sums[i].map(|s| s * scale / cast[i] as f64);
            for side in 0..2 {
                let f = f_side[side];
                let v = if f > 0.0 {
                    (1.0 - hidden[side] / f).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                v_point[i][side] = v;
                clipped[side] += r.w as f64 * f * v;
                unbiased[side] += r.w as f64 * (f - hidden[side]);
            }
            let ft = f_side[0] + f_side[1];
            let vt = (1.0 - (hidden[0] + hidden[1]) / ft).clamp(0.0, 1.0);
            vmin = vmin.min(vt);
            vmax = vmax.max(vt);
        }
        vis_varies = vmax - vmin > VARIES;
        for side in 0..2 {
            if clipped[side] > 0.0 {
                rescale[side] = (unbiased[side].max(0.0) / clipped[side]).min(1.0);
            }
        }
    }
    for v in v_point.iter_mut() {
        v[0] *= rescale[0];
        v[1] *= rescale[1];
    }
    let mut seen_total = 0.0f64;
    for (r, ((local, dsum), v)) in rpts.iter().zip(locals.iter().zip(&v_point)) {
        let total: f64 = local.iter().flatten().sum();
        let w = r.w as f64;
        for rs in 0..2 {
            for ss in 0..2 {
                acc[rs][ss] += w * local[rs][ss] * v[rs];
            }
        }
        let seen = (local[0][0] + local[0][1]) * v[0] + (local[1][0] + local[1][1]) * v[1];
        let vm = if total > 0.0 { seen / total } else { 1.0 };
        dir_acc += *dsum * (w * vm);
        dir_w += w * seen;
        unoccluded += w * total;
        seen_total += w * seen;
        totals.push(seen);
    }
    let (grad, misfit) = match rn.kind {
        Kind::Element { rect, object } => {
            let fit = slope(rpts, &totals, rect);
            let mut misfit = fit.misfit;
            let curved = !scene.objects[object.0 as usize].shape.is_planar();
            if curved && !skip_self {
                // The fit is pushed all the way to the receiver's edges, where no quadrature
                // point looks. On a curved receiver the normal turns across the element, and
                // the point form factor bends most near its edges (a sphere's pole and
                // terminator): a furnace's spheres got their poles 3% dark from links at
                // coarse receivers that the interior residual called a good fit. Compare
                // the fit with the kernel at the edge midpoints and corners (visibility from
                // the nearest quadrature point). Planar receivers skip this: their form
                // factors are smooth but near touching edges, which get twice the points,
                // and the check doubled the Cornell box's form-factor time.
                for (x, y) in EDGE_POINTS {
                    let e = point_at(
                        scene,
                        rn,
                        Vec3::new(x + 0.5, y + 0.5, 0.0).min(Vec3::splat(1.0 - f32::EPSILON)),
                    );
                    let (local, _) = kernel.eval(&e, [pr, ps], spts, None);
                    let near = nearest_point(rpts, e.uv);
                    let v = v_point[near];
                    let seen =
                        (local[0][0] + local[0][1]) * v[0] + (local[1][0] + local[1][1]) * v[1];
                    misfit = misfit.max((seen - fit.at(x as f64, y as f64)).abs());
                }
            }
            (fit.grad, misfit as f32)
        }
        Kind::Cluster => ([0.0; 2], 0.0),
    };
    FormFactor {
        ff: acc.map(|row| row.map(|v| (v / wsum) as f32)),
        grad,
        misfit,
        visibility: if unoccluded > 0.0 {
            (seen_total / unoccluded) as f32
        } else {
            1.0
        },
        vis_err: vis_err as f32,
        vis_fa: vis_fa as f32,
        vis_varies,
        rays: rays_cast,
        mean_dir: if dir_w > 0.0 {
            (dir_acc / dir_w).as_vec3()
        } else {
            Vec3::ZERO
        },
    }
}

/// A weighted least-squares linear fit over a receiver's normalised (u, v).
struct Fit {
    /// Slopes per normalised coordinate.
    grad: [f32; 2],
    /// Weighted centroid of the points and mean of the values.
    centre: (f64, f64, f64),
    /// Largest residual at the points.
    misfit: f64,
}

impl Fit {
    /// The fitted function at normalised coordinates `(x, y)`.
    fn at(&self, x: f64, y: f64) -> f64 {
        let (mx, my, mf) = self.centre;
        mf + self.grad[0] as f64 * (x - mx) + self.grad[1] as f64 * (y - my)
    }
}

/// Normalised positions of a receiver's edge midpoints and corners.
const EDGE_POINTS: [(f32, f32); 8] = [
    (-0.5, -0.5),
    (0.0, -0.5),
    (0.5, -0.5),
    (-0.5, 0.0),
    (0.5, 0.0),
    (-0.5, 0.5),
    (0.0, 0.5),
    (0.5, 0.5),
];

/// The quadrature point nearest in (u, v) to `uv`.
fn nearest_point(pts: &[EndPoint], uv: Vec2) -> usize {
    let mut best = (f32::INFINITY, 0);
    for (i, p) in pts.iter().enumerate() {
        let d = p.uv.distance_squared(uv);
        if d < best.0 {
            best = (d, i);
        }
    }
    best.1
}

/// Weighted least-squares slope of `f` over the points' (u, v) in `rect`, per normalised
/// coordinate (the rectangle mapped to `[-1/2, 1/2]^2`). The two slopes are fitted
/// separately about the weighted centroid, exact for the symmetric grids of [`end_points`].
fn slope(pts: &[EndPoint], f: &[f64], rect: [f32; 4]) -> Fit {
    let [u0, u1, v0, v1] = rect.map(f64::from);
    let (du, dv) = ((u1 - u0).max(1e-30), (v1 - v0).max(1e-30));
    let xy: Vec<(f64, f64, f64)> = pts
        .iter()
        .map(|p| {
            (
                (p.uv.x as f64 - u0) / du - 0.5,
                (p.uv.y as f64 - v0) / dv - 0.5,
                p.w as f64,
            )
        })
        .collect();
    let w: f64 = xy.iter().map(|t| t.2).sum();
    if w <= 0.0 {
        return Fit {
            grad: [0.0; 2],
            centre: (0.0, 0.0, 0.0),
            misfit: 0.0,
        };
    }
    let mx = xy.iter().map(|t| t.0 * t.2).sum::<f64>() / w;
    let my = xy.iter().map(|t| t.1 * t.2).sum::<f64>() / w;
    let mf = xy.iter().zip(f).map(|(t, &v)| v * t.2).sum::<f64>() / w;
    let (mut sxx, mut syy, mut sxf, mut syf) = (0.0, 0.0, 0.0, 0.0);
    for (t, &v) in xy.iter().zip(f) {
        let (x, y) = (t.0 - mx, t.1 - my);
        sxx += t.2 * x * x;
        syy += t.2 * y * y;
        sxf += t.2 * x * (v - mf);
        syf += t.2 * y * (v - mf);
    }
    let gu = if sxx > 0.0 { sxf / sxx } else { 0.0 };
    let gv = if syy > 0.0 { syf / syy } else { 0.0 };
    let misfit = xy
        .iter()
        .zip(f)
        .map(|(t, &v)| (v - (mf + gu * (t.0 - mx) + gv * (t.1 - my))).abs())
        .fold(0.0f64, f64::max);
    Fit {
        grad: [gu as f32, gv as f32],
        centre: (mx, my, mf),
        misfit,
    }
}

/// How a receiver point sees a link's source, before visibility.
enum Kernel {
    /// A whole sphere above the horizon of every receiver point: exact.
    Sphere { c: Vec3, r2: f64 },
    /// A polygonal source seen from a surface point: exact, with clipping.
    Polygon {
        verts: [Vec3; 4],
        n_s: Vec3,
        centre: Vec3,
    },
    /// Anything else: the point-to-disc kernel summed over the source's quadrature points.
    Quadrature,
}

impl Kernel {
    /// The point's 2x2 form factor (`[receiver side][source side]`, sides not in the
    /// policies zero) and the kernel-weighted sum of unit directions to the source.
    /// `skip`: the index of a coincident source point (a self-link), skipped.
    fn eval(
        &self,
        r: &EndPoint,
        [pr, ps]: [EndPolicy; 2],
        spts: &[EndPoint],
        skip: Option<usize>,
    ) -> ([[f64; 2]; 2], glam::DVec3) {
        let mut local = [[0.0; 2]; 2];
        match *self {
            Kernel::Sphere { c, r2 } => {
                // From a surface point, F = cos(theta) (r/d)^2; from a cluster point (factor
                // 1/4 in place of the cosine), F = (1/4) solid angle / pi.
                let d = (c - r.p).as_dvec3();
                let dist2 = d.length_squared();
                let (f, side) = if r.n == Vec3::ZERO {
                    let omega =
                        2.0 * std::f64::consts::PI * (1.0 - (1.0 - r2 / dist2).max(0.0).sqrt());
                    (0.25 * omega / std::f64::consts::PI, 0)
                } else {
                    let cos = r.n.as_dvec3().dot(d) / dist2.sqrt();
                    (cos.abs() * r2 / dist2, (cos < 0.0) as usize)
                };
                let f = if pr.sides[side] { f } else { 0.0 };
                local[side][0] = f;
                (local, (d / dist2.sqrt()) * f)
            }
            Kernel::Polygon { verts, n_s, centre } => {
                let s_side = if n_s.dot(r.p - centre) >= 0.0 { 0 } else { 1 };
                if ps.sides[s_side] {
                    let f = formfactor::point_polygon(r.p, r.n, &verts);
                    for (side, &fs) in f.iter().enumerate() {
                        if pr.sides[side] {
                            local[side][s_side] = fs as f64;
                        }
                    }
                }
                // Neither end is a cluster here: a rough direction, to the source's centre.
                let total: f64 = local.iter().flatten().sum();
                (local, (centre - r.p).normalize_or_zero().as_dvec3() * total)
            }
            Kernel::Quadrature => {
                let mut dsum = glam::DVec3::ZERO;
                for (j, s) in spts.iter().enumerate() {
                    if skip == Some(j) {
                        continue;
                    }
                    let d = s.p - r.p;
                    let d2 = d.length_squared();
                    if d2.is_nan() || d2 <= 0.0 {
                        continue;
                    }
                    let dir = d / d2.sqrt();
                    let (cr, rs) = cos_factor(r, dir, pr.sides);
                    let (cs, ss) = cos_factor(s, -dir, ps.sides);
                    let k = (cr * cs * s.w / (PI * d2 + s.w)) as f64;
                    local[rs][ss] += k;
                    dsum += dir.as_dvec3() * k;
                }
                // A point sees at most its hemisphere per side: the point-to-disc sum can
                // exceed that for touching or interpenetrating ends.
                for row in local.iter_mut() {
                    let t: f64 = row.iter().sum();
                    if t > 1.0 {
                        row.iter_mut().for_each(|x| *x /= t);
                    }
                }
                (local, dsum)
            }
        }
    }
}

/// The oracle's cheap, conservative-leaning estimate of the power transfer area `F_RS * A_R`
/// (the factor multiplying the source radiosity): from the boxes' centres, with cosine bounds
/// from normal cones and the directions between the boxes, and the point-to-disc form. Zero
/// exactly when no light can pass (coplanar planar ends, cosine bound 0).
pub fn estimate(scene: &Scene, h: &Hierarchy, recv: NodeId, src: NodeId) -> f32 {
    let (rn, sn) = (h.node(recv), h.node(src));
    let (cr_box, cs_box) = (rn.bounds.center(), sn.bounds.center());
    let d = cs_box - cr_box;
    let dist = d.length();
    let rad = 0.5 * (rn.bounds.extent().length() + sn.bounds.extent().length());
    let dir = if dist > 0.0 { d / dist } else { Vec3::Z };
    // Half-angle of the cone of directions between the two boxes.
    let spread = if dist > rad { (rad / dist).asin() } else { PI };
    let cr = cos_bound(scene, h, rn, dir, spread, &sn.bounds);
    let cs = cos_bound(scene, h, sn, -dir, spread, &rn.bounds);
    if cr == 0.0 || cs == 0.0 {
        return 0.0;
    }
    let ar = area_factor(rn);
    let as_ = area_factor(sn);
    ar * as_ * cr * cs / (PI * dist * dist + as_)
}

/// The area an end is weighted with: its area for an element, `4 k V` for a cluster.
#[inline]
pub fn area_factor(n: &Node) -> f32 {
    if n.is_cluster() {
        n.cluster_area
    } else {
        n.area
    }
}

/// Upper bound of the cosine factor of `node` towards directions within `spread` of `dir`;
/// `1/4` for a cluster, 0 when `other` lies in a planar element's plane.
fn cos_bound(
    scene: &Scene,
    h: &Hierarchy,
    node: &Node,
    dir: Vec3,
    spread: f32,
    other: &Aabb,
) -> f32 {
    let Kind::Element { object, rect } = node.kind else {
        return CLUSTER_SCALE;
    };
    let shape = &scene.objects[object.0 as usize].shape;
    let (axis, cos_half) = shape.normal_cone_of_uv_rect(rect[0], rect[1], rect[2], rect[3]);
    if let Some(plane) = h.plane(object) {
        // The other end within the plane: every cosine is 0.
        let scale =
            1e-6 * (other.max_abs().max(plane.point.abs().max_element()) + other.extent().length());
        let (lo, hi) = plane.range(other);
        if lo.abs() <= scale && hi.abs() <= scale {
            return 0.0;
        }
    }
    let theta = axis.dot(dir).clamp(-1.0, 1.0).acos();
    let half = cos_half.clamp(-1.0, 1.0).acos() + spread;
    let (lo, hi) = (theta - half, theta + half);
    if lo <= 0.0 || hi >= PI {
        1.0
    } else {
        lo.cos().abs().max(hi.cos().abs())
    }
}

/// The hidden part of the form factor from receiver point `r` to source `sn`, per receiver
/// side, from `n` rays tested against the blockers only, with the kernel the form factor
/// was computed with (`reg`: the disc term of a quadrature kernel, 0 for an exact form
/// factor). Returns the kernel sums of the blocked samples per side (times `A_S / n`, the
/// hidden part) and the number of blocked samples.
///
/// `hidden = A_S / n * sum kernel(s_j)` over the samples whose segment is blocked: an
/// unbiased estimate, and the only part that needs sampling (the unoccluded form factor is
/// known). The obvious estimator, the ratio of kernel-weighted sums, is biased at a few rays
/// a point (it tends to the unweighted fraction): objects among other objects came out
/// 10-20% too dark with it.
#[allow(clippy::too_many_arguments)]
fn point_visibility(
    scene: &Scene,
    h: &Hierarchy,
    r: &EndPoint,
    index: usize,
    sn: &Node,
    [pr, ps]: [EndPolicy; 2],
    vis: &mut LinkVisibility,
    n: u32,
    reg: f64,
) -> ([f64; 2], u32) {
    // The batch's `points * n` samples visit the cells of a g x g grid over the source in
    // the batch's random order (`vis.cells`), jittered in each cell: stratified over the
    // source, and unbiased because which receiver point gets which cell is random (a fixed
    // pairing would tie near points to near cells, a bias, not noise).
    let g = vis.grid;
    let mut blocked = [0.0f64; 2];
    let mut count = 0;
    for j in 0..n as usize {
        let cell = vis.cells[(index * n as usize + j) % vis.cells.len()] as usize;
        let rng = &mut vis.rng;
        let u = Vec3::new(
            ((cell % g) as f32 + rng.next_f32()) / g as f32,
            ((cell / g) as f32 + rng.next_f32()) / g as f32,
            rng.next_f32(),
        );
        let s = point_at(scene, sn, u.min(Vec3::splat(1.0 - f32::EPSILON)));
        let d = s.p - r.p;
        let d2 = d.length_squared();
        if d2.is_nan() || d2 <= 0.0 {
            continue;
        }
        let dir = d / d2.sqrt();
        // The sides that `f` counts, and only those: a sphere's point that sees the source
        // through its inside would be blocked by the sphere, light `f` never had.
        let (cr, side) = cos_factor(r, dir, pr.sides);
        let (cs, _) = cos_factor(&s, -dir, ps.sides);
        if cr * cs > 0.0 && segment_blocked(scene, h, r, &s, vis.blockers) {
            blocked[side] += (cr * cs) as f64 / (PI as f64 * d2 as f64 + reg);
            count += 1;
        }
    }
    (blocked, count)
}

/// How far apart (in visible fraction) a link's receiver points must be for the link to
/// count as crossed by a shadow boundary.
const VARIES: f64 = 0.1;

/// True when the segment between two end points meets any blocker.
pub fn segment_blocked(
    scene: &Scene,
    h: &Hierarchy,
    a: &EndPoint,
    b: &EndPoint,
    blockers: &[NodeId],
) -> bool {
    let d = b.p - a.p;
    let pa = if a.n == Vec3::ZERO {
        a.p
    } else {
        offset_origin(a.p, a.err, a.n, d)
    };
    let pb = if b.n == Vec3::ZERO {
        b.p
    } else {
        offset_origin(b.p, b.err, b.n, -d)
    };
    let seg = pb - pa;
    let len = seg.length();
    if len.is_nan() || len <= 0.0 {
        return false;
    }
    let ray = Ray::new(pa, seg / len);
    let inv = ray.dir.recip();
    blockers
        .iter()
        .any(|&x| ray_hits_node(scene, h, &ray, inv, len, x))
}

fn ray_hits_node(scene: &Scene, h: &Hierarchy, ray: &Ray, inv: Vec3, len: f32, id: NodeId) -> bool {
    let node = h.node(id);
    match node.kind {
        Kind::Element { object, .. } => scene.objects[object.0 as usize]
            .shape
            .intersect_t(ray, 0.0, len)
            .is_some(),
        Kind::Cluster => {
            slab_hit(&node.bounds, ray, inv, len)
                && node
                    .children()
                    .any(|c| ray_hits_node(scene, h, ray, inv, len, c))
        }
    }
}

/// Ray-box slab test over `[0, len]`, padded a little so that rounding never loses a hit.
#[inline]
fn slab_hit(b: &Aabb, ray: &Ray, inv: Vec3, len: f32) -> bool {
    let pad = 1e-5 * (b.max_abs() + b.extent().max_element());
    let lo = (b.min - Vec3::splat(pad) - ray.origin) * inv;
    let hi = (b.max + Vec3::splat(pad) - ray.origin) * inv;
    let t0 = lo.min(hi);
    let t1 = lo.max(hi);
    // NaN (0 * inf on a slab boundary) compares false and keeps the interval open: max/min
    // of glam ignore NaN lanes, so an axis the ray is parallel to and inside passes.
    let tmin = t0.max_element().max(0.0);
    let tmax = t1.min_element().min(len);
    tmin <= tmax
}

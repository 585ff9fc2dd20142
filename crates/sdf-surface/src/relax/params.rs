//! What [`relax_points`](super::relax_points) is asked for and returns, and the tuned numbers
//! of its stages, each with its default and the reason for it.

use glam::Vec3;

use crate::error::{Error, Result};
use crate::surface::SurfacePoint;

/// How many points to place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PointTarget {
    /// Exactly this many points (fewer only if it would leave nothing for any component).
    Count(usize),
    /// Points `spacing` apart in a hexagonal packing (at density 1), i.e.
    /// `N = A / (√3/2 · spacing²)`.
    Spacing(f32),
}

impl PointTarget {
    /// The number of points for a surface of (density-weighted) `area`, or `None` for a
    /// spacing that is not positive and finite.
    pub(crate) fn count(self, area: f64) -> Option<usize> {
        match self {
            PointTarget::Count(n) => Some(n),
            PointTarget::Spacing(s) => {
                (s.is_finite() && s > 0.0).then(|| crate::hexagonal_count(area, s as f64))
            }
        }
    }
}

/// Parameters of [`relax_points`](super::relax_points).
#[derive(Clone, Copy)]
pub struct RelaxParams<'a> {
    /// Number of points or their spacing.
    pub target: PointTarget,
    /// Upper bound on relaxation iterations (0 only scatters the points).
    pub max_iterations: u32,
    /// Stop once the mean movement in one iteration (of all but the 5 % farthest-moving
    /// points) falls below `tolerance · spacing`.
    pub tolerance: f32,
    /// Seed of the scattering; the result depends only on the mesh, the parameters and this.
    pub seed: u64,
    /// Repulsion radius as a multiple of the local spacing (about 2; larger is smoother but
    /// slower).
    pub radius_factor: f32,
    /// Optional relative point density `ρ(x) ≥ 0`: local spacing scales as `1/√ρ`. Negative
    /// or non-finite values count as 0; it is clamped below at 1 % of its surface mean so
    /// that repulsion radii stay bounded.
    pub density: Option<&'a (dyn Fn(Vec3) -> f32 + Sync)>,
    /// Tuning of the scattering and the repulsion loop.
    pub repulsion: RepulsionParams,
    /// Tuning of the final polish (which runs only without a density).
    pub polish: PolishParams,
    /// Tuning of the coarse start (which runs only without a density).
    pub coarse: CoarseParams,
}

impl std::fmt::Debug for RelaxParams<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RelaxParams")
            .field("target", &self.target)
            .field("max_iterations", &self.max_iterations)
            .field("tolerance", &self.tolerance)
            .field("seed", &self.seed)
            .field("radius_factor", &self.radius_factor)
            .field("density", &self.density.map(|_| "fn"))
            .field("repulsion", &self.repulsion)
            .field("polish", &self.polish)
            .field("coarse", &self.coarse)
            .finish()
    }
}

impl RelaxParams<'_> {
    /// Defaults for `count` points: 80 iterations at most, tolerance 3e-3, seed 1, radius 2,
    /// and the default [`RepulsionParams`], [`PolishParams`] and [`CoarseParams`].
    pub fn with_count(count: usize) -> Self {
        Self {
            target: PointTarget::Count(count),
            max_iterations: 80,
            tolerance: 3e-3,
            seed: 1,
            radius_factor: 2.0,
            density: None,
            repulsion: RepulsionParams::DEFAULT,
            polish: PolishParams::DEFAULT,
            coarse: CoarseParams::DEFAULT,
        }
    }

    /// Defaults (as in [`with_count`](Self::with_count)) for points `spacing` apart.
    pub fn with_spacing(spacing: f32) -> Self {
        Self {
            target: PointTarget::Spacing(spacing),
            ..Self::with_count(1)
        }
    }

    /// Checks the parameters that could make the relaxation fail rather than merely do worse.
    pub(super) fn validate(&self) -> Result<()> {
        let rf = self.radius_factor;
        if rf.is_nan() || rf <= 0.0 || !rf.is_finite() {
            return Err(Error::InvalidParameter(
                "radius_factor must be positive and finite",
            ));
        }
        if self.tolerance.is_nan() || self.tolerance < 0.0 {
            return Err(Error::InvalidParameter("tolerance must be non-negative"));
        }
        self.repulsion.validate()?;
        self.polish.validate()?;
        self.coarse.validate()
    }
}

/// Result of [`relax_points`](super::relax_points).
#[derive(Debug, Clone, PartialEq)]
pub struct Relaxation {
    /// The relaxed points.
    pub points: Vec<SurfacePoint>,
    /// Hexagonal-packing spacing `√(2W / (√3 N))` of the points, with `W` the
    /// density-weighted area (the plain area without a density).
    pub spacing: f32,
    /// Iterations performed.
    pub iterations: u32,
    /// Mean movement of the last iteration (without the 5 % farthest-moving points),
    /// relative to `spacing`.
    pub last_movement: f32,
    /// Whether the tolerance was reached before the iteration cap.
    pub converged: bool,
}

/// Tuned numbers of the scattering and the repulsion loop of
/// [`relax_points`](super::relax_points). Lengths are fractions of the (local) hexagonal
/// spacing. [`RepulsionParams::DEFAULT`] is what every test, figure and texture state of the
/// workspace was made with; other values give other points for the same seed.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct RepulsionParams {
    /// Random candidates per final point for sample elimination: 4. More give a slightly
    /// better start at a proportional cost; the relaxation evens out the rest.
    pub candidates_per_point: usize,
    /// First step size per unit force: 0.45. A point displaced by δ from its place in a
    /// hexagonal lattice feels a restoring force of about `2.3·δ/spacing` with the default
    /// kernel, so steps up to about 0.8 are stable; 0.45 converges local errors fast.
    pub step_start: f32,
    /// Last step size: 0.2, which damps the remaining jitter.
    pub step_end: f32,
    /// Iterations over which the step falls linearly from `step_start` to `step_end`: 100.
    pub step_decay_iterations: u32,
    /// Factor on a point's step when it turns back: 0.5. A point that reverses has
    /// overshot (typically rocking across a crease between two triangles).
    pub reversal_gain: f32,
    /// Factor on a point's step, up to 1, while it keeps its direction: 1.25.
    pub recovery_gain: f32,
    /// Smallest per-point step factor after repeated reversals: 1/16.
    pub min_gain: f32,
    /// Largest move in one iteration: 0.5, so that clumps from the random scattering do not
    /// shoot points far across the surface.
    pub max_step: f32,
    /// Extra radius of the neighbour lists: 0.5. Small, since every candidate costs a
    /// distance test each iteration, and the few points that outrun half of it (rocking
    /// across a crease) are tracked on their own rather than forcing a rebuild.
    pub skin: f32,
    /// Escaped points tracked one by one at most (or a sixty-fourth of the points, if more)
    /// before the neighbour lists are rebuilt: 64.
    pub max_escaped: usize,
    /// Iterations after which crowded pairs are broken up: 12, 24, 36 and 48, early enough
    /// for the relaxation to settle the points around the moved ones afterwards.
    pub relocate_at: [u32; 4],
    /// Random places tried for every crowded point: 48, of which it takes the farthest from
    /// all points.
    pub relocate_candidates: usize,
    /// Pairs closer than this count as crowded: 0.8 (a relaxed packing's nearest neighbours
    /// are about 0.9 apart).
    pub crowded: f32,
    /// Iterations before the tolerance may end the loop: 0 (a random start moves far more
    /// than the tolerance for dozens).
    pub min_iterations: u32,
}

impl RepulsionParams {
    /// The defaults documented on each field.
    pub const DEFAULT: Self = Self {
        candidates_per_point: 4,
        step_start: 0.45,
        step_end: 0.2,
        step_decay_iterations: 100,
        reversal_gain: 0.5,
        recovery_gain: 1.25,
        min_gain: 1.0 / 16.0,
        max_step: 0.5,
        skin: 0.5,
        max_escaped: 64,
        relocate_at: [12, 24, 36, 48],
        relocate_candidates: 48,
        crowded: 0.8,
        min_iterations: 0,
    };

    pub(super) fn validate(&self) -> Result<()> {
        let positive = [
            self.step_start,
            self.step_end,
            self.reversal_gain,
            self.recovery_gain,
            self.min_gain,
            self.max_step,
            self.crowded,
        ];
        if positive
            .iter()
            .any(|x| x.is_nan() || *x <= 0.0 || !x.is_finite())
            || self.skin.is_nan()
            || self.skin < 0.0
            || !self.skin.is_finite()
        {
            return Err(Error::InvalidParameter(
                "repulsion steps, gains and distances must be positive and finite",
            ));
        }
        if self.candidates_per_point == 0 || self.relocate_candidates == 0 {
            return Err(Error::InvalidParameter(
                "candidates_per_point and relocate_candidates must be at least 1",
            ));
        }
        Ok(())
    }
}

impl Default for RepulsionParams {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Tuned numbers of the polish that ends [`relax_points`](super::relax_points) without a
/// density: it repairs the worst spots the forces leave, alternating pulling points into
/// holes and pushing apart close pairs. Lengths are fractions of the hexagonal spacing; the
/// thresholds aim at [`quality`](crate::quality())'s targets. A round is one pass of both;
/// an epoch is a round over the whole surface, then rounds around the points that moved.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct PolishParams {
    /// Pairs closer than this are pushed apart: 0.78.
    pub separate_below: f32,
    /// Surface spots farther than this from every point are holes, and the points around
    /// them are drawn in: 0.66.
    pub fill_above: f32,
    /// The polish stops once no probe is farther than this from every point and no pair
    /// needs separating: 0.70.
    pub good_hole: f32,
    /// Holes larger than this get a point moved into them: 0.85. Such a hole is too large
    /// to close by drawing its neighbours in (typically at the tip of a part thinner than the
    /// spacing, whose ring of points crowds as they are drawn in).
    pub teleport_above: f32,
    /// Holes are measured up to this many spacings: 2. Beyond, the size of a hole no longer
    /// matters, and an unbounded search with the facing test can roam far on thin parts.
    pub hole_search: f32,
    /// Largest move of a point in one pass: 0.25, so that one pass cannot open a hole.
    pub max_move: f32,
    /// Epochs at most: 2; the second runs only while the first made progress. A third
    /// (the default until 2026-12-24) cost a third of the polish and changed the figures
    /// of `quality` in the third decimal on the shared models.
    pub epochs: usize,
    /// Rounds of an epoch at most: 16.
    pub rounds: usize,
    /// An epoch gives up after this many rounds that neither shrink the largest hole nor
    /// reduce the close pairs: 3 (where moves cannot help, e.g. pairs straddling a fold).
    pub patience: usize,
    /// No further epochs when one finds more close pairs than one point in this many: 50.
    /// Close pairs by the thousand are not a few defects but a model's folds, which more
    /// epochs would not mend.
    pub hopeless_pairs: usize,
    /// Rounds of an epoch at most after a whole-surface round that found hopelessly many
    /// close pairs: 3. Each round still shrinks the largest hole a little, but the pairs
    /// straddle the model's folds and stay.
    pub hopeless_rounds: usize,
    /// Separation passes at most after the last round: 4. Close pairs are the worse flaw
    /// (they show as crowded cells of the pattern), so the polish ends with separation alone.
    pub final_separations: usize,
    /// Surface probes per point for finding holes in the whole-surface rounds: 24.
    pub probes_per_point: usize,
    /// Probes per point in all, at most, in a round around moved points: 4 (where a great
    /// many points keep moving, on a model whose folds the polish cannot mend).
    pub local_probes_per_point: usize,
    /// Probes around every moved point in the later rounds, at least: 4.
    pub min_probes_around: usize,
    /// Probes around every moved point in the later rounds, at most: 64 (a disc of about 15
    /// points' area; the discs of neighbouring moved points overlap).
    pub probes_around: usize,
    /// Radius of the disc of probes around a moved point: 2.
    pub probe_radius: f32,
}

impl PolishParams {
    /// The defaults documented on each field.
    pub const DEFAULT: Self = Self {
        separate_below: 0.78,
        fill_above: 0.66,
        good_hole: 0.70,
        teleport_above: 0.85,
        hole_search: 2.0,
        max_move: 0.25,
        epochs: 2,
        rounds: 16,
        patience: 3,
        hopeless_pairs: 50,
        hopeless_rounds: 3,
        final_separations: 4,
        probes_per_point: 24,
        local_probes_per_point: 4,
        min_probes_around: 4,
        probes_around: 64,
        probe_radius: 2.0,
    };

    /// No polish: the points as the repulsion leaves them.
    pub const OFF: Self = Self {
        epochs: 0,
        final_separations: 0,
        ..Self::DEFAULT
    };

    pub(super) fn validate(&self) -> Result<()> {
        let positive = [
            self.separate_below,
            self.fill_above,
            self.good_hole,
            self.teleport_above,
            self.hole_search,
            self.max_move,
            self.probe_radius,
        ];
        if positive
            .iter()
            .any(|x| x.is_nan() || *x <= 0.0 || !x.is_finite())
        {
            return Err(Error::InvalidParameter(
                "polish distances must be positive and finite",
            ));
        }
        if self.min_probes_around > self.probes_around {
            return Err(Error::InvalidParameter(
                "min_probes_around must not exceed probes_around",
            ));
        }
        Ok(())
    }
}

impl Default for PolishParams {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Tuned numbers of the coarse start of [`relax_points`](super::relax_points) without a
/// density. A quarter of the free points is scattered and relaxed first at twice the
/// spacing; the points of a hexagonal packing and the midpoints of its edges are the packing
/// at half its spacing, so those midpoints, with random fillers on parts too thin for the
/// coarse spacing, thinned by sample elimination, start the relaxation of all the points
/// near its end: it takes about half the iterations of a random start.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct CoarseParams {
    /// The coarse set's share of the free points: 0.25. 0 turns the coarse start off.
    pub fraction: f32,
    /// Fewest coarse points of a component: 4 000 (16 000 of its points). The start is
    /// random unless components this large hold 95 % of the points. At lower counts the
    /// coarse spacing is too wide for thin parts (the giraffe's legs at 5 000 points), whose
    /// holes 20 iterations then do not close; a model of many parts (the messy corpus's
    /// "everything" icosphere at 20 000 points) got edges 20 medians long; and a random
    /// start costs little there.
    pub min_points: usize,
    /// Coarse pairs closer than this many coarse spacings get a midpoint: 1.35 (a relaxed
    /// packing's neighbours are about 0.9 apart, the next ring about 1.6).
    pub neighbour_reach: f32,
    /// Random fillers (two per point are drawn) join the candidates where no midpoint or
    /// coarse point lies within this many spacings: 0.7, on parts too thin for two
    /// coarse spacings.
    pub fill_gap: f32,
    /// Iterations at most of the coarse relaxation: 40. It need not settle: the
    /// relaxation of all the points finishes it (80 gave no better figures at 20 000 points).
    pub max_iterations: u32,
    /// Iterations after which crowded pairs are broken up in the relaxation that follows a
    /// coarse start: 4, 8, 12 and 16 (in place of [`RepulsionParams::relocate_at`], which
    /// suits a random start), since it settles in about 20.
    pub relocate_at: [u32; 4],
    /// Iterations at least of the relaxation that follows a coarse start: 20 (in place of
    /// [`RepulsionParams::min_iterations`]). Its points can move less than the tolerance
    /// from the start, and the crowded pairs and holes the refinement leaves need the
    /// relocations and their settling.
    pub min_iterations: u32,
}

impl CoarseParams {
    /// The defaults documented on each field.
    pub const DEFAULT: Self = Self {
        fraction: 0.25,
        min_points: 4000,
        neighbour_reach: 1.35,
        fill_gap: 0.7,
        max_iterations: 40,
        relocate_at: [4, 8, 12, 16],
        min_iterations: 20,
    };

    /// A random start: the relaxation as it was before the coarse start (2026-12-25).
    pub const OFF: Self = Self {
        fraction: 0.0,
        ..Self::DEFAULT
    };

    pub(super) fn validate(&self) -> Result<()> {
        let ok = |x: f32| x.is_finite() && x >= 0.0;
        if !ok(self.fraction) || self.fraction > 0.5 {
            return Err(Error::InvalidParameter(
                "the coarse fraction must lie in [0, 0.5]",
            ));
        }
        if !ok(self.neighbour_reach) || !ok(self.fill_gap) {
            return Err(Error::InvalidParameter(
                "coarse distances must be non-negative and finite",
            ));
        }
        Ok(())
    }
}

impl Default for CoarseParams {
    fn default() -> Self {
        Self::DEFAULT
    }
}

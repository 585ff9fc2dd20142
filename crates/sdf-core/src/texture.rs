//! `Texture`: a labelled mesh turned into colour and field values (thesis §4.1.6, §4.2–4.3),
//! evaluated locally through the per-face region index, or naively over every primitive.

use crate::error::{Error, Result};
use crate::field::{
    Batch, FAR, FieldParams, LANES, MAX_BATCHES, blend_weight, contour_distances,
    distances_from_sums, distances_m, for_each_term, for_each_term_many, region_field,
};
use crate::geom::Position;
use crate::material::{MapParams, blend_values, smoothstep_d};
use crate::mesh::Mesh;
use crate::region::{Labels, Regions};
use crate::simd;
#[cfg(target_arch = "x86_64")]
use crate::simd::Level;
use crate::style::{Rgb, Style};

/// Parameters of the merged texture.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct TextureParams {
    /// Contour field parameters.
    pub field: FieldParams,
    /// Blend radius `r` (eq. 4.10); 0 for hard region boundaries.
    pub blend: f32,
    /// Offset `K` (eq. 4.11): regions are `{dN < K}`; positive grows them.
    pub offset: f32,
    /// Material maps: relief depth and blend radius.
    pub maps: MapParams,
}

impl Default for TextureParams {
    fn default() -> Self {
        TextureParams {
            field: FieldParams::default(),
            blend: 0.0,
            offset: 0.0,
            maps: MapParams::default(),
        }
    }
}

/// What evaluating a texture at a point gives.
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub struct Sample {
    /// Linear RGB colour.
    pub colour: Rgb,
    /// `dN − K` of the dominant region (negative inside it, 0 on its boundary; of the
    /// region nearest by field where none claims the point), saturated smoothly to stay
    /// within `[−L, L]`, `L` = [`Texture::field_limit`]: it equals `dN − K` for
    /// `|dN − K| ≤ L/2` and tends to `±L` far from every edge (deep inside a region the
    /// contour windows do not reach and `dN` itself is no distance). Finite, C1 in `dN`.
    pub field: f32,
    /// Dominant region (largest weight), `u32::MAX` if none claims the point.
    pub region: u32,
    /// Label of the dominant region, `u32::MAX` if none.
    pub label: u32,
    /// Sum of blend weights `Σ w_i` (≈ 1 where regions tile the domain).
    pub weight: f32,
    /// Height in `[0, 1]` (relief of [`MapParams::depth`] texture lengths), blended like the
    /// colour but C1 ([`Material`](crate::Material)).
    pub height: f32,
    /// Roughness in `[0, 1]`.
    pub roughness: f32,
    /// Metallic in `[0, 1]`.
    pub metallic: f32,
    /// Whether the height may change here. `false` means its gradient
    /// ([`Texture::height_gradient`]) is zero: every region reaching the point is past its
    /// map blend and outside its relief bands, so a normal map needs no gradient there.
    pub relief: bool,
}

/// Which evaluator computes the field.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default)]
pub enum Evaluator {
    /// Windowed primitives of nearby regions only, through the per-face index.
    #[default]
    Fast,
    /// Every primitive of every region's contours, no windows: the reference.
    Naive,
}

/// A labelled mesh with its regions, styles and parameters: everything needed to evaluate.
#[derive(Clone, Debug)]
pub struct Texture<P> {
    mesh: Mesh<P>,
    labels: Labels,
    regions: Regions<P>,
    styles: Vec<Style>,
    background: Rgb,
    params: TextureParams,
    seed: u64,
    /// Per region: what the fast evaluator's finishing needs of its style (see [`Look`]).
    looks: Vec<Look>,
    /// Material values where no region claims a point: the first style's plateau.
    background_material: [f32; 3],
    /// Bound of [`Sample::field`]: the widest primitive window.
    field_limit: f32,
}

impl<P: Position> Texture<P> {
    /// Builds regions and the evaluation index. `styles[labels.style[v]]` colours vertex `v`'s
    /// region (the last style serves larger indices); `background` fills unclaimed points.
    pub fn new(
        mesh: Mesh<P>,
        labels: Labels,
        styles: Vec<Style>,
        background: Rgb,
        params: TextureParams,
        seed: u64,
    ) -> Result<Texture<P>> {
        Self::new_alongside(mesh, labels, styles, background, params, seed, |_| ()).map(|t| t.0)
    }

    /// As [`Texture::new`], running `side` on the mesh on another thread meanwhile (the
    /// region build is mostly serial, so independent work such as a face locator overlaps it).
    pub fn new_alongside<R: Send>(
        mesh: Mesh<P>,
        labels: Labels,
        styles: Vec<Style>,
        background: Rgb,
        params: TextureParams,
        seed: u64,
        side: impl FnOnce(&Mesh<P>) -> R + Send,
    ) -> Result<(Texture<P>, R)> {
        if labels.len() != mesh.num_vertices() {
            return Err(Error::param("labels", "one label per mesh vertex needed"));
        }
        if styles.is_empty() {
            return Err(Error::param("style", "at least one style is needed"));
        }
        let p = &params;
        if !(p.field.m.is_finite() && p.field.m >= 1.0 && p.field.m <= 32.0) {
            return Err(Error::param("m", "must be between 1 and 32"));
        }
        if !(p.field.window.is_finite() && p.field.window >= 1.0 && p.field.window <= 16.0) {
            return Err(Error::param("window", "must be between 1 and 16"));
        }
        if !(p.blend.is_finite() && p.blend >= 0.0) {
            return Err(Error::param("blend", "must be a finite value >= 0"));
        }
        if !p.offset.is_finite() || styles.iter().any(|s| !s.offset.is_finite()) {
            return Err(Error::param("offset", "must be finite"));
        }
        if !(p.maps.depth.is_finite() && p.maps.depth >= 0.0) {
            return Err(Error::param(
                "material.depth",
                "must be a finite value >= 0",
            ));
        }
        if !(p.maps.blend.is_finite() && p.maps.blend >= 0.0) {
            return Err(Error::param(
                "material.blend",
                "must be a finite value >= 0",
            ));
        }
        for s in &styles {
            check_material(&s.material)?;
        }
        let (regions, beside) = rayon::join(
            || {
                let extra_rings = support_rings(&mesh, &params, &styles);
                Regions::new(&mesh, &labels, &params.field, extra_rings)
            },
            || side(&mesh),
        );
        // Each region's offset and colouring, once (was: per region entry per call).
        let looks = regions
            .regions()
            .iter()
            .map(|region| {
                let style = (region.style as usize).min(styles.len() - 1);
                Look {
                    k: params.offset + styles[style].offset,
                    tint: styles[style].tint(region.label, seed),
                    style,
                    bands: !styles[style].bands.is_empty(),
                    mat: styles[style].material.base(region.label, seed),
                    mat_bands: styles[style].material.has_bands(),
                    relief: styles[style].material.relief_span(),
                }
            })
            .collect();
        let m0 = &styles[0].material;
        let background_material = [m0.height, m0.roughness, m0.metallic];
        let field_limit = (0..regions.regions().len() as u32)
            .flat_map(|r| {
                let (int, ext) = regions.contours(r);
                int.chain(ext).map(|s| s.window_radius())
            })
            .fold(0.0f32, f32::max)
            .max(1.0e-6);
        let texture = Texture {
            mesh,
            labels,
            regions,
            styles,
            background,
            params,
            seed,
            looks,
            background_material,
            field_limit,
        };
        Ok((texture, beside))
    }

    /// The mesh.
    pub fn mesh(&self) -> &Mesh<P> {
        &self.mesh
    }
    /// The labels.
    pub fn labels(&self) -> &Labels {
        &self.labels
    }
    /// Regions and contours.
    pub fn regions(&self) -> &Regions<P> {
        &self.regions
    }
    /// Parameters.
    pub fn params(&self) -> &TextureParams {
        &self.params
    }
    /// Background colour.
    pub fn background(&self) -> Rgb {
        self.background
    }
    /// The bound of [`Sample::field`]: `|field| ≤ L`, `L` the widest contour window (a
    /// little over the longest mesh edge), beyond which `dN` is no distance.
    pub fn field_limit(&self) -> f32 {
        self.field_limit
    }
    /// The blend radius of the material maps, `max(blend, maps.blend)`.
    pub fn map_radius(&self) -> f32 {
        self.params.blend.max(self.params.maps.blend)
    }
    /// The styles.
    pub fn styles(&self) -> &[Style] {
        &self.styles
    }

    fn style(&self, s: u16) -> &Style {
        &self.styles[(s as usize).min(self.styles.len() - 1)]
    }

    /// Evaluates at point `p` lying in face `face` of the mesh.
    pub fn sample(&self, p: P, face: u32, evaluator: Evaluator) -> Sample {
        let mut out = [Sample::default()];
        self.sample_many(&[p], face, evaluator, &mut out);
        out[0]
    }

    /// Evaluates many points of one face at once (the fast path for rendering and baking:
    /// the segment loop runs across points). Gives exactly what [`Texture::sample`] gives for
    /// each point.
    pub fn sample_many(&self, points: &[P], face: u32, evaluator: Evaluator, out: &mut [Sample]) {
        assert_eq!(points.len(), out.len(), "one output per point");
        self.sample_many_with(points, face, evaluator, |i, s| out[i] = *s);
    }

    /// As [`Texture::sample_many`], handing point `i`'s sample to `sink(i, sample)` instead
    /// of storing it: a caller that keeps only part of each sample (a renderer's colour)
    /// lets the rest go uncomputed, and needs no buffer of samples.
    pub fn sample_many_with(
        &self,
        points: &[P],
        face: u32,
        evaluator: Evaluator,
        mut sink: impl FnMut(usize, &Sample),
    ) {
        if evaluator == Evaluator::Fast {
            let per_call = LANES * MAX_BATCHES;
            BATCHES.with_borrow_mut(|batches| {
                for (c, pts) in points.chunks(per_call).enumerate() {
                    batches.clear();
                    batches.extend(pts.chunks(LANES).map(Batch::new));
                    // The offset by value: captured by reference, it was reloaded per point.
                    let (base, sink) = (c * per_call, &mut sink);
                    self.fast_many(batches, face, move |b, l, s| sink(base + b * LANES + l, s));
                }
            });
            return;
        }
        for (c, pts) in points.chunks(LANES).enumerate() {
            let batch = Batch::new(pts);
            let mut acc = [Accumulator::new(); LANES];
            self.naive_batch(&batch, face, &mut acc);
            for (l, a) in acc.into_iter().take(pts.len()).enumerate() {
                sink(c * LANES + l, &a.finish(&self.finishing()));
            }
        }
    }

    /// As [`Texture::sample_many_with`] for points already gathered into batches (a
    /// renderer builds them straight from its pixel spans): `sink(b, l, sample)` gets lane
    /// `l < batches[b].len()` of batch `b`.
    pub(crate) fn sample_batches_with(
        &self,
        batches: &[Batch],
        face: u32,
        evaluator: Evaluator,
        mut sink: impl FnMut(usize, usize, &Sample),
    ) {
        if evaluator == Evaluator::Fast {
            for (c, chunk) in batches.chunks(MAX_BATCHES).enumerate() {
                let (base, sink) = (c * MAX_BATCHES, &mut sink);
                self.fast_many(chunk, face, move |b, l, s| sink(base + b, l, s));
            }
            return;
        }
        for (b, batch) in batches.iter().enumerate() {
            let mut acc = [Accumulator::new(); LANES];
            self.naive_batch(batch, face, &mut acc);
            for (l, a) in acc.into_iter().take(batch.len()).enumerate() {
                sink(b, l, &a.finish(&self.finishing()));
            }
        }
    }

    /// Up to [`MAX_BATCHES`] batches of one face: only regions whose support reaches `face`,
    /// only primitives whose windows reach each batch, each primitive evaluated once per batch
    /// and added to every sum it feeds; `sink(b, l, sample)` per real lane.
    fn fast_many(&self, batches: &[Batch], face: u32, sink: impl FnMut(usize, usize, &Sample)) {
        SCRATCH.with_borrow_mut(|Scratch { sums, entries }| {
            // The lane loops compiled for AVX2 where the processor has it (see `simd`); no
            // operation is contracted or reordered, so every path gives the same bits.
            #[cfg(target_arch = "x86_64")]
            match simd::level() {
                Level::Avx512 => {
                    // SAFETY: the processor supports AVX2, FMA and AVX-512 F and VL (its
                    // level).
                    return unsafe {
                        simd::fast_many_avx512(self, batches, face, sink, sums, entries)
                    };
                }
                Level::Avx2 => {
                    // SAFETY: the processor supports AVX2 and FMA (its level).
                    return unsafe {
                        simd::fast_many_avx2(self, batches, face, sink, sums, entries)
                    };
                }
                Level::Baseline => {}
            }
            self.fast_many_in(batches, face, sink, sums, entries)
        });
    }

    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // lane loops become SIMD
    pub(crate) fn fast_many_in(
        &self,
        batches: &[Batch],
        face: u32,
        sink: impl FnMut(usize, usize, &Sample),
        sums: &mut Vec<[f32; LANES]>,
        entry_info: &mut Vec<Entry>,
    ) {
        let entries = self.regions.face_regions(face);
        let fp = &self.params.field;
        // Sums per batch: interior of entry e at 2e, exterior at 2e + 1, and a spare slot
        // for primitives that feed only one sum.
        let stride = 2 * entries.len() + 1;
        sums.clear();
        sums.resize(stride * batches.len(), [0.0f32; LANES]);
        let batches_len = batches.len();
        // Captured by value (`stride` by reference was reloaded per evaluation).
        let slots = &mut sums[..];
        for_each_term_many(
            batches,
            self.regions.face_primitives(face),
            fp,
            true,
            move |codes: [u16; 2], b, t| {
                let base = b * stride;
                for code in codes {
                    debug_assert!((code as usize) < stride && b < batches_len);
                    // SAFETY: `Regions::build_face_index` makes every code at most
                    // 2·entries (the spare slot), so `code < stride`; `b` indexes `batches`
                    // (the kernel has just read `batches[b]`), and `sums` holds `stride`
                    // slots per batch. Unchecked, the kernel runs 7 % fewer instructions.
                    let acc = unsafe { slots.get_unchecked_mut(base + code as usize) };
                    for (acc, x) in acc.iter_mut().zip(t) {
                        *acc += x;
                    }
                }
            },
        );
        // What each entry's finishing needs, once per call instead of once per batch.
        entry_info.clear();
        entry_info.extend(entries.iter().map(|fr| {
            let look = self.looks[fr.region as usize];
            Entry {
                region: fr.region,
                k: look.k,
                tint: look.tint,
                style: look.style,
                bands: look.bands,
                mat: look.mat,
                mat_bands: look.mat_bands,
                relief: look.relief,
                in_interior: fr.in_interior,
                in_exterior: fr.in_exterior,
            }
        }));
        // The order dispatched once for all batches.
        let (m, sums) = (fp.m, &sums[..]);
        if m == 8.0 {
            self.finish_batches::<8>(batches, entry_info, sums, m, sink)
        } else if m == 4.0 {
            self.finish_batches::<4>(batches, entry_info, sums, m, sink)
        } else if m == 2.0 {
            self.finish_batches::<2>(batches, entry_info, sums, m, sink)
        } else {
            self.finish_batches::<0>(batches, entry_info, sums, m, sink)
        }
    }

    /// The samples of `batches` from their term sums (`2·entries + 1` per batch, see
    /// [`Texture::fast_many_in`]), for order `M` ([`distances_m`]).
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // lane loops become SIMD
    fn finish_batches<const M: u32>(
        &self,
        batches: &[Batch],
        entries: &[Entry],
        sums: &[[f32; LANES]],
        m: f32,
        mut sink: impl FnMut(usize, usize, &Sample),
    ) {
        let stride = 2 * entries.len() + 1;
        let blend = self.params.blend;
        let map_radius = self.map_radius();
        for ((b, batch), sums) in batches.iter().enumerate().zip(sums.chunks_exact(stride)) {
            let mut acc = Lanes::new();
            for (pair, en) in sums.chunks_exact(2).zip(entries) {
                let d_int = distances_m::<M>(&pair[0], m);
                let d_ext = distances_m::<M>(&pair[1], m);
                // Plain lane loops (with `array::from_fn` LLVM built half of this from
                // 4-wide vectors and scalar lanes).
                let mut dn = [0.0f32; LANES];
                for l in 0..LANES {
                    dn[l] = region_field(d_int[l], d_ext[l], en.in_interior, en.in_exterior) - en.k;
                }
                let mut w = [0.0f32; LANES];
                for l in 0..LANES {
                    w[l] = blend_weight(dn[l], blend);
                }
                let wm = if map_radius == blend {
                    w
                } else {
                    let mut wm = [0.0f32; LANES];
                    for l in 0..LANES {
                        wm[l] = blend_weight(dn[l], map_radius);
                    }
                    wm
                };
                let colour = if en.bands {
                    self.styles[en.style].band_lanes(en.tint, &dn)
                } else {
                    en.tint.map(|c| [c; LANES])
                };
                let mat = if en.mat_bands {
                    let material = &self.styles[en.style].material;
                    let mut out = [[0.0f32; LANES]; 3];
                    for l in 0..LANES {
                        let v = material.values(en.mat, dn[l]);
                        for i in 0..3 {
                            out[i][l] = v[i];
                        }
                    }
                    out
                } else {
                    en.mat.map(|c| [c; LANES])
                };
                acc.add(en.region, &dn, &w, &colour);
                acc.add_material(&wm, &mat);
                let (lo, hi) = en.relief;
                for l in 0..LANES {
                    acc.relief[l] |= relief_at(dn[l], wm[l], map_radius, lo, hi) as u32;
                }
            }
            let sink = &mut sink;
            let regions = self.regions.regions();
            let label = move |r: u32| regions.get(r as usize).map_or(u32::MAX, |g| g.label);
            let finishing = Finishing {
                background: self.background,
                material: self.background_material,
                field_limit: self.field_limit,
            };
            acc.finish(&finishing, batch.len(), label, move |l, s| sink(b, l, s));
        }
    }

    /// The windowed term sums of every face entry (interior at `2e`, exterior at `2e + 1`).
    fn with_face_sums<R>(
        &self,
        batch: &Batch,
        face: u32,
        then: impl FnOnce(&[[f32; LANES]]) -> R,
    ) -> R {
        let n = 2 * self.regions.face_regions(face).len() + 1;
        let mut small = [[0.0f32; LANES]; 17];
        let mut large = Vec::new();
        let sums: &mut [[f32; LANES]] = if n <= small.len() {
            &mut small[..n]
        } else {
            large.resize(n, [0.0f32; LANES]);
            &mut large
        };
        for_each_term(
            batch,
            self.regions.face_primitives(face),
            &self.params.field,
            true,
            |codes: [u16; 2], t| {
                for code in codes {
                    for (acc, x) in sums[code as usize].iter_mut().zip(t) {
                        *acc += x;
                    }
                }
            },
        );
        then(sums)
    }

    /// Reference: every region, every primitive of its contours, no windows.
    fn naive_batch(&self, batch: &Batch, face: u32, acc: &mut [Accumulator; LANES]) {
        let fp = &self.params.field;
        let corners = self.mesh.faces()[face as usize];
        for r in 0..self.regions.regions().len() as u32 {
            let inside = corners
                .iter()
                .filter(|&&v| self.regions.group_of(v) == r)
                .count();
            let (int, ext) = self.regions.contours(r);
            let d_int = contour_distances(batch, int, fp, false);
            let d_ext = contour_distances(batch, ext, fp, false);
            for l in 0..batch.len() {
                let dn = region_field(d_int[l], d_ext[l], inside == 3, inside > 0);
                self.contribute(&mut acc[l], r, dn);
            }
        }
    }

    /// The signed interior field `dI`, exterior field `dE` and region field `dN` (offset not
    /// applied) of region `r` at `p` in `face`, by the fast evaluator; `None` where the face
    /// is outside the region's support.
    pub fn region_fields(&self, p: P, face: u32, r: u32) -> Option<[f32; 3]> {
        let entries = self.regions.face_regions(face);
        let e = entries.iter().position(|fr| fr.region == r)?;
        let fr = entries[e];
        let fp = &self.params.field;
        let (d_int, d_ext) = self.with_face_sums(&Batch::new(&[p]), face, |sums| {
            (
                distances_from_sums(&sums[2 * e], fp)[0],
                distances_from_sums(&sums[2 * e + 1], fp)[0],
            )
        });
        let di = if fr.in_interior { -d_int } else { d_int };
        let de = if fr.in_exterior { d_ext } else { -d_ext };
        Some([
            di,
            de,
            region_field(d_int, d_ext, fr.in_interior, fr.in_exterior),
        ])
    }

    /// The height ([`Sample::height`]) at `p` in `face` and its gradient per texture length,
    /// analytically: the chain rule through the maps' blend, each region's profile, `dN`
    /// (eqs. 4.3–4.5), the R-equivalence and every windowed primitive term (in f64, over the
    /// primitives the fast evaluator uses). Coordinates `0..P::DIM` of the gradient are
    /// used; on a surface it lies in the plane of the face. Where the point is exactly on a
    /// contour primitive that primitive's (undefined) gradient counts as zero.
    pub fn height_gradient(&self, p: P, face: u32) -> (f32, [f32; 3]) {
        let entries = self.regions.face_regions(face);
        let fp = &self.params.field;
        let m = fp.m as f64;
        let mut pc = [0.0f64; 3];
        for (k, c) in pc.iter_mut().enumerate().take(P::DIM) {
            *c = p.coord(k) as f64;
        }
        // Per sum code: Σ terms, Σ gradients, and whether the point is on a primitive.
        let mut sums = vec![(0.0f64, [0.0f64; 3], false); 2 * entries.len() + 1];
        for (seg, codes) in self.regions.face_primitives(face) {
            let tg = seg.term_gradient(pc, fp.trim, m);
            for code in codes {
                let slot = &mut sums[code as usize];
                match tg {
                    Some((t, g)) => {
                        slot.0 += t;
                        for (acc, x) in slot.1.iter_mut().zip(g) {
                            *acc += x;
                        }
                    }
                    None => slot.2 = true,
                }
            }
        }
        // d = S^(−1/m), ∇d = −d/(m S)·∇S; FAR (and flat) where nothing reaches.
        let distance = |(s, g, on): (f64, [f64; 3], bool)| -> (f64, [f64; 3]) {
            if on {
                (0.0, [0.0; 3])
            } else if s <= 1.0e-36 {
                (FAR as f64, [0.0; 3])
            } else {
                let d = s.powf(-1.0 / m);
                let k = -d / (m * s);
                (d, g.map(|x| k * x))
            }
        };
        let smooth = |x: f64| smoothstep_d(x as f32).0 as f64;
        let smooth_d = |x: f64| {
            let x = x.clamp(0.0, 1.0);
            let y = x * (1.0 - x);
            30.0 * y * y
        };
        let radius = self.map_radius();
        let (mut w_sum, mut wh_sum) = (0.0f64, 0.0f64);
        let mut grad_w = [0.0f64; 3];
        // Per entry: dw/ddN, h, the profile's term w·h' and ∇dN.
        let mut parts: Vec<(f64, f64, f64, [f64; 3])> = Vec::with_capacity(entries.len());
        for (e, fr) in entries.iter().enumerate() {
            let (d_int, g_int) = distance(sums[2 * e]);
            let (d_ext, g_ext) = distance(sums[2 * e + 1]);
            let (si, se) = (
                if fr.in_interior { -1.0 } else { 1.0 },
                if fr.in_exterior { 1.0 } else { -1.0 },
            );
            let (di, de) = (si * d_int, se * d_ext);
            let (ai, ae) = (di.abs(), de.abs());
            let den = ai + ae;
            let x = if den > 0.0 { ai / den } else { 0.5 };
            let mut gdn = [0.0f64; 3];
            for k in 0..3 {
                let (gdi, gde) = (si * g_int[k], se * g_ext[k]);
                let (gai, gae) = (di.signum() * gdi, de.signum() * gde);
                let gx = if den > 0.0 {
                    (ae * gai - ai * gae) / (den * den)
                } else {
                    0.0
                };
                gdn[k] = -smooth_d(1.0 - x) * gx * (-0.5 * de)
                    + smooth(1.0 - x) * (-0.5 * gde)
                    + smooth_d(x) * gx * (0.5 * di)
                    + smooth(x) * (0.5 * gdi);
            }
            let dn_full = smooth(1.0 - x) * (-0.5 * de) + smooth(x) * (0.5 * di);
            let look = self.looks[fr.region as usize];
            let dn = (dn_full - look.k as f64) as f32;
            let material = &self.styles[look.style].material;
            let (v, dh) = material.values_d(look.mat, dn);
            let (w, dw) = if radius <= 0.0 {
                (if dn < 0.0 { 1.0 } else { 0.0 }, 0.0)
            } else {
                let arg = 0.5 * (1.0 - dn as f64 / radius as f64);
                (smooth(arg), smooth_d(arg) * (-0.5 / radius as f64))
            };
            if w == 0.0 && dw == 0.0 {
                continue;
            }
            w_sum += w;
            wh_sum += w * v[0] as f64;
            for k in 0..3 {
                grad_w[k] += dw * gdn[k];
            }
            parts.push((dw, v[0] as f64, w * dh as f64, gdn));
        }
        let h_bg = self.background_material[0] as f64;
        let b0 = (1.0 - w_sum).max(0.0);
        let denom = w_sum + b0 * b0;
        let h = (wh_sum + b0 * b0 * h_bg) / denom;
        let db = -2.0 * b0;
        let mut grad = [0.0f64; 3];
        for &(dw, v, wdh, gdn) in &parts {
            let c = dw * (v - h) + wdh;
            for k in 0..3 {
                grad[k] += c * gdn[k];
            }
        }
        for k in 0..3 {
            grad[k] = (grad[k] + db * (h_bg - h) * grad_w[k]) / denom;
        }
        if P::DIM == 3 {
            // Into the plane of the face: the field lives on the piecewise flat graph.
            let [a, b, c] = self.mesh.faces()[face as usize].map(|v| self.mesh.position(v));
            let e1: [f64; 3] = std::array::from_fn(|k| (b.coord(k) - a.coord(k)) as f64);
            let e2: [f64; 3] = std::array::from_fn(|k| (c.coord(k) - a.coord(k)) as f64);
            let n = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            let nn = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
            if nn > 0.0 {
                let along = (grad[0] * n[0] + grad[1] * n[1] + grad[2] * n[2]) / nn;
                for k in 0..3 {
                    grad[k] -= along * n[k];
                }
            }
        }
        (h.clamp(0.0, 1.0) as f32, grad.map(|g| g as f32))
    }

    #[inline]
    fn contribute(&self, acc: &mut Accumulator, r: u32, dn: f32) {
        let region = &self.regions.regions()[r as usize];
        let style = self.style(region.style);
        let dn = dn - (self.params.offset + style.offset);
        let w = blend_weight(dn, self.params.blend);
        acc.add(r, region.label, dn, w, || {
            style.colour(dn, region.label, self.seed)
        });
        let wm = blend_weight(dn, self.map_radius());
        let (lo, hi) = style.material.relief_span();
        acc.relief |= relief_at(dn, wm, self.map_radius(), lo, hi);
        if wm > 0.0 {
            let m = &style.material;
            let v = m.values(m.base(region.label, self.seed), dn);
            for (a, x) in acc.mat.iter_mut().zip(v) {
                *a += wm * x;
            }
            acc.mweight += wm;
        }
    }

    /// What finishing a sample needs besides the sums.
    fn finishing(&self) -> Finishing {
        Finishing {
            background: self.background,
            material: self.background_material,
            field_limit: self.field_limit,
        }
    }

    /// The sample given to points outside the mesh.
    pub fn background_sample(&self) -> Sample {
        Accumulator::new().finish(&self.finishing())
    }
}

/// Checks a style's material: values in `[0, 1]`, finite band positions, soft bands.
fn check_material(m: &crate::Material) -> Result<()> {
    let unit = |name: &str, v: f32| {
        if (0.0..=1.0).contains(&v) {
            Ok(())
        } else {
            Err(Error::param(name, "must be between 0 and 1"))
        }
    };
    unit("material.height", m.height)?;
    unit("material.roughness", m.roughness)?;
    unit("material.metallic", m.metallic)?;
    if !(m.roughness_variation.is_finite() && m.roughness_variation >= 0.0) {
        return Err(Error::param(
            "material.roughness-variation",
            "must be a finite value >= 0",
        ));
    }
    for b in &m.bands {
        if !b.at.is_finite() {
            return Err(Error::param("material.bands.at", "must be finite"));
        }
        if !(b.soft.is_finite() && b.soft > 0.0) {
            return Err(Error::param(
                "material.bands.soft",
                "must be > 0 (a hard step would crease the relief)",
            ));
        }
        for (name, v) in [
            ("material.bands.height", b.height),
            ("material.bands.roughness", b.roughness),
            ("material.bands.metallic", b.metallic),
        ] {
            if let Some(v) = v {
                unit(name, v)?;
            }
        }
    }
    Ok(())
}

/// Extra rings of faces beyond `ΩE` a region must reach so that its weight is zero at the
/// border of its support: `ΩE` suffices while `K + r` stays below a third of a short edge.
fn support_rings<P: Position>(mesh: &Mesh<P>, params: &TextureParams, styles: &[Style]) -> u32 {
    let max_offset = styles.iter().map(|s| s.offset).fold(f32::MIN, f32::max) + params.offset;
    let reach = max_offset + params.blend.max(params.maps.blend);
    let mut lengths: Vec<f32> = mesh
        .edges()
        .map(|(a, b)| (mesh.position(a) - mesh.position(b)).length())
        .collect();
    if lengths.is_empty() {
        return 0;
    }
    let k = lengths.len() / 20;
    let short = *lengths.select_nth_unstable_by(k, f32::total_cmp).1;
    let spare = reach - 0.3 * short;
    if spare <= 0.0 {
        0
    } else {
        ((spare / (0.5 * short)).ceil() as u32).min(6)
    }
}

/// [`Accumulator`] for [`LANES`] points at once, lane-major, with the same arithmetic per
/// lane (so that the lanes run in SIMD).
struct Lanes {
    colour: [[f32; LANES]; 3],
    weight: [f32; LANES],
    best_w: [f32; LANES],
    best_region: [u32; LANES],
    best_dn: [f32; LANES],
    nearest: [f32; LANES],
    mat: [[f32; LANES]; 3],
    mweight: [f32; LANES],
    /// Non-zero where some region's height may change ([`Sample::relief`]).
    relief: [u32; LANES],
}

/// What finishing a sample needs besides its sums: the background's colour and material,
/// and the bound of the reported field.
struct Finishing {
    background: Rgb,
    material: [f32; 3],
    field_limit: f32,
}

/// Whether a region's height may change at `dN − K` = `dn` (its map weight `wm`): inside
/// the map blend, where the weight's slope is non-zero, or inside the span `(lo, hi)` where
/// its relief bands change the height (see [`Texture::height_gradient`], which is zero
/// where this is false for every region).
#[inline(always)]
fn relief_at(dn: f32, wm: f32, map_radius: f32, lo: f32, hi: f32) -> bool {
    (dn.abs() < map_radius) | ((wm > 0.0) & (dn > lo) & (dn < hi))
}

/// The reported field: `x` for `|x| ≤ L/2`, then `±L(1 − L/(4|x|))`, which joins it C1 and
/// stays within `[−L, L]` (a sentinel-free "far": see [`Sample::field`]).
#[inline(always)]
fn saturate_field(x: f32, limit: f32) -> f32 {
    let a = x.abs();
    if a <= 0.5 * limit {
        x
    } else {
        (limit - limit * limit / (4.0 * a)).copysign(x)
    }
}

impl Lanes {
    #[inline(always)]
    fn new() -> Lanes {
        Lanes {
            colour: [[0.0; LANES]; 3],
            weight: [0.0; LANES],
            best_w: [0.0; LANES],
            best_region: [u32::MAX; LANES],
            best_dn: [FAR; LANES],
            nearest: [FAR; LANES],
            mat: [[0.0; LANES]; 3],
            mweight: [0.0; LANES],
            relief: [0; LANES],
        }
    }

    /// Adds one region's material values at weights `wm`.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // lane loops become SIMD
    fn add_material(&mut self, wm: &[f32; LANES], mat: &[[f32; LANES]; 3]) {
        for l in 0..LANES {
            for i in 0..3 {
                self.mat[i][l] += wm[l] * mat[i][l];
            }
            self.mweight[l] += wm[l];
        }
    }

    /// [`Accumulator::add`] per lane. Where `w = 0` the sums gain exactly zero (weights are
    /// never negative), so only the choice of the dominant region needs the test.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // lane loops become SIMD
    fn add(
        &mut self,
        region: u32,
        dn: &[f32; LANES],
        w: &[f32; LANES],
        colour: &[[f32; LANES]; 3],
    ) {
        for l in 0..LANES {
            // `min` as one comparison: `nearest` is never NaN (it starts at FAR), and where
            // `dn` is NaN both keep `nearest`.
            self.nearest[l] = if dn[l] < self.nearest[l] {
                dn[l]
            } else {
                self.nearest[l]
            };
            // As `w > 0 && (w > best_w || (w == best_w && dn < best_dn))`: `w > best_w`
            // implies `w > 0` (`best_w` is never negative). Masks, not branches.
            let take = (w[l] > self.best_w[l])
                | ((w[l] == self.best_w[l]) & (dn[l] < self.best_dn[l]) & (w[l] > 0.0));
            for i in 0..3 {
                self.colour[i][l] += w[l] * colour[i][l];
            }
            self.weight[l] += w[l];
            // Bit blends, not selects: LLVM made masked stores of the selects, which kept the
            // accumulator in memory.
            let m = (take as u32).wrapping_neg();
            let blend = |a: u32, b: u32| (a & m) | (b & !m);
            self.best_w[l] = f32::from_bits(blend(w[l].to_bits(), self.best_w[l].to_bits()));
            self.best_dn[l] = f32::from_bits(blend(dn[l].to_bits(), self.best_dn[l].to_bits()));
            self.best_region[l] = blend(region, self.best_region[l]);
        }
    }

    /// [`Accumulator::finish`] per lane, for the batch's `n` real points, to `sink(lane, sample)`.
    /// The arithmetic runs across all lanes first (SIMD), then each point takes its lane.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // lane loops become SIMD
    fn finish(
        self,
        fin: &Finishing,
        n: usize,
        label: impl Fn(u32) -> u32,
        mut sink: impl FnMut(usize, &Sample),
    ) {
        let background = fin.background;
        let mut colour = [[0.0f32; LANES]; 3];
        let mut field = [0.0f32; LANES];
        let mut mat = [[0.0f32; LANES]; 3];
        for l in 0..LANES {
            for i in 0..3 {
                mat[i][l] = blend_values(self.mat[i][l], self.mweight[l], fin.material[i]);
            }
        }
        for l in 0..LANES {
            let fill = (1.0 - self.weight[l]).max(0.0);
            let norm = 1.0 / self.weight[l].max(1.0);
            for i in 0..3 {
                colour[i][l] = (self.colour[i][l] + fill * background[i]) * norm;
            }
            field[l] = if self.best_region[l] == u32::MAX {
                self.nearest[l]
            } else {
                self.best_dn[l]
            };
        }
        for l in 0..n.min(LANES) {
            let sample = Sample {
                colour: [colour[0][l], colour[1][l], colour[2][l]],
                field: saturate_field(field[l], fin.field_limit),
                region: self.best_region[l],
                label: label(self.best_region[l]),
                weight: self.weight[l],
                height: mat[0][l],
                roughness: mat[1][l],
                metallic: mat[2][l],
                relief: self.relief[l] != 0,
            };
            sink(l, &sample);
        }
    }
}

thread_local! {
    /// Per-thread buffers of the fast evaluator: batches of [`Texture::sample_many_with`]'s
    /// points; the fast evaluator's buffers.
    static BATCHES: std::cell::RefCell<Vec<Batch>> = const { std::cell::RefCell::new(Vec::new()) };
    static SCRATCH: std::cell::RefCell<Scratch> = const {
        std::cell::RefCell::new(Scratch { sums: Vec::new(), entries: Vec::new() })
    };
}

/// The fast evaluator's per-call buffers: term sums, and what each face entry's finishing
/// needs.
struct Scratch {
    sums: Vec<[f32; LANES]>,
    entries: Vec<Entry>,
}

/// A region's offset `K` (texture's plus style's), its style's fill with the label's
/// variation, the style, and whether the style has bands.
#[derive(Copy, Clone, Debug)]
struct Look {
    k: f32,
    tint: Rgb,
    style: usize,
    bands: bool,
    /// The style's material plateau `[height, roughness, metallic]` for the region's label.
    mat: [f32; 3],
    /// Whether the material has bands (else the values are `mat`).
    mat_bands: bool,
    /// Where along `dN − K` the material's relief bands change the height (an empty span
    /// for none): [`Material::relief_span`](crate::Material::relief_span).
    relief: (f32, f32),
}

/// One face entry's region, offset `K` and colouring, looked up once per call.
#[derive(Copy, Clone)]
pub(crate) struct Entry {
    region: u32,
    k: f32,
    /// The style's fill with the label's variation.
    tint: Rgb,
    style: usize,
    /// Whether the style has bands (else the colour is `tint`).
    bands: bool,
    mat: [f32; 3],
    mat_bands: bool,
    relief: (f32, f32),
    in_interior: bool,
    in_exterior: bool,
}

/// Sums weighted colours and tracks the dominant region (eq. 4.8, with a background fill
/// where the weights do not reach 1).
#[derive(Copy, Clone)]
struct Accumulator {
    colour: Rgb,
    weight: f32,
    best: (f32, u32, u32, f32),
    nearest: f32,
    mat: [f32; 3],
    mweight: f32,
    relief: bool,
}

impl Accumulator {
    fn new() -> Self {
        Accumulator {
            colour: [0.0; 3],
            weight: 0.0,
            best: (0.0, u32::MAX, u32::MAX, FAR),
            nearest: FAR,
            mat: [0.0; 3],
            mweight: 0.0,
            relief: false,
        }
    }

    #[inline]
    fn add(&mut self, region: u32, label: u32, dn: f32, w: f32, colour: impl FnOnce() -> Rgb) {
        self.nearest = self.nearest.min(dn);
        if w <= 0.0 {
            return;
        }
        let c = colour();
        for (acc, ci) in self.colour.iter_mut().zip(c) {
            *acc += w * ci;
        }
        self.weight += w;
        if w > self.best.0 || (w == self.best.0 && dn < self.best.3) {
            self.best = (w, region, label, dn);
        }
    }

    fn finish(self, fin: &Finishing) -> Sample {
        let fill = (1.0 - self.weight).max(0.0);
        let norm = 1.0 / self.weight.max(1.0);
        let colour = std::array::from_fn(|i| (self.colour[i] + fill * fin.background[i]) * norm);
        let field = if self.best.1 == u32::MAX {
            self.nearest
        } else {
            self.best.3
        };
        let mat: [f32; 3] =
            std::array::from_fn(|i| blend_values(self.mat[i], self.mweight, fin.material[i]));
        Sample {
            colour,
            field: saturate_field(field, fin.field_limit),
            region: self.best.1,
            label: self.best.2,
            weight: self.weight,
            height: mat[0],
            roughness: mat[1],
            metallic: mat[2],
            relief: self.relief,
        }
    }
}

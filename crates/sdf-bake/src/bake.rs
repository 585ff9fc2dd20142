//! Baking: every texel a triangle covers or touches takes the surface texture at its 3D
//! point (averaged over `samples` points in the texel), then gutters are dilated.

use crate::raster;
use anyhow::{Result, bail};
use glam::Vec2;
use rayon::prelude::*;
use sdf_core::Sample;

/// What a texel stores: enough for the PNG and for every EXR channel.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Texel {
    /// Linear colour, averaged over the texel's samples.
    pub colour: [f32; 3],
    /// Signed field `dN − K` of the dominant region at the first sample (bounded:
    /// [`sdf_core::Sample::field`]).
    pub field: f32,
    /// Region id, `-1` for none.
    pub region: f32,
    /// Label id, `-1` for none.
    pub label: f32,
    /// Height in `[0, 1]`, averaged over the texel's samples.
    pub height: f32,
    /// Roughness, averaged.
    pub roughness: f32,
    /// Metallic, averaged.
    pub metallic: f32,
    /// Unit tangent-space normal at the first sample (`[0, 0, 1]` without a normal map).
    pub normal: [f32; 3],
}

/// Which maps a bake keeps, besides the base colour (always kept).
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Keep {
    /// The tangent-space normal map (needs a [`Normals`] evaluator).
    pub normal: bool,
    /// glTF's metallic-roughness map.
    pub metallic_roughness: bool,
    /// The 16-bit height map.
    pub height: bool,
    /// The ID map (flat colour per label).
    pub id: bool,
    /// Every [`Texel`] in full, in floats (for the EXR): 48 bytes a texel, against 3 to 13
    /// for the encoded maps, so only on request.
    pub texels: bool,
}

/// A baked atlas: each kept map encoded as written (8-bit sRGB base colour, and the others
/// as [`crate::maps`] encodes them), row-major, gutters dilated. Maps not kept are empty.
/// Encoding texel by texel, band by band, keeps a large bake's memory near its output's
/// (an 8192² base colour is 201 MB; as floats it was 805 MB).
#[derive(Default)]
pub struct Baked {
    /// Base colour, sRGB.
    pub base_colour: Vec<[u8; 3]>,
    /// Tangent-space normals ([`crate::maps::encode_normal`]).
    pub normal: Vec<[u8; 3]>,
    /// glTF metallic-roughness: (255, roughness, metallic).
    pub metallic_roughness: Vec<[u8; 3]>,
    /// Height ([`crate::maps::encode_unit16`]).
    pub height: Vec<u16>,
    /// ID colours ([`crate::maps::id_colour`]).
    pub id: Vec<[u8; 3]>,
    /// Every texel in full, when [`Keep::texels`].
    pub texels: Vec<Texel>,
    /// Whether a triangle covers or touches the texel (before dilation).
    pub coverage: Vec<bool>,
}

impl Baked {
    /// Empty maps of `size²` texels for what `keep` asks.
    fn new(size: usize, keep: Keep) -> Baked {
        let n = size * size;
        let sized = |on: bool| if on { n } else { 0 };
        Baked {
            base_colour: vec![[0; 3]; n],
            normal: vec![[0; 3]; sized(keep.normal)],
            metallic_roughness: vec![[0; 3]; sized(keep.metallic_roughness)],
            height: vec![0; sized(keep.height)],
            id: vec![[0; 3]; sized(keep.id)],
            texels: vec![Texel::default(); sized(keep.texels)],
            coverage: vec![false; n],
        }
    }

    /// The rows of one band in every map, to fill in parallel.
    fn bands(&mut self, size: usize) -> Vec<BandMaps<'_>> {
        let rows = size * raster::band_rows(size);
        let bands = size.div_ceil(raster::band_rows(size));
        fn split<T>(v: &mut [T], rows: usize, bands: usize) -> Vec<&mut [T]> {
            let mut out: Vec<&mut [T]> = v.chunks_mut(rows.max(1)).collect();
            out.resize_with(bands, Default::default);
            out
        }
        let mut base = split(&mut self.base_colour, rows, bands).into_iter();
        let mut normal = split(&mut self.normal, rows, bands).into_iter();
        let mut mr = split(&mut self.metallic_roughness, rows, bands).into_iter();
        let mut height = split(&mut self.height, rows, bands).into_iter();
        let mut id = split(&mut self.id, rows, bands).into_iter();
        let mut texels = split(&mut self.texels, rows, bands).into_iter();
        let mut coverage = split(&mut self.coverage, rows, bands).into_iter();
        (0..bands)
            .map(|_| BandMaps {
                base_colour: base.next().expect("one per band"),
                normal: normal.next().expect("one per band"),
                metallic_roughness: mr.next().expect("one per band"),
                height: height.next().expect("one per band"),
                id: id.next().expect("one per band"),
                texels: texels.next().expect("one per band"),
                coverage: coverage.next().expect("one per band"),
            })
            .collect()
    }

    /// Copies each gutter texel's source (`(gutter, source)` pairs) in every kept map.
    fn fill_gutters(&mut self, pairs: &[(u32, u32)]) {
        raster::fill(&mut self.base_colour, pairs);
        raster::fill(&mut self.normal, pairs);
        raster::fill(&mut self.metallic_roughness, pairs);
        raster::fill(&mut self.height, pairs);
        raster::fill(&mut self.id, pairs);
        raster::fill(&mut self.texels, pairs);
    }
}

/// One band's rows of each map (empty slices for maps not kept).
struct BandMaps<'a> {
    base_colour: &'a mut [[u8; 3]],
    normal: &'a mut [[u8; 3]],
    metallic_roughness: &'a mut [[u8; 3]],
    height: &'a mut [u16],
    id: &'a mut [[u8; 3]],
    texels: &'a mut [Texel],
    coverage: &'a mut [bool],
}

impl BandMaps<'_> {
    /// Stores texel `i` of the band in every kept map.
    fn store(&mut self, i: usize, t: &Texel) {
        use crate::maps::{encode_normal, encode_srgb, encode_unit8, encode_unit16, id_colour};
        self.base_colour[i] = encode_srgb(t.colour);
        if let Some(n) = self.normal.get_mut(i) {
            *n = encode_normal(t.normal);
        }
        if let Some(m) = self.metallic_roughness.get_mut(i) {
            *m = [255, encode_unit8(t.roughness), encode_unit8(t.metallic)];
        }
        if let Some(h) = self.height.get_mut(i) {
            *h = encode_unit16(t.height);
        }
        if let Some(c) = self.id.get_mut(i) {
            *c = id_colour(if t.label < 0.0 {
                u32::MAX
            } else {
                t.label as u32
            });
        }
        if let Some(x) = self.texels.get_mut(i) {
            *x = *t;
        }
        self.coverage[i] = true;
    }
}

/// Sample points in a texel: the centre for one, else a centred Hammersley set, which
/// stratifies any count in both axes and averages to the texel centre.
pub fn sample_offsets(samples: usize) -> Vec<Vec2> {
    let n = samples.max(1);
    let half = 0.5 / n as f32;
    (0..n)
        .map(|i| {
            let radical = (i as u32).reverse_bits() as f32 / 4_294_967_296.0;
            Vec2::new((i as f32 + 0.5) / n as f32, (radical + half).fract())
        })
        .collect()
}

/// Evaluates surface points given as (layout triangle, barycentric) into `out` (`None`: not
/// covered by the pattern).
pub type Evaluate<'a> = dyn Fn(&[(u32, [f32; 3])], &mut [Option<Sample>]) + Sync + 'a;

/// Tangent-space normals at surface points given as (layout triangle, barycentric), for the
/// first sample of each texel.
pub type Normals<'a> = dyn Fn(&[(u32, [f32; 3])], &mut [[f32; 3]]) + Sync + 'a;

/// Texels per evaluation batch: several rows, so neighbouring texels (which mostly share a
/// graph face) are evaluated together and fill the evaluator's 8 lanes (16 rows rather than
/// 4: 6 % fewer bake instructions at 512²); still four batches per band to share out.
const BATCH_ROWS: usize = 16;

/// Bakes into a `size × size` atlas laid out by `uvs` / `triangles`, keeping the maps
/// `keep` asks for. `tick(rows)` reports progress.
#[allow(clippy::too_many_arguments)]
pub fn bake(
    uvs: &[Vec2],
    triangles: &[[u32; 3]],
    size: usize,
    samples: usize,
    keep: Keep,
    evaluate: &Evaluate,
    normals: Option<&Normals>,
    tick: &(dyn Fn(usize) + Sync),
) -> Result<Baked> {
    let offsets = sample_offsets(samples);
    let buckets = raster::bucket_triangles(uvs, triangles, size);
    let mut baked = Baked::new(size, keep);
    // Bands run in parallel, so one band's (serial) rasterisation overlaps another's
    // evaluation. Each band writes only its own rows and its batches are fixed by the band,
    // so the result does not depend on the thread count.
    baked
        .bands(size)
        .into_par_iter()
        .zip(buckets.par_iter())
        .enumerate()
        .for_each(|(band, (mut maps, candidates))| {
            let y0 = band * raster::band_rows(size);
            let rows = raster::band_rows(size).min(size - y0);
            let texels = bake_band(
                uvs,
                triangles,
                candidates,
                size,
                (y0, rows),
                &offsets,
                evaluate,
                normals,
            );
            for (i, t) in texels.iter().enumerate() {
                if let Some(t) = t {
                    maps.store(i, t);
                }
            }
            tick(rows);
        });
    if !baked.coverage.iter().any(|&c| c) {
        bail!("no texel is covered: the UV layout is empty or degenerate");
    }
    // Gutters: dilate until the charts meet, so bilinear and mipmapped lookups never mix in
    // anything but the chart's own colours.
    let coverage = std::mem::take(&mut baked.coverage);
    raster::gutters(&coverage, size, usize::MAX, |pairs| {
        baked.fill_gutters(pairs)
    });
    baked.coverage = coverage;
    Ok(baked)
}

/// Bakes the rows `y0..y0 + rows`: that band's texels, `None` where nothing covers one.
#[allow(clippy::too_many_arguments)]
fn bake_band(
    uvs: &[Vec2],
    triangles: &[[u32; 3]],
    candidates: &[u32],
    size: usize,
    (y0, rows): (usize, usize),
    offsets: &[Vec2],
    evaluate: &Evaluate,
    normals: Option<&Normals>,
) -> Vec<Option<Texel>> {
    let mut sum = vec![([0.0f32; 3], 0u32, None::<Sample>, [0.0f32; 3]); size * rows];
    let mut normal = vec![[0.0f32, 0.0, 1.0]; size * rows];
    for (k, &offset) in offsets.iter().enumerate() {
        let hits = raster::rasterize_band(uvs, triangles, candidates, size, (y0, rows), offset);
        let mut values: Vec<Option<Sample>> = vec![None; hits.len()];
        values
            .par_chunks_mut(size * BATCH_ROWS)
            .zip(hits.par_chunks(size * BATCH_ROWS))
            .for_each(|(values, hits)| {
                let (slots, queries): (Vec<usize>, Vec<(u32, [f32; 3])>) = hits
                    .iter()
                    .enumerate()
                    .filter_map(|(i, h)| h.map(|h| (i, (h.triangle, h.bary))))
                    .unzip();
                let mut found = vec![None; queries.len()];
                evaluate(&queries, &mut found);
                for (&i, s) in slots.iter().zip(found) {
                    values[i] = s;
                }
            });
        if let (0, Some(normals)) = (k, normals) {
            // The first sample's points, once per texel: a regular grid over the atlas. Where
            // the sample says the height is flat the normal is the geometric one, (0, 0, 1).
            normal
                .par_chunks_mut(size * BATCH_ROWS)
                .zip(hits.par_chunks(size * BATCH_ROWS))
                .zip(values.par_chunks(size * BATCH_ROWS))
                .for_each(|((normal, hits), values)| {
                    let (slots, queries): (Vec<usize>, Vec<(u32, [f32; 3])>) = hits
                        .iter()
                        .zip(values)
                        .enumerate()
                        .filter_map(|(i, (h, v))| {
                            v.as_ref().filter(|s| s.relief)?;
                            h.map(|h| (i, (h.triangle, h.bary)))
                        })
                        .unzip();
                    let mut found = vec![[0.0, 0.0, 1.0]; queries.len()];
                    normals(&queries, &mut found);
                    for (i, n) in slots.into_iter().zip(found) {
                        normal[i] = n;
                    }
                });
        }
        for (acc, v) in sum.iter_mut().zip(values) {
            if let Some(s) = v {
                for k in 0..3 {
                    acc.0[k] += s.colour[k];
                }
                acc.3[0] += s.height;
                acc.3[1] += s.roughness;
                acc.3[2] += s.metallic;
                acc.1 += 1;
                acc.2.get_or_insert(s);
            }
        }
    }
    let id = |x: u32| if x == u32::MAX { -1.0 } else { x as f32 };
    let mut texels = vec![None; sum.len()];
    for (i, (colour, n, first, mat)) in sum.into_iter().enumerate() {
        if let Some(s) = first {
            let n = n as f32;
            texels[i] = Some(Texel {
                colour: colour.map(|c| c / n),
                field: s.field,
                region: id(s.region),
                label: id(s.label),
                height: mat[0] / n,
                roughness: mat[1] / n,
                metallic: mat[2] / n,
                normal: normal[i],
            });
        }
    }
    texels
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_stay_in_the_texel_and_spread() {
        for n in [1, 2, 4, 9, 16] {
            let o = sample_offsets(n);
            assert_eq!(o.len(), n);
            assert!(
                o.iter()
                    .all(|p| (0.0..1.0).contains(&p.x) && (0.0..1.0).contains(&p.y))
            );
            let mean = o.iter().copied().sum::<Vec2>() / n as f32;
            assert!((mean - Vec2::splat(0.5)).length() < 0.15, "{n}: {mean}");
        }
    }

    #[test]
    fn constant_texture_bakes_constant_and_fills_gutters() {
        let uvs = [
            Vec2::new(0.25, 0.25),
            Vec2::new(0.75, 0.25),
            Vec2::new(0.5, 0.75),
        ];
        let sample = Sample {
            colour: [0.2, 0.4, 0.6],
            field: -1.0,
            region: 0,
            label: 3,
            weight: 1.0,
            ..Sample::default()
        };
        let constant = |q: &[(u32, [f32; 3])], out: &mut [Option<Sample>]| {
            assert_eq!(q.len(), out.len());
            out.fill(Some(sample));
        };
        let keep = Keep {
            texels: true,
            id: true,
            ..Keep::default()
        };
        let baked = bake(&uvs, &[[0, 1, 2]], 32, 4, keep, &constant, None, &|_| {}).unwrap();
        let covered = baked.coverage.iter().filter(|&&c| c).count();
        // Half of a 16 × 16 texel triangle, plus the conservative rim.
        assert!((128..200).contains(&covered), "{covered}");
        for t in &baked.texels {
            for k in 0..3 {
                assert!((t.colour[k] - sample.colour[k]).abs() < 1e-6);
            }
            assert_eq!(t.label, 3.0);
        }
        // The encoded maps agree with the texels, gutters included; maps not kept are empty.
        let srgb = crate::maps::encode_srgb(sample.colour);
        assert!(baked.base_colour.iter().all(|&c| c == srgb));
        assert!(baked.id.iter().all(|&c| c == crate::maps::id_colour(3)));
        assert!(baked.normal.is_empty() && baked.height.is_empty());
        let nothing = |_: &[(u32, [f32; 3])], out: &mut [Option<Sample>]| out.fill(None);
        assert!(bake(&uvs, &[[0, 1, 2]], 32, 1, keep, &nothing, None, &|_| {}).is_err());
    }
}

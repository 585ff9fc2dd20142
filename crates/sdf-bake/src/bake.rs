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

/// A baked atlas.
pub struct Baked {
    /// Texels, row-major, gutters dilated.
    pub texels: Vec<Texel>,
    /// Whether a triangle covers or touches the texel (before dilation).
    pub coverage: Vec<bool>,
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

/// Bakes into a `size × size` atlas laid out by `uvs` / `triangles`. `tick(rows)` reports
/// progress.
pub fn bake(
    uvs: &[Vec2],
    triangles: &[[u32; 3]],
    size: usize,
    samples: usize,
    evaluate: &Evaluate,
    normals: Option<&Normals>,
    tick: &(dyn Fn(usize) + Sync),
) -> Result<Baked> {
    let offsets = sample_offsets(samples);
    let buckets = raster::bucket_triangles(uvs, triangles, size);
    // Filled in parallel: at 4096² this is 400 MB, whose first touch alone took a serial
    // 20–80 ms.
    let mut texels: Vec<Texel> = (0..size * size)
        .into_par_iter()
        .map(|_| Texel::default())
        .collect();
    let mut coverage = vec![false; size * size];
    // Bands run in parallel too, so one band's (serial) rasterisation overlaps another's
    // evaluation. Each band writes only its own rows and its batches are fixed by the band,
    // so the result does not depend on the thread count.
    texels
        .par_chunks_mut(size * raster::BAND)
        .zip(coverage.par_chunks_mut(size * raster::BAND))
        .zip(buckets.par_iter())
        .enumerate()
        .for_each(|(band, ((texels, coverage), candidates))| {
            let y0 = band * raster::BAND;
            let rows = raster::BAND.min(size - y0);
            bake_band(
                uvs,
                triangles,
                candidates,
                size,
                (y0, rows),
                &offsets,
                evaluate,
                normals,
                texels,
                coverage,
            );
            tick(rows);
        });
    if !coverage.iter().any(|&c| c) {
        bail!("no texel is covered: the UV layout is empty or degenerate");
    }
    // Gutters: dilate until the charts meet, so bilinear and mipmapped lookups never mix in
    // anything but the chart's own colours.
    let mut filled = coverage.clone();
    raster::dilate(&mut texels, &mut filled, size, usize::MAX);
    Ok(Baked { texels, coverage })
}

/// Bakes the rows `y0..y0 + rows` into `texels` / `coverage` (that band's rows only).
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
    texels: &mut [Texel],
    coverage: &mut [bool],
) {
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
    for (i, (colour, n, first, mat)) in sum.into_iter().enumerate() {
        if let Some(s) = first {
            let id = |x: u32| if x == u32::MAX { -1.0 } else { x as f32 };
            let n = n as f32;
            texels[i] = Texel {
                colour: colour.map(|c| c / n),
                field: s.field,
                region: id(s.region),
                label: id(s.label),
                height: mat[0] / n,
                roughness: mat[1] / n,
                metallic: mat[2] / n,
                normal: normal[i],
            };
            coverage[i] = true;
        }
    }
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
        let baked = bake(&uvs, &[[0, 1, 2]], 32, 4, &constant, None, &|_| {}).unwrap();
        let covered = baked.coverage.iter().filter(|&&c| c).count();
        // Half of a 16 × 16 texel triangle, plus the conservative rim.
        assert!((128..200).contains(&covered), "{covered}");
        for t in &baked.texels {
            for k in 0..3 {
                assert!((t.colour[k] - sample.colour[k]).abs() < 1e-6);
            }
            assert_eq!(t.label, 3.0);
        }
        let nothing = |_: &[(u32, [f32; 3])], out: &mut [Option<Sample>]| out.fill(None);
        assert!(bake(&uvs, &[[0, 1, 2]], 32, 1, &nothing, None, &|_| {}).is_err());
    }
}

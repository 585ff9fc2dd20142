//! From a validated [`PresetSpec`] to a texture: points, mesh, labels, styles, and the
//! labelling shared by flat meshes and surface graphs.

use super::schema::*;
use super::validate::rekey;
use super::{BuildOptions, STREAM_LABELS, STREAM_POINTS, Stages};
use crate::cells::voronoi_cells;
use crate::error::{Error, Result};
use crate::field::FieldParams;
use crate::flat::FlatTexture;
use crate::geom::Position;
use crate::label::{self, LabelGraph};
use crate::maps::{MapSpec, ScalarMap};
use crate::material::{MapParams, Material, MaterialBand};
use crate::mesh::{FaceLocator, Mesh, delaunay};
use crate::points::{self, Domain, PointSet};
use crate::region::Labels;
use crate::style::{Band, Style, parse_hex_colour};
use crate::texture::{Texture, TextureParams};
use glam::Vec2;
use rand::SeedableRng;
use sdf_io::Folder;

impl PresetSpec {
    /// Typical point spacing, in units of the texture width (flat) or of the square root of
    /// the surface area (surfaces).
    pub fn spacing(&self) -> f32 {
        match &self.points {
            PointsSpec::Poisson {
                spacing,
                density,
                sparse,
                ..
            } => spacing * if density.is_some() { *sparse } else { 1.0 },
            PointsSpec::Uniform { spacing } | PointsSpec::Grid { spacing, .. } => *spacing,
            PointsSpec::SineRows {
                width,
                height,
                step,
                ..
            } => width.max(*height + step.max(0.0) * 10.0),
        }
    }

    /// The random stream labelling draws from for `seed`.
    pub fn label_rng(seed: u64) -> rand_pcg::Pcg64Mcg {
        rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ STREAM_LABELS)
    }

    /// Whether the preset builds its own mesh (smooth Voronoi cells), which only exists flat.
    pub fn is_flat_only(&self) -> bool {
        matches!(self.mesh, MeshSpec::VoronoiCells { .. }) || matches!(self.labels, LabelSpec::Rows)
    }

    /// What of this preset a surface does not use, one phrase each: a surface spreads its
    /// points evenly by relaxation at the preset's spacing, so density maps, boundary rings
    /// and other point layouts of the flat square have no effect there.
    pub fn surface_ignores(&self) -> Vec<&'static str> {
        let mut ignored = Vec::new();
        match &self.points {
            PointsSpec::Poisson { density, rings, .. } => {
                if density.is_some() {
                    ignored.push("points.density (a map of the flat square)");
                }
                if rings.is_some() {
                    ignored.push("points.rings (circles in the flat square)");
                }
            }
            PointsSpec::Uniform { .. } => ignored.push("points.kind = \"uniform\""),
            PointsSpec::Grid { .. } => ignored.push("points.kind = \"grid\""),
            PointsSpec::SineRows { .. } => ignored.push("points.kind = \"sine-rows\""),
        }
        ignored
    }

    /// The texture parameters.
    pub fn texture_params(&self) -> TextureParams {
        TextureParams {
            field: FieldParams {
                m: self.field.m,
                trim: self.field.trim,
                window: self.field.window,
            },
            blend: self.field.blend,
            offset: self.field.offset,
            maps: MapParams {
                depth: self.material.depth,
                blend: self.material.blend,
            },
        }
    }

    /// The styles and background colour.
    pub fn styles(&self) -> Result<(Vec<Style>, [f32; 3])> {
        let styles = self
            .style
            .iter()
            .map(|s| {
                Ok(Style {
                    fill: parse_hex_colour(&s.fill)?,
                    variation: s.variation,
                    offset: s.offset,
                    bands: s
                        .bands
                        .iter()
                        .map(|b| {
                            Ok(Band {
                                at: b.at,
                                colour: parse_hex_colour(&b.colour)?,
                                soft: b.soft.max(0.0),
                            })
                        })
                        .collect::<Result<_>>()?,
                    material: Material {
                        height: s.material.height,
                        roughness: s.material.roughness,
                        metallic: s.material.metallic,
                        roughness_variation: s.material.roughness_variation,
                        bands: s
                            .material
                            .bands
                            .iter()
                            .map(|b| MaterialBand {
                                at: b.at,
                                soft: b.soft,
                                height: b.height,
                                roughness: b.roughness,
                                metallic: b.metallic,
                            })
                            .collect(),
                    },
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let background = match &self.background {
            Some(c) => parse_hex_colour(c)?,
            None => styles.first().map_or([0.0; 3], |s| s.fill),
        };
        Ok((styles, background))
    }

    /// Builds the flat texture.
    pub fn build_flat(&self, base: Option<&Folder>, options: &BuildOptions) -> Result<FlatTexture> {
        self.build_flat_timed(base, options, &mut Stages::default())
    }

    /// Builds the flat texture, recording how long each stage took.
    pub fn build_flat_timed(
        &self,
        base: Option<&Folder>,
        options: &BuildOptions,
        stages: &mut Stages,
    ) -> Result<FlatTexture> {
        self.validate()?;
        let spacing = self.spacing();
        let site_spacing = match &self.labels {
            LabelSpec::Voronoi { site_spacing, .. } => *site_spacing,
            _ => 0.0,
        };
        // Ghosts and margins reach past every window and support ring near the square.
        let margin = if options.tileable {
            8.0 * spacing
        } else {
            4.0 * spacing
        }
        .max(0.5 * site_spacing)
        .clamp(0.03, 0.5);
        let domain = Domain {
            periodic: options.tileable,
            margin,
        };
        let mut clock = std::time::Instant::now();
        let mut lap = |name: &'static str, stages: &mut Stages| {
            stages.0.push((name, clock.elapsed()));
            clock = std::time::Instant::now();
        };
        let set = self.points(domain, base, options.seed)?;
        lap("points", stages);
        let (mesh, labels) = self.mesh_and_labels(&set, base, options.seed)?;
        lap("mesh+labels", stages);
        let (styles, background) = self.styles()?;
        // The locator needs only the mesh: built while the regions are.
        let (texture, locator) = Texture::new_alongside(
            mesh,
            labels,
            styles,
            background,
            self.texture_params(),
            options.seed,
            FaceLocator::new,
        )?;
        lap("regions+index+locator", stages);
        let flat = FlatTexture::with_locator(texture, locator, options.tileable);
        Ok(flat)
    }

    fn points(&self, domain: Domain, base: Option<&Folder>, seed: u64) -> Result<PointSet> {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ STREAM_POINTS);
        let (mut pts, mut tags) = match &self.points {
            PointsSpec::Poisson {
                spacing,
                density,
                sparse,
                ..
            } => {
                let map = density
                    .as_ref()
                    .map(|d| ScalarMap::load(d, base, seed))
                    .transpose()?;
                let pts = points::poisson(
                    domain,
                    *spacing,
                    map.as_ref().map(|m| (m, *sparse)),
                    &mut rng,
                )
                .map_err(rekey("points.spacing", *spacing))?;
                let n = pts.len();
                (pts, vec![0; n])
            }
            PointsSpec::Uniform { spacing } => {
                if !(spacing.is_finite() && *spacing > 0.0) {
                    return Err(Error::param("spacing", "must be > 0"));
                }
                let side = if domain.periodic {
                    1.0
                } else {
                    1.0 + 2.0 * domain.margin
                };
                let count = (0.7 * side * side / (spacing * spacing)) as usize;
                let pts = points::uniform(domain, count, &mut rng)
                    .map_err(rekey("points.spacing", *spacing))?;
                (pts, vec![0; count])
            }
            PointsSpec::Grid { spacing, jitter } => {
                points::grid(domain, *spacing, *jitter, &mut rng)
                    .map_err(rekey("points.spacing", *spacing))?
            }
            PointsSpec::SineRows {
                width,
                height,
                step,
                frequency,
                amplitude,
            } => points::sine_rows(domain, *width, *height, *step, *frequency, *amplitude)
                .map_err(|e| match e {
                    Error::InvalidParameter { reason, .. } => Error::param(
                        "points.width",
                        format!("{width} (with points.height = {height}) {reason}"),
                    ),
                    other => other,
                })?,
        };
        if let PointsSpec::Poisson {
            spacing,
            rings: Some(r),
            ..
        } = &self.points
        {
            points::add_rings(
                &mut pts,
                &mut tags,
                Vec2::from(r.centre),
                r.radius,
                r.count,
                *spacing,
            )
            .map_err(rekey("points.rings.radius", r.radius))?;
        }
        Ok(points::finish(pts, tags, domain))
    }

    fn mesh_and_labels(
        &self,
        set: &PointSet,
        base: Option<&Folder>,
        seed: u64,
    ) -> Result<(Mesh<Vec2>, Labels)> {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ STREAM_LABELS);
        if let MeshSpec::VoronoiCells { shrink } = self.mesh {
            if !matches!(self.labels, LabelSpec::Cells) {
                return Err(Error::param(
                    "labels.kind",
                    "a voronoi-cells mesh takes kind = \"cells\"",
                ));
            }
            return voronoi_cells(set, shrink);
        }
        let mesh = delaunay(&set.points, Some(set.canonical.clone()))?;
        let graph = LabelGraph::from_mesh(&mesh, set.n_canonical);
        let maps = |map: &MapSpec| -> Result<Vec<f32>> {
            let m = ScalarMap::load(map, base, seed)?;
            Ok(graph.positions().iter().map(|&p| m.sample(p)).collect())
        };
        // Branching terminals inside the visible square, so the tree shows.
        let visible = |p: Vec2| (0.05..=0.95).contains(&p.x) && (0.05..=0.95).contains(&p.y);
        let mut labels = self.label_graph(
            &graph,
            Some(&set.tags[..set.n_canonical]),
            &maps,
            &visible,
            &mut rng,
        )?;
        // Boundary rings: the outer ring and everything outside it are background.
        if let PointsSpec::Poisson { rings: Some(r), .. } = &self.points {
            let c = Vec2::from(r.centre);
            for v in 0..set.n_canonical {
                if set.tags[v] == 1 || (set.points[v] - c).length() > r.radius {
                    labels.label[v] = 0;
                    labels.style[v] = 0;
                }
            }
        }
        if let LabelSpec::Random { mask: Some(m), .. } = &self.labels {
            let c = Vec2::from(m.centre);
            for v in 0..set.n_canonical {
                if (set.points[v] - c).length() > m.radius {
                    labels.label[v] = 0;
                    labels.style[v] = 0;
                }
            }
        }
        // Ghosts copy their originals.
        let full = Labels {
            label: set
                .canonical
                .iter()
                .map(|&c| labels.label[c as usize])
                .collect(),
            style: set
                .canonical
                .iter()
                .map(|&c| labels.style[c as usize])
                .collect(),
        };
        Ok((mesh, full))
    }

    /// Labels the vertices of `graph` as the preset's `[labels]` says; the same code labels
    /// flat meshes and surface graphs. `tags`: per-vertex tags (grid rows) where the points
    /// have them; `maps`: the value of a scalar map at every vertex; `visible`: where
    /// branching terminals may go.
    pub fn label_graph<P: Position>(
        &self,
        graph: &LabelGraph<P>,
        tags: Option<&[u32]>,
        maps: &dyn Fn(&MapSpec) -> Result<Vec<f32>>,
        visible: &dyn Fn(P) -> bool,
        rng: &mut rand_pcg::Pcg64Mcg,
    ) -> Result<Labels> {
        let n_styles = self.style.len();
        let labels = match &self.labels {
            LabelSpec::Random { p, .. } => {
                if !(0.0..=1.0).contains(p) {
                    return Err(Error::param("labels.p", "must be in [0, 1]"));
                }
                label::random_binary(graph, *p, rng)
            }
            LabelSpec::Spots {
                size,
                size_map,
                size_min,
            } => {
                if *size == 0 || *size > 100_000 {
                    return Err(Error::param("labels.size", "must be between 1 and 100000"));
                }
                match size_map {
                    None => label::grow_clusters(graph, |_| *size as usize, true, rng),
                    Some(map) => {
                        let v = maps(map)?;
                        let (lo, hi) = (*size_min as f32, *size as f32);
                        label::grow_clusters(
                            graph,
                            |s| (lo + (hi - lo) * v[s as usize]).round() as usize,
                            true,
                            rng,
                        )
                    }
                }
            }
            LabelSpec::Stripes { length } => {
                if *length == 0 || *length > 100_000 {
                    return Err(Error::param(
                        "labels.length",
                        "must be between 1 and 100000",
                    ));
                }
                label::grow_clusters(graph, |_| *length as usize, false, rng)
            }
            LabelSpec::Clusters { centres } => {
                if *centres == 0 {
                    return Err(Error::param("labels.centres", "must be at least 1"));
                }
                label::round_robin(graph, *centres as usize, n_styles, rng)
            }
            LabelSpec::Branching {
                terminals,
                thickness,
            } => {
                use rand::seq::index::sample;
                let n = graph.len();
                let k = (*terminals as usize).min(n);
                let inside: Vec<u32> = (0..n as u32)
                    .filter(|&v| visible(graph.positions()[v as usize]))
                    .collect();
                let pool = if inside.len() >= k {
                    inside
                } else {
                    (0..n as u32).collect()
                };
                let picks: Vec<u32> = sample(rng, pool.len(), k)
                    .into_iter()
                    .map(|i| pool[i])
                    .collect();
                label::branching(graph, &picks, *thickness)
            }
            LabelSpec::Voronoi {
                site_spacing,
                width,
            } => {
                if site_spacing.is_nan() || *site_spacing <= 0.0 {
                    return Err(Error::param("labels.site-spacing", "must be > 0"));
                }
                label::voronoi(graph, *site_spacing, *width, rng)
            }
            LabelSpec::Unique => label::unique(graph),
            LabelSpec::Bands { direction, width } => {
                if width.is_nan() || *width <= 0.0 {
                    return Err(Error::param("labels.width", "must be > 0"));
                }
                label::bands(graph, *direction, *width, n_styles)
            }
            LabelSpec::Rows => match tags {
                Some(t) => label::by_tag(t, n_styles),
                None => {
                    return Err(Error::param(
                        "labels.kind",
                        "\"rows\" needs row points (points kind = \"sine-rows\")",
                    ));
                }
            },
            LabelSpec::Image { map, threshold } => label::threshold(&maps(map)?, *threshold),
            LabelSpec::ImageProbability { map } => label::probabilistic(&maps(map)?, rng),
            LabelSpec::Cells => {
                return Err(Error::param(
                    "labels.kind",
                    "\"cells\" needs mesh kind = \"voronoi-cells\"",
                ));
            }
        };
        Ok(labels)
    }
}

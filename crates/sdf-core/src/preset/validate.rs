//! Limits on preset values and [`PresetSpec::validate`], which names every bad value by
//! its `--set` key.

#[cfg(doc)]
use super::Preset;
use super::schema::*;
use crate::error::{Error, Result, finite, in_range};
use crate::style::parse_hex_colour;
use glam::Vec2;

/// Largest point spacing, sine-row column width, row height and row step, in units of the
/// unit square: a Poisson set this sparse has about 0.7 / 0.5² ≈ 3 points there, and sparser
/// ones leave too few to triangulate (and, past √2, sized the sampler's search grid from
/// spacing / cell and asked for terabytes).
pub const MAX_SPACING: f32 = 0.5;

/// Largest Voronoi site spacing: one site already claims the whole texture.
pub const MAX_SITE_SPACING: f32 = 1.0;

/// Largest ring radius: a ring this wide lies far outside the texture (at most 2 units
/// across) wherever it is centred near it, and the ring points grow with the radius.
pub const MAX_RING_RADIUS: f32 = 10.0;

/// Largest coordinate of a ring or mask centre and sine-row
/// amplitude: far beyond the texture, while sums of squares stay well inside f32.
pub const MAX_CENTRE: f32 = 1000.0;

/// Most bands per unit of length (`|direction| / width`): far narrower than any point
/// spacing, and it keeps band numbers within a label's range.
pub const MAX_BANDS: f32 = 1.0e6;

/// The error for a spacing-like `key` of `value` above `max`; `what` are the things it spaces.
pub(super) fn too_sparse(key: &str, value: f32, max: f32, what: &str) -> Error {
    Error::param(
        key,
        format!("{value} leaves fewer than {what} in the unit square; use at most {max}"),
    )
}

/// `v` must be finite and in `(0, max]`; `what`: what a larger one leaves too few of.
pub(super) fn spacing_in_range(key: &str, v: f32, max: f32, what: &str) -> Result<()> {
    if finite(key, v)? <= 0.0 {
        return Err(Error::param(key, format!("{v} must be > 0")));
    }
    if v > max {
        return Err(too_sparse(key, v, max, what));
    }
    Ok(())
}

/// How deep inside a region (in point spacings) a band may reach without creasing: deeper,
/// `dN` stops being a distance (the far contour's segment windows fade and `dN` runs off
/// toward −∞ within a fraction of a spacing), so a band still changing there is squeezed into
/// that sliver and creases the relief and the colour (docs/smoothness.md). Every built-in
/// preset keeps within it ([`PresetSpec::deep_bands`]); a finer `points.spacing` brings the
/// limit closer, so it is reported rather than refused.
pub const MAX_BAND_DEPTH: f32 = 1.5;

pub(super) fn not_a_colour(c: &str) -> String {
    format!("`{c}` is not a #rrggbb colour")
}

/// Renames a point generator's error (they name their own argument) to the preset key.
pub(super) fn rekey(key: &str, value: f32) -> impl Fn(Error) -> Error + '_ {
    move |e| match e {
        Error::InvalidParameter { reason, .. } => Error::param(key, format!("{value} {reason}")),
        other => other,
    }
}

impl PresetSpec {
    /// Checks every parameter that does not depend on the build (the point-count limit
    /// does, on the domain: [`PresetSpec::build_flat`] checks it), naming each by its
    /// `--set` key. [`Preset::spec`] calls this; specs built by hand should too.
    pub fn validate(&self) -> Result<()> {
        let pair = |key: &str, p: &[f32; 2]| -> Result<()> {
            for (i, &c) in p.iter().enumerate() {
                in_range(&format!("{key}.{i}"), c, -MAX_CENTRE, MAX_CENTRE)?;
            }
            Ok(())
        };
        let points = "about 3 points";
        match &self.points {
            PointsSpec::Poisson {
                spacing,
                density,
                sparse,
                rings,
            } => {
                spacing_in_range("points.spacing", *spacing, MAX_SPACING, points)?;
                finite("points.sparse", *sparse)?;
                if let Some(d) = density {
                    in_range("points.sparse", *sparse, 1.0, 20.0)?;
                    d.validate("points.density")?;
                }
                if let Some(r) = rings {
                    pair("points.rings.centre", &r.centre)?;
                    let radius = finite("points.rings.radius", r.radius)?;
                    if !(radius > 0.0 && radius <= MAX_RING_RADIUS) {
                        return Err(Error::param(
                            "points.rings.radius",
                            format!(
                                "{radius} is out of range: must be > 0 and at most \
                                 {MAX_RING_RADIUS} (a wider ring lies far outside the texture)"
                            ),
                        ));
                    }
                    if !(1..=2).contains(&r.count) {
                        return Err(Error::param("points.rings.count", "must be 1 or 2"));
                    }
                }
            }
            PointsSpec::Uniform { spacing } => {
                spacing_in_range("points.spacing", *spacing, MAX_SPACING, points)?;
            }
            PointsSpec::Grid { spacing, jitter } => {
                spacing_in_range("points.spacing", *spacing, MAX_SPACING, "4 points")?;
                finite("points.jitter", *jitter)?;
            }
            PointsSpec::SineRows {
                width,
                height,
                step,
                frequency,
                amplitude,
            } => {
                spacing_in_range("points.width", *width, MAX_SPACING, "2 columns")?;
                spacing_in_range("points.height", *height, MAX_SPACING, "2 rows")?;
                finite("points.step", *step)?;
                if *step > MAX_SPACING {
                    return Err(too_sparse("points.step", *step, MAX_SPACING, "3 rows"));
                }
                if height + step * 10.0 <= 0.0 {
                    return Err(Error::param(
                        "points.step",
                        format!(
                            "{step} shrinks the rows to nothing: points.height + 10 · \
                             points.step must be > 0"
                        ),
                    ));
                }
                finite("points.frequency", *frequency)?;
                // Far beyond the texture, the rows' points lose the precision to stay apart.
                in_range("points.amplitude", *amplitude, -MAX_CENTRE, MAX_CENTRE)?;
            }
        }
        if let MeshSpec::VoronoiCells { shrink } = self.mesh
            && !(0.0..0.95).contains(&finite("mesh.shrink", shrink)?)
        {
            return Err(Error::param("mesh.shrink", "must be in [0, 0.95)"));
        }
        match &self.labels {
            LabelSpec::Random { p, mask } => {
                in_range("labels.p", *p, 0.0, 1.0)?;
                if let Some(m) = mask {
                    pair("labels.mask.centre", &m.centre)?;
                    finite("labels.mask.radius", m.radius)?;
                }
            }
            LabelSpec::Spots {
                size,
                size_map,
                size_min,
            } => {
                // The work does not grow with the size (each point joins one cluster), but
                // a spot of more than 100000 points is a mistake.
                for (key, v) in [("labels.size", *size), ("labels.size-min", *size_min)] {
                    if v > 100_000 || (key == "labels.size" && v == 0) {
                        return Err(Error::param(
                            key,
                            format!("{v} is out of range: must be between 1 and 100000"),
                        ));
                    }
                }
                if let Some(m) = size_map {
                    m.validate("labels.size-map")?;
                }
            }
            LabelSpec::Stripes { length } => {
                if *length == 0 || *length > 100_000 {
                    return Err(Error::param(
                        "labels.length",
                        format!("{length} is out of range: must be between 1 and 100000"),
                    ));
                }
            }
            // More centres than points means one cluster per point.
            LabelSpec::Clusters { centres } => {
                if *centres == 0 {
                    return Err(Error::param("labels.centres", "must be at least 1"));
                }
            }
            // More terminals than points means every point; any thickness costs one pass.
            LabelSpec::Branching { .. } => {}
            // Any width costs at most what fills the cells.
            LabelSpec::Voronoi { site_spacing, .. } => {
                spacing_in_range(
                    "labels.site-spacing",
                    *site_spacing,
                    MAX_SITE_SPACING,
                    "2 cells",
                )?;
            }
            LabelSpec::Bands { direction, width } => {
                for (i, &d) in direction.iter().enumerate() {
                    in_range(&format!("labels.direction.{i}"), d, -MAX_BANDS, MAX_BANDS)?;
                }
                // A width wider than the texture is one band.
                if finite("labels.width", *width)? <= 0.0 {
                    return Err(Error::param("labels.width", format!("{width} must be > 0")));
                }
                let length = Vec2::new(direction[0], direction[1]).length() + direction[2].abs();
                if length > MAX_BANDS * width {
                    return Err(Error::param(
                        "labels.width",
                        format!(
                            "{width} makes more than {MAX_BANDS} bands per unit (along \
                             labels.direction); use at least {}",
                            length / MAX_BANDS
                        ),
                    ));
                }
            }
            LabelSpec::Image { map, threshold } => {
                map.validate("labels.map")?;
                finite("labels.threshold", *threshold)?;
            }
            LabelSpec::ImageProbability { map } => map.validate("labels.map")?,
            LabelSpec::Unique | LabelSpec::Rows | LabelSpec::Cells => {}
        }
        // The texture checks these too, but by their bare names.
        let f = &self.field;
        in_range("field.m", f.m, 1.0, 32.0)?;
        in_range("field.window", f.window, 1.0, 16.0)?;
        if finite("field.blend", f.blend)? < 0.0 {
            return Err(Error::param("field.blend", "must be >= 0"));
        }
        finite("field.offset", f.offset)?;
        if let Some(c) = &self.background {
            parse_hex_colour(c).map_err(|_| Error::param("background", not_a_colour(c)))?;
        }
        for (i, st) in self.style.iter().enumerate() {
            let key = format!("style.{i}");
            parse_hex_colour(&st.fill)
                .map_err(|_| Error::param(&format!("{key}.fill"), not_a_colour(&st.fill)))?;
            finite(&format!("{key}.variation"), st.variation)?;
            finite(&format!("{key}.offset"), st.offset)?;
            for (j, b) in st.bands.iter().enumerate() {
                let key = format!("{key}.bands.{j}");
                parse_hex_colour(&b.colour)
                    .map_err(|_| Error::param(&format!("{key}.colour"), not_a_colour(&b.colour)))?;
                finite(&format!("{key}.at"), b.at)?;
                finite(&format!("{key}.soft"), b.soft)?;
            }
            let m = &st.material;
            let key = format!("{key}.material");
            for (name, v) in [
                ("height", m.height),
                ("roughness", m.roughness),
                ("metallic", m.metallic),
            ] {
                in_range(&format!("{key}.{name}"), v, 0.0, 1.0)?;
            }
            in_range(
                &format!("{key}.roughness-variation"),
                m.roughness_variation,
                0.0,
                1.0,
            )?;
            for (j, b) in m.bands.iter().enumerate() {
                let key = format!("{key}.bands.{j}");
                finite(&format!("{key}.at"), b.at)?;
                if finite(&format!("{key}.soft"), b.soft)? <= 0.0 {
                    return Err(Error::param(
                        &format!("{key}.soft"),
                        "must be > 0 (a hard step would crease the relief)",
                    ));
                }
                for (name, v) in [
                    ("height", b.height),
                    ("roughness", b.roughness),
                    ("metallic", b.metallic),
                ] {
                    if let Some(v) = v {
                        in_range(&format!("{key}.{name}"), v, 0.0, 1.0)?;
                    }
                }
            }
        }
        let mat = &self.material;
        if finite("material.depth", mat.depth)? < 0.0 {
            return Err(Error::param("material.depth", "must be >= 0"));
        }
        if finite("material.blend", mat.blend)? < 0.0 {
            return Err(Error::param("material.blend", "must be >= 0"));
        }
        Ok(())
    }

    /// The bands (colour and material, by `--set` key) that reach deeper inside their region
    /// than [`MAX_BAND_DEPTH`] spacings, with how deep, in spacings: they crease there.
    pub fn deep_bands(&self) -> Vec<(String, f32)> {
        let spacing = self.spacing();
        let mut deep = Vec::new();
        for (i, st) in self.style.iter().enumerate() {
            let offset = self.field.offset + st.offset;
            let colour = st.bands.iter().map(|b| (b.at, b.soft.max(0.0)));
            let material = st.material.bands.iter().map(|b| (b.at, b.soft));
            let keys = (0..st.bands.len())
                .map(|j| format!("style.{i}.bands.{j}"))
                .chain(
                    (0..st.material.bands.len()).map(|j| format!("style.{i}.material.bands.{j}")),
                );
            for (key, (at, soft)) in keys.zip(colour.chain(material)) {
                let depth = -(at - soft / 2.0 + offset) / spacing;
                if depth > MAX_BAND_DEPTH {
                    deep.push((key, depth));
                }
            }
        }
        deep
    }
}

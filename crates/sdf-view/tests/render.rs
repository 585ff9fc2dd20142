//! Analytic scenes: textured quad through the albedo AOV, white furnace, determinism.

use std::sync::{Arc, Mutex};

use glam::{Vec2, Vec3, Vec4};
use sdf_view::{
    Albedo, BakedAlbedo, Camera, ColourSpace, GgxMode, Image, Lights, Material, Model,
    RenderSettings, Scene, Sky, SurfaceInteraction, Texture, TextureRef, Triangle, UV_SLOTS,
    WrapMode, render, render_albedo, render_albedo_samples,
};

fn quad(z: f32, half: f32, material: u32) -> Vec<Triangle> {
    // Corners CCW seen from +Z, uv (0,0) at the top-left (glTF orientation).
    let p = [
        Vec3::new(-half, -half, z),
        Vec3::new(half, -half, z),
        Vec3::new(half, half, z),
        Vec3::new(-half, half, z),
    ];
    let uv = [
        Vec2::new(0.0, 1.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(0.0, 0.0),
    ];
    let t = |a: usize, b: usize, c: usize| Triangle {
        p: [p[a], p[b], p[c]],
        n: [Vec3::Z; 3],
        uv: [[uv[a], uv[b], uv[c]]; UV_SLOTS],
        t: Default::default(),
        material,
    };
    vec![t(0, 1, 2), t(0, 2, 3)]
}

fn sphere(centre: Vec3, r: f32, seg: u32, rings: u32, material: u32) -> Vec<Triangle> {
    let pt = |i: u32, j: u32| {
        let th = std::f32::consts::PI * j as f32 / rings as f32;
        let ph = 2.0 * std::f32::consts::PI * i as f32 / seg as f32;
        Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin())
    };
    let mut out = Vec::new();
    for j in 0..rings {
        for i in 0..seg {
            let (a, b, c, d) = (pt(i, j), pt(i + 1, j), pt(i + 1, j + 1), pt(i, j + 1));
            for tri in [[a, c, b], [a, d, c]] {
                if (tri[0] - tri[1]).cross(tri[0] - tri[2]).length() < 1e-9 {
                    continue;
                }
                out.push(Triangle {
                    p: tri.map(|v| centre + r * v),
                    n: tri,
                    uv: [[Vec2::ZERO; 3]; UV_SLOTS],
                    t: Default::default(),
                    material,
                });
            }
        }
    }
    out
}

/// Close view of the unit sphere at (0, 1, 0) on the floor: only sphere and floor in frame.
fn close_camera(w: u32, h: u32) -> Camera {
    Camera::look_at(
        Vec3::new(0.0, 3.5, 2.5),
        Vec3::new(0.0, 0.5, 0.0),
        Vec3::Y,
        45.0,
        w,
        h,
    )
    .unwrap()
}

/// Fraction of pixel centres that hit geometry.
fn coverage(scene: &Scene, cam: &Camera) -> f64 {
    let mut hits = 0;
    for y in 0..cam.height {
        for x in 0..cam.width {
            if scene
                .intersect(&cam.generate_ray(x as f32 + 0.5, y as f32 + 0.5))
                .is_some()
            {
                hits += 1;
            }
        }
    }
    hits as f64 / (cam.width * cam.height) as f64
}

fn white() -> Material {
    Material {
        base_colour: Vec4::ONE,
        ..Material::default()
    }
}

fn test_texture(w: u32, h: u32) -> Image {
    let mut data = Vec::new();
    for y in 0..h {
        for x in 0..w {
            data.extend_from_slice(&[
                (x * 255 / (w - 1)) as u8,
                (y * 255 / (h - 1)) as u8,
                ((x * 7 + y * 13) % 256) as u8,
                255,
            ]);
        }
    }
    Image::from_rgba8(w, h, &data, ColourSpace::Srgb)
}

#[test]
fn textured_quad_albedo_aov_returns_the_texture() {
    let (w, h) = (24u32, 16u32);
    let img = Arc::new(test_texture(w, h));
    let mut tex = Texture::new(img.clone());
    tex.wrap_s = WrapMode::ClampToEdge;
    tex.wrap_t = WrapMode::ClampToEdge;
    // Quad 3 x 2 at distance 1 with a vertical fov of 90° fills the 24x16 frame exactly.
    let mut tris = quad(0.0, 1.0, 0);
    for t in &mut tris {
        for p in &mut t.p {
            p.x *= 1.5;
        }
    }
    let model = Model {
        triangles: tris,
        materials: vec![Material {
            base_colour: Vec4::ONE,
            base_colour_texture: Some(TextureRef::new(0, 0)),
            ..Material::default()
        }],
        textures: vec![tex],
        warnings: vec![],
    };
    let scene = Scene::new(model);
    let cam = Camera::look_at(Vec3::new(0.0, 0.0, 1.0), Vec3::ZERO, Vec3::Y, 90.0, w, h).unwrap();
    let film = render_albedo(&scene, &cam, &BakedAlbedo, None);
    let mut worst = 0f32;
    for y in 0..h {
        for x in 0..w {
            let expect = img.texel(x, y).truncate();
            worst = worst.max((film.get(x, y) - expect).abs().max_element());
        }
    }
    assert!(worst < 1e-4, "worst texel error {worst}");
}

#[test]
fn white_furnace() {
    // Albedo-1 Lambertian sphere on an albedo-1 floor under a constant sky of 1: every pixel
    // converges to 1 (interreflections included), and Russian roulette must not bias it.
    let mut tris = sphere(Vec3::new(0.0, 1.0, 0.0), 1.0, 48, 24, 0);
    let mut floor = quad(0.0, 10.0, 0);
    for t in &mut floor {
        for p in &mut t.p {
            *p = Vec3::new(p.x, 0.0, -p.y);
        }
        t.n = [Vec3::Y; 3];
    }
    tris.extend(floor);
    let scene = Scene::new(Model {
        triangles: tris,
        materials: vec![white()],
        ..Model::default()
    });
    let cam = close_camera(48, 48);
    assert_eq!(
        coverage(&scene, &cam),
        1.0,
        "every pixel sees the sphere or the floor"
    );
    let settings = RenderSettings {
        spp: 32,
        max_depth: 200,
        seed: 3,
        rr_depth: 2,
        ..RenderSettings::default()
    };
    let lights = Lights {
        sky: Sky::Constant(Vec3::ONE),
        sun: None,
    };
    let film = render(&scene, &cam, &lights, &BakedAlbedo, &settings, None);
    let n = film.pixels.len() as f64;
    let mean: f64 = film.pixels.iter().map(|p| p.x as f64).sum::<f64>() / n;
    assert!((mean - 1.0).abs() < 0.01, "furnace mean {mean}");
    assert_eq!(film.non_finite_samples, 0);

    // A lone convex sphere: one bounce escapes, so each sample is exactly the albedo.
    let scene = Scene::new(Model {
        triangles: sphere(Vec3::ZERO, 1.0, 32, 16, 0),
        materials: vec![white()],
        ..Model::default()
    });
    let cam = Camera::framed(&scene.bounds, 0.0, 0.0, 40.0, 24, 24).unwrap();
    assert!(coverage(&scene, &cam) > 0.15);
    let film = render(&scene, &cam, &lights, &BakedAlbedo, &settings, None);
    let mean: f64 = film.pixels.iter().map(|p| p.y as f64).sum::<f64>() / film.pixels.len() as f64;
    assert!((mean - 1.0).abs() < 0.005, "sphere furnace mean {mean}");

    // Rough white metal: single-scattering GGX may lose energy but never create it.
    let scene = Scene::new(Model {
        triangles: sphere(Vec3::ZERO, 1.0, 32, 16, 0),
        materials: vec![Material {
            metallic: 1.0,
            roughness: 0.5,
            ..white()
        }],
        ..Model::default()
    });
    let film = render(&scene, &cam, &lights, &BakedAlbedo, &settings, None);
    let mean: f64 = film.pixels.iter().map(|p| p.y as f64).sum::<f64>() / film.pixels.len() as f64;
    assert!(mean < 1.01 && mean > 0.85, "GGX furnace mean {mean}");
}

fn textured_scene() -> Scene {
    let img = Arc::new(test_texture(16, 16));
    let mut tris = sphere(Vec3::new(0.0, 1.0, 0.0), 1.0, 24, 12, 1);
    for t in &mut tris {
        t.uv[0] = t.p.map(|p| Vec2::new(p.x * 0.5 + 0.5, p.y * 0.5));
    }
    let mut floor = quad(0.0, 10.0, 0);
    for t in &mut floor {
        for p in &mut t.p {
            *p = Vec3::new(p.x, 0.0, -p.y);
        }
        t.n = [Vec3::Y; 3];
    }
    tris.extend(floor);
    Scene::new(Model {
        triangles: tris,
        materials: vec![
            Material {
                base_colour: Vec4::ONE,
                base_colour_texture: Some(TextureRef::new(0, 0)),
                ..Material::default()
            },
            Material {
                base_colour: Vec4::new(0.9, 0.7, 0.5, 1.0),
                metallic: 0.3,
                roughness: 0.4,
                ..Material::default()
            },
        ],
        textures: vec![Texture::new(img)],
        warnings: vec![],
    })
}

#[test]
fn deterministic_across_thread_counts() {
    let scene = textured_scene();
    let cam = close_camera(40, 30);
    let lights = Lights {
        sky: Sky::Gradient { scale: 1.0 },
        sun: Some(sdf_view::Sun::from_angles(40.0, 50.0, 3.0)),
    };
    let settings = RenderSettings {
        spp: 4,
        max_depth: 6,
        seed: 11,
        rr_depth: 1,
        ggx: GgxMode::Auto,
        ..RenderSettings::default()
    };
    let run = |threads: usize, seed: u64| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let s = RenderSettings {
            seed,
            ..settings.clone()
        };
        pool.install(|| render(&scene, &cam, &lights, &BakedAlbedo, &s, None))
    };
    let a = run(1, 11);
    let b = run(2, 11);
    let bits = |f: &sdf_view::Film| -> Vec<u32> {
        f.pixels
            .iter()
            .flat_map(|p| p.to_array().map(f32::to_bits))
            .collect()
    };
    assert_eq!(bits(&a), bits(&b), "1 vs 2 threads");
    assert_ne!(
        bits(&a),
        bits(&run(2, 12)),
        "another seed gives another image"
    );
}

/// Black for `x < 0`, white otherwise: an edge no texture lookup blurs.
struct Step;

impl Albedo for Step {
    fn base_colour(&self, _scene: &Scene, si: &SurfaceInteraction) -> Vec3 {
        Vec3::splat(if si.p.x < 0.0 { 0.0 } else { 1.0 })
    }
}

#[test]
fn albedo_aov_averages_the_pixel_footprint() {
    let scene = textured_scene();
    let cam = close_camera(40, 30);
    let run = |threads: usize, spp: u32| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| render_albedo_samples(&scene, &cam, &BakedAlbedo, None, spp, 3))
    };
    let centre = render_albedo(&scene, &cam, &BakedAlbedo, None);
    assert_eq!(
        run(2, 1).pixels,
        centre.pixels,
        "one sample is the pixel centre"
    );
    assert_eq!(run(1, 16).pixels, run(2, 16).pixels, "1 vs 2 threads");

    // A 2×1 image, 90° vertical field of view at distance 1: pixels 2 units wide, the
    // boundary between them half a unit right of the step, so the left pixel is a quarter
    // white, which only footprint averaging sees (its centre is black).
    let quad_scene = Scene::new(Model {
        triangles: quad(0.0, 10.0, 0),
        materials: vec![white()],
        textures: vec![],
        warnings: vec![],
    });
    let shift = -0.5;
    let cam = Camera::look_at(
        Vec3::new(-shift, 0.0, 1.0),
        Vec3::new(-shift, 0.0, 0.0),
        Vec3::Y,
        90.0,
        2,
        1,
    )
    .unwrap();
    let film = render_albedo_samples(&quad_scene, &cam, &Step, None, 256, 1);
    let left = film.get(0, 0).x;
    assert!((left - 0.25).abs() < 0.06, "left pixel {left}");
    assert_eq!(
        render_albedo(&quad_scene, &cam, &Step, None).get(0, 0).x,
        0.0
    );
}

/// Logs every shading point it is asked about, so two runs can be compared ray for ray.
struct Recording {
    colour: Vec3,
    log: Mutex<Vec<(u32, [u32; 3])>>,
}

impl Albedo for Recording {
    fn base_colour(&self, _scene: &Scene, si: &SurfaceInteraction) -> Vec3 {
        self.log
            .lock()
            .unwrap()
            .push((si.triangle, si.bary.map(f32::to_bits)));
        self.colour
    }
}

#[test]
fn sampling_does_not_depend_on_the_base_colour() {
    let scene = textured_scene();
    let cam = close_camera(16, 12);
    assert_eq!(coverage(&scene, &cam), 1.0);
    let lights = Lights::default();
    let settings = RenderSettings {
        spp: 3,
        max_depth: 12,
        seed: 5,
        rr_depth: 1,
        ggx: GgxMode::Always,
        ..RenderSettings::default()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let run = |c: f32| {
        let rec = Recording {
            colour: Vec3::splat(c),
            log: Mutex::new(Vec::new()),
        };
        pool.install(|| render(&scene, &cam, &lights, &rec, &settings, None));
        rec.log.into_inner().unwrap()
    };
    let dark = run(0.1);
    let bright = run(0.9);
    assert!(dark.len() > 16 * 12 * 3, "{}", dark.len());
    assert_eq!(dark, bright, "same rays whatever the albedo");
}

/// A normal map tilts the shading normal in the tangent frame (glTF: +X along the tangent,
/// +Y along `w·(n × t)`, `scale` on x and y), and seen from behind the tilt turns with the
/// side, as the geometry would.
#[test]
fn normal_maps_tilt_the_shading_normal_in_the_tangent_frame() {
    let tilt = Vec3::new(0.3, -0.2, 1.0).normalize();
    let texel = (tilt * 0.5 + Vec3::splat(0.5)) * 255.0;
    let data = [texel.x, texel.y, texel.z].map(|c| c.round() as u8);
    let image = Image::from_rgba8(1, 1, &[data[0], data[1], data[2], 255], ColourSpace::Linear);
    let mut tris = quad(0.0, 1.0, 0);
    for t in &mut tris {
        // Tangent +X; w = −1: the bitangent is −(Z × X) = −Y.
        t.t = [Vec4::new(1.0, 0.0, 0.0, -1.0); 3];
    }
    let model = Model {
        triangles: tris,
        materials: vec![Material {
            normal_texture: Some(TextureRef::new(0, 2)),
            normal_scale: 2.0,
            ..Material::default()
        }],
        textures: vec![Texture::new(Arc::new(image))],
        warnings: vec![],
    };
    let scene = Scene::new(model);
    let decoded = Vec3::from_array(data.map(|c| c as f32 / 255.0)) * 2.0 - Vec3::ONE;
    let expected = Vec3::new(2.0 * decoded.x, -2.0 * decoded.y, decoded.z).normalize();
    for (from, side) in [(Vec3::Z, 1.0), (-Vec3::Z, -1.0)] {
        // Off the quad's diagonal: a ray through the shared edge from behind meets a
        // negative-zero barycentric on both triangles, which obvhs's test counts as a miss.
        let ray = sdf_view::Ray::new(from + Vec3::new(0.3, -0.1, 0.0), -from);
        let hit = scene
            .intersect(&ray)
            .unwrap_or_else(|| panic!("the quad is hit from {from}"));
        let si = scene.interaction(&ray, &hit);
        assert_eq!(si.side, side);
        let n = BakedAlbedo.shade(&scene, &si).n;
        assert!(
            (n - side * expected).length() < 1e-5,
            "{n} against {}",
            side * expected
        );
    }
}

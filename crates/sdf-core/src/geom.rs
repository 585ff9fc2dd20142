//! Small geometric helpers shared by 2D textures and surfaces: the `Position` trait and smoothstep.

use glam::{Vec2, Vec3};
use std::ops::{Add, Mul, Sub};

/// A point or vector in the space a texture lives in: the plane (`Vec2`) or a surface in 3D (`Vec3`).
///
/// Every formula of the field (segment distance, windows, R-equivalence) is written once against
/// this trait, so flat textures and surface textures share one implementation.
pub trait Position:
    Copy
    + Send
    + Sync
    + std::fmt::Debug
    + PartialEq
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<f32, Output = Self>
    + 'static
{
    /// The zero vector.
    const ZERO: Self;
    /// Number of coordinates (2 or 3).
    const DIM: usize;
    /// Coordinate `k < DIM`.
    fn coord(self, k: usize) -> f32;
    /// Dot product.
    fn dot(self, other: Self) -> f32;
    /// Squared length.
    #[inline]
    fn length_squared(self) -> f32 {
        self.dot(self)
    }
    /// Length.
    #[inline]
    fn length(self) -> f32 {
        self.length_squared().sqrt()
    }
    /// Whether every coordinate is finite.
    fn is_finite(self) -> bool;
}

impl Position for Vec2 {
    const ZERO: Self = Vec2::ZERO;
    const DIM: usize = 2;
    #[inline(always)]
    fn coord(self, k: usize) -> f32 {
        self[k]
    }
    #[inline]
    fn dot(self, other: Self) -> f32 {
        Vec2::dot(self, other)
    }
    fn is_finite(self) -> bool {
        Vec2::is_finite(self)
    }
}

impl Position for Vec3 {
    const ZERO: Self = Vec3::ZERO;
    const DIM: usize = 3;
    #[inline(always)]
    fn coord(self, k: usize) -> f32 {
        self[k]
    }
    #[inline]
    fn dot(self, other: Self) -> f32 {
        Vec3::dot(self, other)
    }
    fn is_finite(self) -> bool {
        Vec3::is_finite(self)
    }
}

/// Perlin's quintic smoothstep `6x⁵ − 15x⁴ + 10x³`, clamped to `[0, 1]` (thesis eq. 4.6).
///
/// C2: its first and second derivatives vanish at both ends, which is what keeps blends and
/// windows built from it smooth.
///
/// ```
/// use sdf_core::smoothstep;
/// assert_eq!(smoothstep(-1.0), 0.0);
/// assert_eq!(smoothstep(0.5), 0.5);
/// assert_eq!(smoothstep(2.0), 1.0);
/// ```
#[inline]
pub fn smoothstep(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (x * (x * 6.0 - 15.0) + 10.0)
}

/// Centroid and bounding-sphere radius of a triangle: a cheap conservative bound for
/// "could anything within distance R of a point reach this face".
#[inline]
pub fn triangle_bound<P: Position>(a: P, b: P, c: P) -> (P, f32) {
    let centroid = (a + b + c) * (1.0 / 3.0);
    let r2 = (a - centroid)
        .length_squared()
        .max((b - centroid).length_squared())
        .max((c - centroid).length_squared());
    (centroid, r2.sqrt())
}

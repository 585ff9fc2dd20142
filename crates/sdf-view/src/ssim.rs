//! The standard SSIM of Wang, Bovik, Sheikh and Simoncelli, "Image Quality Assessment: From
//! Error Visibility to Structural Similarity" (IEEE TIP 2004), as their reference
//! `ssim_index.m` computes it: local means, variances and covariance under an 11×11 Gaussian
//! window (σ = 1.5, normalised), `K1 = 0.01`, `K2 = 0.03`, dynamic range `L = 1`, the map over
//! the windows that fit inside the image ("valid"), then its mean. No downsampling.
//!
//! It runs on one channel; [`crate::compare`] passes luma `Y' = 0.299 R' + 0.587 G' + 0.114 B'`
//! of display values (Rec. 601 weights, as MATLAB's `rgb2gray` that the reference used).

/// Window side in pixels.
pub const WINDOW: usize = 11;
/// Standard deviation of the Gaussian window, pixels.
pub const SIGMA: f64 = 1.5;
/// Luminance-term stabiliser, `C1 = (K1 L)²`.
pub const K1: f64 = 0.01;
/// Contrast/structure-term stabiliser, `C2 = (K2 L)²`.
pub const K2: f64 = 0.03;

/// Rec. 601 luma of a display RGB value.
#[inline]
pub fn luma(rgb: [f32; 3]) -> f64 {
    0.299 * rgb[0] as f64 + 0.587 * rgb[1] as f64 + 0.114 * rgb[2] as f64
}

/// The normalised 1-D Gaussian; the 2-D window is its outer product (also normalised).
fn kernel() -> [f64; WINDOW] {
    let r = (WINDOW / 2) as f64;
    let mut w = [0.0; WINDOW];
    for (i, v) in w.iter_mut().enumerate() {
        let d = i as f64 - r;
        *v = (-d * d / (2.0 * SIGMA * SIGMA)).exp();
    }
    let sum: f64 = w.iter().sum();
    w.map(|v| v / sum)
}

/// `image` (row-major, `width` wide) filtered by the window, over the positions where the
/// window fits: `(width − 10) × (height − 10)` values.
fn filter_valid(image: &[f64], width: usize, height: usize, k: &[f64; WINDOW]) -> Vec<f64> {
    let (ow, oh) = (width + 1 - WINDOW, height + 1 - WINDOW);
    let mut rows = vec![0.0; ow * height];
    for y in 0..height {
        let line = &image[y * width..(y + 1) * width];
        for x in 0..ow {
            rows[y * ow + x] = line[x..x + WINDOW].iter().zip(k).map(|(a, b)| a * b).sum();
        }
    }
    let mut out = vec![0.0; ow * oh];
    for y in 0..oh {
        for x in 0..ow {
            out[y * ow + x] = (0..WINDOW).map(|i| rows[(y + i) * ow + x] * k[i]).sum();
        }
    }
    out
}

/// Mean SSIM of two single-channel images of `width × height` values (nominally in `[0, 1]`),
/// or `None` when a side is shorter than the window.
pub fn mean_ssim(a: &[f64], b: &[f64], width: usize, height: usize) -> Option<f64> {
    assert_eq!(a.len(), width * height);
    assert_eq!(b.len(), width * height);
    if width < WINDOW || height < WINDOW {
        return None;
    }
    let k = kernel();
    let product =
        |f: fn(f64, f64) -> f64| -> Vec<f64> { a.iter().zip(b).map(|(&x, &y)| f(x, y)).collect() };
    let mu_a = filter_valid(a, width, height, &k);
    let mu_b = filter_valid(b, width, height, &k);
    let aa = filter_valid(&product(|x, _| x * x), width, height, &k);
    let bb = filter_valid(&product(|_, y| y * y), width, height, &k);
    let ab = filter_valid(&product(|x, y| x * y), width, height, &k);
    let (c1, c2) = (K1 * K1, K2 * K2);
    let mut sum = 0.0;
    for i in 0..mu_a.len() {
        let (ma, mb) = (mu_a[i], mu_b[i]);
        let var_a = aa[i] - ma * ma;
        let var_b = bb[i] - mb * mb;
        let cov = ab[i] - ma * mb;
        sum += ((2.0 * ma * mb + c1) * (2.0 * cov + c2))
            / ((ma * ma + mb * mb + c1) * (var_a + var_b + c2));
    }
    Some(sum / mu_a.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (s >> 11) as f64 / (1u64 << 53) as f64
            })
            .collect()
    }

    #[test]
    fn window_is_the_normalised_gaussian() {
        let k = kernel();
        assert!((k.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        // Symmetric, peak in the middle, ratio of neighbours exp(-1/(2σ²)).
        assert_eq!(k[0], k[10]);
        assert!((k[6] / k[5] - (-1.0 / (2.0 * SIGMA * SIGMA)).exp()).abs() < 1e-15);
    }

    #[test]
    fn identical_images_score_exactly_one() {
        let a = noise(40 * 30, 1);
        assert_eq!(mean_ssim(&a, &a, 40, 30), Some(1.0));
    }

    #[test]
    fn flat_images_score_the_luminance_term() {
        // No variance anywhere: SSIM = (2 p q + C1) / (p² + q² + C1) (the C2 terms cancel).
        let (p, q) = (0.25, 0.75);
        let s = mean_ssim(&vec![p; 20 * 20], &vec![q; 20 * 20], 20, 20).unwrap();
        let c1 = K1 * K1;
        let expect = (2.0 * p * q + c1) / (p * p + q * q + c1);
        assert!((s - expect).abs() < 1e-9, "{s} vs {expect}");
    }

    #[test]
    fn structure_against_a_flat_image() {
        // Against a flat image of the same local means the luminance term is 1 and the
        // covariance 0: each window scores C2 / (σ² + C2). A ±d checkerboard has the same
        // σ² = d² − (mean offset)² in every window; with d = 0.1 around 0.5 the score is
        // far below 1 and the exact value follows from the window's weights.
        let (w, h, d) = (16, 16, 0.1);
        let a: Vec<f64> = (0..w * h)
            .map(|i| {
                if (i % w + i / w) % 2 == 0 {
                    0.5 + d
                } else {
                    0.5 - d
                }
            })
            .collect();
        let k = kernel();
        // Weight of the "+d" squares in a window whose corner is a "+d" square.
        let even: f64 = (0..WINDOW)
            .flat_map(|i| (0..WINDOW).map(move |j| (i, j)))
            .filter(|(i, j)| (i + j) % 2 == 0)
            .map(|(i, j)| k[i] * k[j])
            .sum();
        let offset = d * (2.0 * even - 1.0);
        let var = d * d - offset * offset;
        let (c1, c2) = (K1 * K1, K2 * K2);
        let flat = vec![0.5; w * h];
        let s = mean_ssim(&a, &flat, w, h).unwrap();
        // Local means are 0.5 ± offset, the flat image's 0.5.
        let m = 0.5 + offset;
        let lum_even = (2.0 * m * 0.5 + c1) / (m * m + 0.25 + c1);
        let m = 0.5 - offset;
        let lum_odd = (2.0 * m * 0.5 + c1) / (m * m + 0.25 + c1);
        let expect = (lum_even + lum_odd) / 2.0 * c2 / (var + c2);
        // (6 × 6 windows: 18 of each parity.)
        assert!((s - expect).abs() < 1e-9, "{s} vs {expect}");
        assert!(s < 0.2);
    }

    #[test]
    fn symmetric_and_falls_with_noise() {
        let (w, h) = (32, 32);
        let a = noise(w * h, 2);
        let n = noise(w * h, 3);
        let mix =
            |t: f64| -> Vec<f64> { a.iter().zip(&n).map(|(x, y)| x + t * (y - 0.5)).collect() };
        let s1 = mean_ssim(&a, &mix(0.05), w, h).unwrap();
        let s2 = mean_ssim(&a, &mix(0.2), w, h).unwrap();
        assert_eq!(s1, mean_ssim(&mix(0.05), &a, w, h).unwrap());
        assert!(1.0 > s1 && s1 > s2 && s2 > 0.0, "{s1} {s2}");
        assert_eq!(mean_ssim(&a[..10 * 10], &a[..10 * 10], 10, 10), None);
    }
}

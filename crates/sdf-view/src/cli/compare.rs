//! `sdf-view compare`: the metrics of [`sdf_view::compare`] on stdout, an optional difference
//! image, and a failure below `--min-psnr` / `--min-ssim`.

use anyhow::{Result, bail};

use sdf_io::OutputSet;
use sdf_view::compare;

use super::args::CompareArgs;

/// `sdf-view compare`.
pub fn run(args: CompareArgs) -> Result<()> {
    if args.diff_max.is_some_and(|v| v.is_nan() || v <= 0.0) {
        bail!("--diff-max must be > 0");
    }
    // The difference image is written as PNG, so the name must say so.
    if let Some(out) = &args.diff
        && !out
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("png"))
    {
        bail!("--diff {}: the file name must end in .png", out.display());
    }
    let a = compare::load_display(&args.a)?;
    let b = compare::load_display(&args.b)?;
    let m = compare::compare(&a, &b)?;
    // Written with `write!`, not `println!`: a closed pipe (`| head`) is not worth a panic.
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    let ssim = if m.ssim.is_nan() {
        format!("n/a (under {0}×{0} pixels)", sdf_view::SSIM_WINDOW)
    } else {
        format!("{:.5}", m.ssim)
    };
    if !args.json {
        let _ = writeln!(
            stdout,
            "PSNR {:.3} dB\nSSIM {ssim}\nMAE  {:.6}\nmax  {:.6}",
            m.psnr, m.mae, m.max_abs
        );
    }
    let mut diff_scale = None;
    if let Some(out) = &args.diff {
        let (img, scale) = compare::diff_image(&a, &b, args.diff_max)?;
        let mut set = OutputSet::new("sdf-view");
        set.write(out, |w| img.write_to(w, image::ImageFormat::Png))?;
        set.commit()?;
        diff_scale = Some(scale);
        if !args.json {
            let _ = writeln!(
                stdout,
                "diff {} (viridis, yellow = {:.4})",
                out.display(),
                scale
            );
        }
    }
    let psnr_ok = args
        .min_psnr
        .is_none_or(|min| !m.psnr.is_nan() && m.psnr >= min);
    let ssim_ok = args
        .min_ssim
        .is_none_or(|min| !m.ssim.is_nan() && m.ssim >= min);
    if args.json {
        // Non-finite numbers (identical images' PSNR, an undefined SSIM) become null.
        let report = serde_json::json!({
            "a": args.a,
            "b": args.b,
            "psnr": m.psnr,
            "ssim": m.ssim,
            "mae": m.mae,
            "max": m.max_abs,
            "diff": args.diff,
            "diff_max": diff_scale,
            "min_psnr": args.min_psnr,
            "min_ssim": args.min_ssim,
            "pass": psnr_ok && ssim_ok,
        });
        let _ = writeln!(stdout, "{report}");
    }
    drop(stdout);
    if let (false, Some(min)) = (psnr_ok, args.min_psnr) {
        bail!("PSNR {:.3} dB is below --min-psnr {min}", m.psnr);
    }
    if let (false, Some(min)) = (ssim_ok, args.min_ssim) {
        bail!("SSIM {ssim} is below --min-ssim {min}");
    }
    Ok(())
}

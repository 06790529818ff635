//! Export of the fused surface as a PLY point cloud coloured by the estimation variance 1/W,
//! to reproduce the paper's figure 2 (noisy surfaces converge more slowly).

use crate::volume::TsdfVolume;
use std::io::Write;

/// A point of the fused surface: the zero crossing between two N6-adjacent observed voxels in
/// the truncation band, linearly interpolated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// World position, m.
    pub position: [f64; 3],
    /// Estimation variance 1/W, interpolated like the position, m².
    pub variance: f64,
    /// Surface-noise estimate τ̂, interpolated, m.
    pub tau: f64,
}

/// Every zero crossing of the map (see [`SurfacePoint`]). Free-space voxels (|μ̂| ≥ 0.98 of the
/// truncation) do not count, so rounding at +truncation cannot create crossings.
pub fn surface_points(volume: &TsdfVolume) -> Vec<SurfacePoint> {
    let g = volume.geometry();
    let n = g.side as usize;
    let band = 0.98 * g.truncation as f32;
    let mut out = Vec::new();
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let a = volume.voxel(x, y, z);
                if !a.is_observed() || a.mu.abs() >= band {
                    continue;
                }
                for (nx, ny, nz) in [(x + 1, y, z), (x, y + 1, z), (x, y, z + 1)] {
                    if nx >= n || ny >= n || nz >= n {
                        continue;
                    }
                    let b = volume.voxel(nx, ny, nz);
                    if !b.is_observed() || b.mu.abs() >= band || a.mu * b.mu >= 0.0 {
                        continue;
                    }
                    let f = a.mu as f64 / (a.mu as f64 - b.mu as f64);
                    let (pa, pb) = (g.voxel_centre(x, y, z), g.voxel_centre(nx, ny, nz));
                    let lerp = |p: f64, q: f64| p + (q - p) * f;
                    out.push(SurfacePoint {
                        position: core::array::from_fn(|i| lerp(pa[i], pb[i])),
                        variance: lerp(1.0 / a.weight as f64, 1.0 / b.weight as f64),
                        tau: lerp((a.tau2 as f64).sqrt(), (b.tau2 as f64).sqrt()),
                    });
                }
            }
        }
    }
    out
}

/// A blue → red colour map over [lo, hi] on a logarithmic scale.
fn colour(value: f64, lo: f64, hi: f64) -> [u8; 3] {
    let t = if hi > lo && value > 0.0 {
        ((value.ln() - lo.ln()) / (hi.ln() - lo.ln())).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [
        (255.0 * t) as u8,
        (255.0 * (1.0 - (2.0 * t - 1.0).abs())) as u8,
        (255.0 * (1.0 - t)) as u8,
    ]
}

/// Writes `points` as an ASCII PLY with colour from 1/W (blue = certain, red = uncertain, log
/// scale between the 2nd and 98th percentile) and the raw `variance` and `tau` as properties.
pub fn write_ply(points: &[SurfacePoint], out: &mut dyn Write) -> std::io::Result<()> {
    let mut v: Vec<f64> = points.iter().map(|p| p.variance).collect();
    v.sort_by(f64::total_cmp);
    let pick = |q: f64| {
        v.get(((v.len() as f64 - 1.0) * q) as usize)
            .copied()
            .unwrap_or(0.0)
    };
    let (lo, hi) = (pick(0.02), pick(0.98));
    writeln!(out, "ply\nformat ascii 1.0\ncomment pcag fused surface; colour = estimation variance 1/W (log, blue low, red high)")?;
    writeln!(out, "element vertex {}", points.len())?;
    writeln!(out, "property float x\nproperty float y\nproperty float z")?;
    writeln!(
        out,
        "property uchar red\nproperty uchar green\nproperty uchar blue"
    )?;
    writeln!(
        out,
        "property float variance\nproperty float tau\nend_header"
    )?;
    for p in points {
        let [r, g, b] = colour(p.variance, lo, hi);
        writeln!(
            out,
            "{:.5} {:.5} {:.5} {r} {g} {b} {:.6e} {:.6e}",
            p.position[0], p.position[1], p.position[2], p.variance, p.tau
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ply_header_counts_the_points_and_colours_span_the_range() {
        let points: Vec<SurfacePoint> = (1..=50)
            .map(|i| SurfacePoint {
                position: [i as f64, 0.0, 0.0],
                variance: i as f64 * 1e-7,
                tau: 0.001,
            })
            .collect();
        let mut buf = Vec::new();
        write_ply(&points, &mut buf).unwrap();
        let text = String::from_utf8(buf).unwrap();
        assert!(text.contains("element vertex 50\n"));
        let body: Vec<&str> = text.split("end_header\n").nth(1).unwrap().lines().collect();
        assert_eq!(body.len(), 50);
        assert!(
            body[0].contains(" 0 0 255 "),
            "lowest variance is blue: {}",
            body[0]
        );
        assert!(
            body[49].contains(" 255 0 0 "),
            "highest variance is red: {}",
            body[49]
        );
    }
}

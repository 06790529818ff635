//! `pcag map export`: fuse frames of a simulated scene from its start view and write the
//! fused surface as a PLY point cloud coloured by the estimation variance 1/W (figure 2).

use config::Config;
use integrator::export::{surface_points, write_ply};
use integrator::{FrameView, TsdfVolume};
use pcag_core::sensor::Nguyen;
use std::path::Path;
use wire::Setup;

/// What the export wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportSummary {
    /// Points written.
    pub points: usize,
    /// Mean 1/W and τ̂ of the points on the target box, m² and m.
    pub target: (f64, f64),
    /// Mean 1/W and τ̂ of the other points.
    pub others: (f64, f64),
}

/// Fuses `frames` frames of `setup`/`seed` with the target's extra surface noise set to
/// `target_noise_m`, and writes the PLY to `out`.
pub fn export(
    config: &Config,
    setup: Setup,
    seed: u64,
    frames: u32,
    target_noise_m: f64,
    out: &Path,
) -> Result<ExportSummary, String> {
    let mut world = sim::world::World::new(config, setup, seed, 1).map_err(|e| e.0)?;
    let target = world.scene.target;
    world.scene.objects[target].surface_noise = target_noise_m;
    let (tmin, tmax) = world.scene.target_box();
    let mut volume = TsdfVolume::new(&config.integrator, tmin, tmax);
    let cam = world.camera;
    let mut depth = vec![0.0f32; cam.width * cam.height];
    let sigma = integrator::SigmaTable::for_sensor(&Nguyen);
    for _ in 0..frames {
        world.render_depth(&mut depth);
        let view = FrameView {
            width: cam.width,
            height: cam.height,
            intrinsics: cam.intrinsics,
            camera_to_world: world.arm.camera_pose,
            depth: &depth,
        };
        volume.integrate(&view, &sigma);
    }
    let points = surface_points(&volume);
    let file = std::fs::File::create(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut writer = std::io::BufWriter::new(file);
    write_ply(&points, &mut writer).map_err(|e| format!("{}: {e}", out.display()))?;
    let on_target =
        |p: &[f64; 3]| (0..3).all(|i| p[i] >= tmin[i] - 0.005 && p[i] <= tmax[i] + 0.005);
    let mean = |pred: &dyn Fn(&[f64; 3]) -> bool| {
        let sel: Vec<_> = points.iter().filter(|p| pred(&p.position)).collect();
        let n = sel.len().max(1) as f64;
        (
            sel.iter().map(|p| p.variance).sum::<f64>() / n,
            sel.iter().map(|p| p.tau).sum::<f64>() / n,
        )
    };
    Ok(ExportSummary {
        points: points.len(),
        target: mean(&on_target),
        others: mean(&|p| !on_target(p)),
    })
}

//! Where the integrator places an episode's map: a function of `[integrator]` and the target
//! box alone, so that a consumer can know a map's geometry before the first map arrives.

use crate::IntegratorConfig;
use wire::MapGeometry;

impl IntegratorConfig {
    /// The geometry of an episode's map around the target box `[target_min, target_max]`: the
    /// cube of `volume_side_m` centred on the box in x and y and starting `below_base_m` below
    /// its base, `resolution` voxels a side, with the truncation of `truncation_voxels` voxels
    /// (rounded to `f32`, as the fusion keeps it).
    pub fn map_geometry(&self, target_min: [f64; 3], target_max: [f64; 3]) -> MapGeometry {
        let side = self.volume_side_m;
        let voxel_size = side / self.resolution as f64;
        let cx = 0.5 * (target_min[0] + target_max[0]);
        let cy = 0.5 * (target_min[1] + target_max[1]);
        MapGeometry {
            origin: [
                cx - 0.5 * side,
                cy - 0.5 * side,
                target_min[2] - self.below_base_m,
            ],
            voxel_size,
            truncation: (self.truncation_voxels * voxel_size) as f32 as f64,
            side: self.resolution,
            reserved: 0,
            target_min,
            target_max,
        }
    }
}

//! Surface crossings of the TSDF: a surface point lies between N6-adjacent voxels that are both
//! observed and whose distance estimates have opposite signs (μ̂₁·μ̂₂ < 0).

use shm_types::grid::Voxel;
use shm_types::map_view::{MapView, VoxelRange};
use shm_types::MapGeometry;

/// Counts the crossings along +x, +y and +z whose first voxel's centre lies inside the target
/// box. `voxels` is the map's flat block-ordered voxel slice.
pub fn count_surface_crossings(geometry: &MapGeometry, voxels: &[Voxel]) -> u32 {
    let Some(map) = MapView::new(geometry, voxels) else {
        return 0;
    };
    let n = map.side();
    let VoxelRange { lo, hi } = map.target_range();
    let mut count = 0;
    for z in lo[2]..hi[2] {
        for y in lo[1]..hi[1] {
            for x in lo[0]..hi[0] {
                let a = map.voxel(x, y, z);
                if !a.is_observed() {
                    continue;
                }
                for (dx, dy, dz) in [(1, 0, 0), (0, 1, 0), (0, 0, 1)] {
                    let (nx, ny, nz) = (x + dx, y + dy, z + dz);
                    if nx >= n || ny >= n || nz >= n {
                        continue;
                    }
                    let b = map.voxel(nx, ny, nz);
                    if b.is_observed() && a.mu * b.mu < 0.0 {
                        count += 1;
                    }
                }
            }
        }
    }
    count
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::grid::GridLayout;

    #[test]
    fn a_plane_crossing_the_box_gives_one_crossing_per_column() {
        let layout = GridLayout::new(16).unwrap();
        let geometry = MapGeometry {
            origin: [0.0; 3],
            voxel_size: 0.01,
            truncation: 0.04,
            side: 16,
            reserved: 0,
            target_min: [0.02, 0.02, 0.0],
            target_max: [0.0599, 0.0599, 0.16],
        };
        let mut voxels = vec![Voxel::default(); layout.voxel_count()];
        for z in 0..16 {
            for y in 0..16 {
                for x in 0..16 {
                    let c = geometry.voxel_centre(x, y, z);
                    voxels[layout.flat_index(x, y, z)] = Voxel {
                        mu: (c[2] - 0.073) as f32,
                        weight: 1.0,
                        tau2: 0.0,
                        v: 0.0,
                    };
                }
            }
        }
        // Voxel centres 0.025..0.055 in x and y: 4 × 4 columns inside the box.
        assert_eq!(count_surface_crossings(&geometry, &voxels), 16);
        // Unobserved voxels never count.
        voxels.iter_mut().for_each(|v| v.weight = 0.0);
        assert_eq!(count_surface_crossings(&geometry, &voxels), 0);
    }
}

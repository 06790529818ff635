//! The grasp step is the same, bit for bit, whatever the number of threads that score the
//! pairs and check their approaches: on fused clutter maps where several threads share the
//! start points, and where the first passing pairs are not chosen, so that a helper thread
//! checks later pairs' approaches while the step's thread checks others.

use config::{Config, NoiseModel};
use grasper::evaluate::GraspEvaluator;
use pcag_core::map_view::MapView;
use wire::Setup;

#[test]
fn the_grasp_step_does_not_depend_on_the_number_of_threads() {
    let mut config = Config::default();
    config.camera.noise = NoiseModel::Nguyen;
    for (seed, views) in [(3, 12), (4, 12)] {
        let (volume, camera) =
            pcag_tests::fixtures::fused_map_and_camera(&config, Setup::Clutter, seed, views);
        let hand = pcag_core::hand::hand_of_camera(&camera);
        let map = MapView::new(volume.geometry(), volume.voxels()).expect("valid map");
        let step_with = |threads: u32| {
            let mut grasper = config.grasper.clone();
            grasper.threads = threads;
            GraspEvaluator::new(&grasper).evaluate_from(&map, Some(&hand), None)
        };
        let one = step_with(1);
        // Enough start points for several runs of 32, at least four pairs open to eq. 20, and
        // none chosen before the fourth, so that the helper takes part.
        assert!(one.surface_points >= 96, "seed {seed}: {one:?}");
        assert!(one.passing >= 4, "seed {seed}: {one:?}");
        assert!(one.pairs_checked >= 4, "seed {seed}: {one:?}");
        assert_eq!(step_with(2), one, "seed {seed}, 2 threads");
    }
}

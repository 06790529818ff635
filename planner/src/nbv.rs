//! The planner's policies: one plan per map.
//!
//! - Gain policies (average entropy, summed entropy, rear side) score the view candidates by
//!   raycasting the map ([`crate::gain`]), weigh gain against the motion cost (eq. 8) and choose
//!   the argmax (eq. 10), afresh at every policy update.
//! - Baselines need no gain: the initial view (the camera pose of the episode's first map), the
//!   top view (straight above the box centre), and a circular trajectory round one ring.

use crate::candidates::ViewSphere;
use crate::circular::Circular;
use crate::gain::{GainKind, GainParams, ViewGain};
use crate::raycasts::Raycasts;
use crate::utility::{argmax, argmax_where, utilities};
use config::{Config, IntegratorConfig, PlannerConfig, PlannerPolicy};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use pcag_core::arm::reach::ArmReach;
use pcag_core::arm::Joints;
use pcag_core::map_view::MapView;

/// One scored candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoredView {
    /// Camera pose of the candidate.
    pub pose: Isometry3<f64>,
    /// Information gain (0 for the baselines).
    pub gain: f64,
    /// Central angle from the camera, rad (eq. 9).
    pub cost: f64,
    /// Utility (eq. 8; 0 for the baselines).
    pub utility: f64,
    /// The arm can take the camera there from where it is (always true without an arm).
    pub reachable: bool,
}

/// A plan: the scored candidates and the chosen one.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan<'a> {
    /// The view sphere.
    pub sphere: ViewSphere,
    /// Candidates with their scores.
    pub views: &'a [ScoredView],
    /// Index of the next-best view in `views`.
    pub chosen: usize,
    /// Rays cast, voxels counted and voxel steps, summed over the candidates.
    pub totals: ViewGain,
    /// Mean entropy of the target box's non-free voxels: how uncertain the box still is.
    pub box_entropy: f64,
    /// Candidates the arm cannot reach from its configuration at the map's newest frame.
    pub unreachable: usize,
}

/// Which views a policy works with in one episode.
#[derive(Debug, Clone)]
struct EpisodeViews {
    sphere: ViewSphere,
    poses: Vec<Isometry3<f64>>,
}

/// The planner's state: configuration, scratch, and the episode's views.
#[derive(Debug)]
pub struct NextBestView {
    config: PlannerConfig,
    /// Where the integrator places an episode's map.
    integrator: IntegratorConfig,
    params: GainParams,
    raycasts: Raycasts,
    circular: Circular,
    episode: Option<EpisodeViews>,
    scored: Vec<ScoredView>,
    gains: Vec<f64>,
    costs: Vec<f64>,
    utilities: Vec<f64>,
    reach: Option<ArmReach>,
    reachable: Vec<bool>,
    poses: Vec<Isometry3<f64>>,
}

impl NextBestView {
    /// A planner with the run's configuration (planner section and camera field of view).
    pub fn new(config: &Config) -> Self {
        let p = &config.planner;
        Self {
            params: GainParams {
                ray_width: p.ray_width as usize,
                ray_height: p.ray_height as usize,
                vertical_fov_rad: config.camera.vertical_fov_deg.to_radians(),
                entropy_unit_m: p.entropy_unit_m,
                unobserved_std_m: p.unobserved_std_m,
                free_space_margin: p.free_space_margin,
            },
            config: p.clone(),
            integrator: config.integrator.clone(),
            raycasts: Raycasts::new(p.threads as usize),
            circular: Circular::default(),
            episode: None,
            scored: Vec::new(),
            gains: Vec::new(),
            costs: Vec::new(),
            utilities: Vec::new(),
            reach: config.robot.reach(),
            reachable: Vec::new(),
            poses: Vec::new(),
        }
    }

    /// The gain parameters in use.
    pub fn params(&self) -> &GainParams {
        &self.params
    }

    /// Starts an episode with its target box; the first map then fixes the initial view. The
    /// gain policies learn their candidates' rays on the map the integrator will place around
    /// the box ([`IntegratorConfig::map_geometry`]), before the first map comes.
    pub fn start_episode(&mut self, target_min: [f64; 3], target_max: [f64; 3]) {
        self.circular.reset();
        let sphere = ViewSphere::around_box(target_min, target_max, self.config.radius_margin_m);
        let poses = match self.config.policy {
            PlannerPolicy::AverageEntropy
            | PlannerPolicy::SummedEntropy
            | PlannerPolicy::RearSide => {
                let poses = sphere.candidates(&self.config);
                let geometry = self.integrator.map_geometry(target_min, target_max);
                self.raycasts.learn(&geometry, &poses, &self.params);
                poses
            }
            PlannerPolicy::TopView => vec![sphere.pose_at(0.0, 0.0)],
            PlannerPolicy::Circular => {
                sphere.ring(self.config.circular_polar_deg, self.config.azimuth_count)
            }
            PlannerPolicy::InitialView => Vec::new(),
        };
        self.episode = Some(EpisodeViews { sphere, poses });
    }

    /// The plan for a map seen from `camera`, with the arm (if there is one) at `joints`. The
    /// gain policies choose among the candidates the arm can reach. An episode that was not
    /// started takes its target box from the map.
    pub fn plan(
        &mut self,
        map: &MapView,
        camera: &Isometry3<f64>,
        joints: Option<&Joints>,
    ) -> Plan<'_> {
        let g = map.geometry();
        if self.episode.is_none() {
            self.start_episode(g.target_min, g.target_max);
        }
        let Some(episode) = self.episode.as_mut() else {
            unreachable!("started above")
        };
        if episode.poses.is_empty() {
            // Initial view: the pose of the first map, kept for the episode.
            episode.poses.push(*camera);
        }
        let sphere = episode.sphere;
        let position = camera.translation.vector;
        let kind = match self.config.policy {
            PlannerPolicy::AverageEntropy => Some(GainKind::AverageEntropy),
            PlannerPolicy::SummedEntropy => Some(GainKind::SummedEntropy),
            PlannerPolicy::RearSide => Some(GainKind::RearSide),
            _ => None,
        };
        // With an arm, each candidate as the arm can take it: as planned, or turned about its
        // optical axis (the roll changes little of what the view sees, much of the wrist).
        self.reachable.clear();
        self.poses.clear();
        for pose in &episode.poses {
            let reached = match (&self.reach, joints) {
                (Some(reach), Some(q)) => reachable_roll(reach, q, pose),
                _ => Some(*pose),
            };
            self.reachable.push(reached.is_some());
            self.poses.push(reached.unwrap_or(*pose));
        }
        let view_gains = match kind {
            Some(kind) => self.raycasts.cast(map, &self.poses, &self.params, kind),
            None => &[],
        };
        let mut totals = ViewGain::default();
        self.gains.clear();
        self.costs.clear();
        for (i, pose) in self.poses.iter().enumerate() {
            let gain = match kind {
                Some(_) => {
                    let g = &view_gains[i];
                    totals.rays += g.rays;
                    totals.voxels += g.voxels;
                    totals.steps += g.steps;
                    g.gain
                }
                None => 0.0,
            };
            self.gains.push(gain);
            self.costs
                .push(sphere.central_angle(&position, &pose.translation.vector));
        }
        let unreachable = self.reachable.iter().filter(|r| !**r).count();
        let chosen = match self.config.policy {
            PlannerPolicy::Circular => self.circular.choose(
                &sphere,
                &episode.poses,
                &position,
                self.config.reached_tolerance_m,
            ),
            _ if kind.is_some() => {
                utilities(
                    &self.gains,
                    &self.costs,
                    self.config.gamma,
                    &mut self.utilities,
                );
                argmax_where(&self.utilities, |i| self.reachable[i])
                    .or_else(|| argmax(&self.utilities))
                    .unwrap_or(0)
            }
            _ => 0,
        };
        if kind.is_none() {
            self.utilities.clear();
            self.utilities.resize(episode.poses.len(), 0.0);
        }
        self.scored.clear();
        for (i, pose) in self.poses.iter().enumerate() {
            self.scored.push(ScoredView {
                pose: *pose,
                gain: self.gains[i],
                cost: self.costs[i],
                utility: self.utilities[i],
                reachable: self.reachable[i],
            });
        }
        Plan {
            sphere,
            views: &self.scored,
            chosen,
            totals,
            box_entropy: box_entropy(map, &self.params),
            unreachable,
        }
    }
}

/// The candidate `pose` as the arm can take it from `q`: as it is, or turned about its optical
/// axis by π, π/2 or −π/2 (in that order); `None` when no turn is reachable.
fn reachable_roll(reach: &ArmReach, q: &Joints, pose: &Isometry3<f64>) -> Option<Isometry3<f64>> {
    use std::f64::consts::{FRAC_PI_2, PI};
    [0.0, PI, FRAC_PI_2, -FRAC_PI_2]
        .into_iter()
        .find_map(|roll| {
            let turned = pose * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll);
            reach.camera_at(q, &turned).map(|_| turned)
        })
}

/// Mean entropy over the target box's voxels that are not free space (the visible-set rule of
/// [`crate::gain`] applied to the whole box, without occlusion).
pub fn box_entropy(map: &MapView, params: &GainParams) -> f64 {
    let range = map.target_range();
    let rule = crate::gain::VoxelEntropy::new(params, map.geometry().truncation);
    let (mut sum, mut count) = (0.0, 0u32);
    for z in range.lo[2]..range.hi[2] {
        for y in range.lo[1]..range.hi[1] {
            for x in range.lo[0]..range.hi[0] {
                if let Some(h) = rule.of(map.voxel(x, y, z)) {
                    sum += h;
                    count += 1;
                }
            }
        }
    }
    if count == 0 {
        0.0
    } else {
        sum / count as f64
    }
}

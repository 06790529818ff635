//! The rapier3d world of one grasp: the table, the scene's objects as dynamic bodies, and the
//! hand (a kinematic palm and two fingers on prismatic joints).
//!
//! The palm follows the pose it is given at every step. The fingers are kinematic while open and
//! while closing, each moving inward at the closing speed until it touches something; once both
//! touch (or reach the end of their travel) they become dynamic and are pressed inward with an
//! explicit force. This is the "velocity closing, then explicit force" scheme of
//! `../shared/sim-notes.md`: rapier's force-limited motors deliver a fraction of their limit.

use super::face_support::support_pyramids;
use crate::scene::{Scene, SceneObject, Shape, TABLE_HALF_SIDE};
use ::nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use config::{FrictionCombine, PhysicsConfig};
use pcag_core::hand::{self, HandBox, MAX_OPENING};
use rapier3d::parry::shape::ConvexPolyhedron;
use rapier3d::prelude::*;
use wire::HandPart;

/// Thickness of the table slab under z = 0, m.
const TABLE_THICKNESS: f32 = 0.05;
/// Collision group of the hand's colliders (they never collide with each other).
const HAND_GROUP: Group = Group::GROUP_1;
/// Collision group of everything else.
const WORLD_GROUP: Group = Group::GROUP_2;

/// What a collider belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Body {
    /// The table.
    Table,
    /// Scene object `i`.
    Object(usize),
    /// The palm or a finger.
    Hand,
}

/// What the gripper is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Gripper {
    /// Held open at this opening, m.
    Open(f64),
    /// Closing; each finger stops where it touches.
    Closing,
    /// Both fingers stopped; squeezing with this force per finger, N.
    Squeezing(f64),
}

struct Finger {
    body: RigidBodyHandle,
    collider: ColliderHandle,
    /// +1 for the finger on the grasp frame's +y, −1 on −y.
    side: f64,
    /// Distance of its pad from the grasp frame's centre plane, m.
    travel: f64,
    /// It touched something while closing.
    stopped: bool,
}

/// One grasp's physics.
pub struct GraspWorld {
    world: PhysicsWorld,
    cfg: PhysicsConfig,
    dt: f64,
    owners: Vec<(ColliderHandle, Body)>,
    objects: Vec<RigidBodyHandle>,
    start_heights: Vec<f64>,
    palm: RigidBodyHandle,
    palm_collider: ColliderHandle,
    fingers: [Finger; 2],
    gripper: Gripper,
    squeeze_force: f64,
    closing_contacts: Vec<Body>,
    palm_pose: Isometry3<f64>,
    time: f64,
}

fn to_vec(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

fn to_pose(p: &Isometry3<f64>) -> Pose {
    let q = p.rotation.quaternion();
    Pose::from_parts(
        to_vec(&p.translation.vector),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

fn combine_rule(c: FrictionCombine) -> CoefficientCombineRule {
    match c {
        FrictionCombine::Multiply => CoefficientCombineRule::Multiply,
        FrictionCombine::Average => CoefficientCombineRule::Average,
        FrictionCombine::Min => CoefficientCombineRule::Min,
        FrictionCombine::Max => CoefficientCombineRule::Max,
    }
}

fn box_local(b: &HandBox) -> Isometry3<f64> {
    Isometry3::translation(b.centre[0], b.centre[1], b.centre[2])
}

impl GraspWorld {
    /// Builds the world with the hand at `palm_pose` (grasp frame in the world), open at
    /// `opening`.
    pub fn new(
        scene: &Scene,
        cfg: &PhysicsConfig,
        palm_pose: Isometry3<f64>,
        opening: f64,
    ) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        let p = &mut world.integration_parameters;
        p.dt = (1.0 / cfg.step_rate_hz) as f32;
        p.num_solver_iterations = cfg.substeps as usize;
        p.num_internal_pgs_iterations = cfg.inner_iterations as usize;
        p.length_unit = cfg.length_unit_m as f32;
        p.contact_softness.natural_frequency = cfg.contact_frequency_hz as f32;
        p.static_contact_softness.natural_frequency = cfg.contact_frequency_hz as f32;
        p.contact_recycling = cfg.contact_recycling;
        let rule = combine_rule(cfg.friction_combine);
        let world_groups =
            InteractionGroups::new(WORLD_GROUP, Group::ALL, InteractionTestMode::And);
        let hand_groups = InteractionGroups::new(HAND_GROUP, WORLD_GROUP, InteractionTestMode::And);
        let mut owners = Vec::new();

        let table_friction = if cfg.override_object_friction {
            cfg.object_friction
        } else {
            0.5
        };
        let (_, table) = world.insert(
            RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.5 * TABLE_THICKNESS)),
            ColliderBuilder::cuboid(
                TABLE_HALF_SIDE as f32,
                TABLE_HALF_SIDE as f32,
                0.5 * TABLE_THICKNESS,
            )
            .friction(table_friction as f32)
            .friction_combine_rule(rule)
            .collision_groups(world_groups),
        );
        owners.push((table, Body::Table));

        let mut objects = Vec::new();
        for (i, o) in scene.objects.iter().enumerate() {
            let body = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(to_pose(&o.pose))
                    .can_sleep(false),
            );
            let friction = if cfg.override_object_friction {
                cfg.object_friction
            } else {
                o.friction
            };
            for c in object_colliders(o, cfg.mass_scale) {
                let h = world.insert_collider(
                    c.friction(friction as f32)
                        .friction_combine_rule(rule)
                        .collision_groups(world_groups),
                    Some(body),
                );
                owners.push((h, Body::Object(i)));
            }
            objects.push(body);
        }
        let start_heights = scene
            .objects
            .iter()
            .map(|o| o.pose.translation.vector.z)
            .collect();

        let palm = world
            .insert_body(RigidBodyBuilder::kinematic_position_based().pose(to_pose(&palm_pose)));
        let palm_collider = world.insert_collider(
            hand_collider(&hand::PALM, cfg, rule, hand_groups).mass(0.7),
            Some(palm),
        );
        owners.push((palm_collider, Body::Hand));
        let opening = opening.clamp(0.0, MAX_OPENING);
        let fingers = [1.0, -1.0].map(|side| {
            let b = hand::finger(opening, side);
            let body = world.insert_body(
                RigidBodyBuilder::kinematic_position_based()
                    .pose(to_pose(&(palm_pose * box_local(&b))))
                    .can_sleep(false),
            );
            let shape = hand::HandBox {
                centre: [0.0; 3],
                ..b
            };
            let collider = world.insert_collider(
                hand_collider(&shape, cfg, rule, hand_groups).mass(cfg.finger_mass_kg as f32),
                Some(body),
            );
            // Free along the closing axis (pad travel 0…max/2), locked otherwise.
            let anchor = Vector::new(0.0, (side * b.half[1]) as f32, b.centre[2] as f32);
            let limits = if side > 0.0 {
                [0.0, (0.5 * MAX_OPENING) as f32]
            } else {
                [-(0.5 * MAX_OPENING) as f32, 0.0]
            };
            let joint = PrismaticJointBuilder::new(Vector::Y)
                .local_anchor1(anchor)
                .local_anchor2(Vector::ZERO)
                .limits(limits)
                .contacts_enabled(false);
            world.insert_impulse_joint(palm, body, joint);
            Finger {
                body,
                collider,
                side,
                travel: 0.5 * opening,
                stopped: false,
            }
        });
        for f in &fingers {
            owners.push((f.collider, Body::Hand));
        }
        let mut out = Self {
            world,
            cfg: cfg.clone(),
            dt: 1.0 / cfg.step_rate_hz,
            owners,
            objects,
            start_heights,
            palm,
            palm_collider,
            fingers,
            gripper: Gripper::Open(opening),
            squeeze_force: 0.0,
            closing_contacts: Vec::new(),
            palm_pose,
            time: 0.0,
        };
        // One step finds the contacts of the first pose (and registers the bodies with rapier's
        // islands: `detect_collisions` alone would consume the insertions without doing so).
        // The hand stays where it is; it is not counted in `time`.
        out.world.step();
        out
    }

    /// Seconds per step.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The gripper's state.
    pub fn gripper(&self) -> Gripper {
        self.gripper
    }

    /// The current opening between the pads, m.
    pub fn opening(&self) -> f64 {
        self.fingers.iter().map(|f| self.pad_offset(f)).sum()
    }

    fn pad_offset(&self, f: &Finger) -> f64 {
        let body = &self.world.bodies[f.body];
        let local = self
            .palm_pose
            .inverse_transform_point(&Point3::from(vec3(body.translation())));
        f.side * local.y - hand::FINGER_SIZE[1] * 0.5
    }

    /// Opens the fingers to `opening` (they move there at once; only while not squeezing
    /// something, a real gripper would too).
    pub fn open(&mut self, opening: f64) {
        let opening = opening.clamp(0.0, MAX_OPENING);
        for f in &mut self.fingers {
            f.travel = 0.5 * opening;
            f.stopped = false;
            let body = &mut self.world.bodies[f.body];
            body.set_body_type(RigidBodyType::KinematicPositionBased, true);
            body.reset_forces(true);
        }
        self.gripper = Gripper::Open(opening);
    }

    /// Starts closing; once both fingers stop, each squeezes with `force` newtons.
    pub fn close(&mut self, force: f64) {
        if matches!(self.gripper, Gripper::Open(_)) {
            self.squeeze_force = force;
            self.closing_contacts.clear();
            self.gripper = Gripper::Closing;
        }
    }

    /// Advances one step with the palm at `palm_pose`.
    pub fn step(&mut self, palm_pose: Isometry3<f64>) {
        self.palm_pose = palm_pose;
        self.world.bodies[self.palm].set_next_kinematic_position(to_pose(&palm_pose));
        let closing = self.gripper == Gripper::Closing;
        let step = self.cfg.closing_speed_m_s * self.dt;
        if closing {
            for f in self.fingers.iter_mut().filter(|f| !f.stopped) {
                f.travel = (f.travel - step).max(0.0);
            }
        }
        match self.gripper {
            Gripper::Squeezing(force) => {
                let inward_y = palm_pose.rotation * Vector3::y();
                for f in &self.fingers {
                    let body = &mut self.world.bodies[f.body];
                    body.reset_forces(true);
                    body.add_force(to_vec(&(inward_y * (-f.side * force))), true);
                }
            }
            _ => {
                for f in &self.fingers {
                    let b = hand::finger(2.0 * f.travel, f.side);
                    self.world.bodies[f.body]
                        .set_next_kinematic_position(to_pose(&(palm_pose * box_local(&b))));
                }
            }
        }
        self.world.step();
        self.time += self.dt;
        if closing {
            for i in 0..2 {
                let touched = self.touching(self.fingers[i].collider);
                let touching = !touched.is_empty();
                for b in touched {
                    if !self.closing_contacts.contains(&b) {
                        self.closing_contacts.push(b);
                    }
                }
                let f = &mut self.fingers[i];
                if touching || f.travel <= 0.0 {
                    f.stopped = true;
                }
            }
            if self.fingers.iter().all(|f| f.stopped) {
                for f in &self.fingers {
                    let body = &mut self.world.bodies[f.body];
                    body.set_body_type(RigidBodyType::Dynamic, true);
                    body.set_linvel(Vector::ZERO, true);
                    body.set_angvel(Vector::ZERO, true);
                }
                self.gripper = Gripper::Squeezing(self.squeeze_force);
            }
        }
    }

    /// What the collider paired with `collider` in `pair` belongs to.
    fn partner(&self, pair: &ContactPair, collider: ColliderHandle) -> Option<Body> {
        let other = if pair.collider1 == collider {
            pair.collider2
        } else {
            pair.collider1
        };
        self.owners
            .iter()
            .find(|(h, _)| *h == other)
            .map(|&(_, b)| b)
    }

    /// The contact distance below which the hand touches `b`, m. Objects rest about 0.4 mm
    /// off what they lean on, so touching them needs a tolerance; the fixed table is only
    /// touched where the hand overlaps it.
    fn touch_tolerance(&self, b: Body) -> f32 {
        if b == Body::Table {
            0.0
        } else {
            self.cfg.contact_tolerance_m as f32
        }
    }

    /// Bodies (other than the hand) that `collider` touches (see [`Self::touch_tolerance`]).
    fn touching(&self, collider: ColliderHandle) -> Vec<Body> {
        let mut out = Vec::new();
        for pair in self.world.narrow_phase.contact_pairs_with(collider) {
            let Some(b) = self.partner(pair, collider) else {
                continue;
            };
            let tol = self.touch_tolerance(b);
            let close = pair
                .manifolds()
                .iter()
                .any(|m| m.points.iter().any(|p| p.dist < tol));
            if close && b != Body::Hand && !out.contains(&b) {
                out.push(b);
            }
        }
        out
    }

    /// The first contact of the hand (palm, then the +y finger, then the −y finger) with
    /// anything it touches (an object within about 0.4 mm, the table where the hand overlaps
    /// it): which part, what it touches, the deepest contact point on the hand (world) and how
    /// deep it overlaps (m).
    pub fn first_hand_contact(&self) -> Option<(HandPart, Body, Point3<f64>, f64)> {
        let parts = [
            (HandPart::Palm, self.palm_collider),
            (HandPart::FingerPlusY, self.fingers[0].collider),
            (HandPart::FingerMinusY, self.fingers[1].collider),
        ];
        for (part, collider) in parts {
            for pair in self.world.narrow_phase.contact_pairs_with(collider) {
                let Some(b) = self.partner(pair, collider).filter(|b| *b != Body::Hand) else {
                    continue;
                };
                let tol = self.touch_tolerance(b);
                let hand_first = pair.collider1 == collider;
                let pose = self.world.colliders[collider].position();
                let deepest = pair
                    .manifolds()
                    .iter()
                    .flat_map(|m| m.points.iter())
                    .filter(|c| c.dist < tol)
                    .min_by(|a, b| a.dist.total_cmp(&b.dist));
                if let Some(c) = deepest {
                    let local = if hand_first { c.local_p1 } else { c.local_p2 };
                    let world = Point3::from(vec3(pose.transform_point(local)));
                    return Some((part, b, world, -(c.dist as f64)));
                }
            }
        }
        None
    }

    /// Everything a finger touched while closing (an object squeezed out still counts).
    pub fn closing_contacts(&self) -> &[Body] {
        &self.closing_contacts
    }

    /// What each finger touches (+y finger first).
    pub fn finger_contacts(&self) -> [Vec<Body>; 2] {
        [
            self.touching(self.fingers[0].collider),
            self.touching(self.fingers[1].collider),
        ]
    }

    /// Where each finger (+y first) touches objects now: contact points on the finger and
    /// the contact normals pointing from the object into the finger, both in the grasp frame
    /// (for diagnosing grasps).
    pub fn finger_contact_geometry(&self) -> [Vec<(Point3<f64>, Vector3<f64>)>; 2] {
        let tol = self.cfg.contact_tolerance_m as f32;
        let frame = self.palm_pose.inverse();
        let mut out = [Vec::new(), Vec::new()];
        for (i, f) in self.fingers.iter().enumerate() {
            for pair in self.world.narrow_phase.contact_pairs_with(f.collider) {
                if !matches!(self.partner(pair, f.collider), Some(Body::Object(_))) {
                    continue;
                }
                let finger_first = pair.collider1 == f.collider;
                let pose = self.world.colliders[f.collider].position();
                for m in pair.manifolds() {
                    // The manifold normal points from collider 1 into collider 2.
                    let to_object = if finger_first {
                        vec3(m.data.normal)
                    } else {
                        -vec3(m.data.normal)
                    };
                    for c in m.points.iter().filter(|c| c.dist < tol) {
                        let local = if finger_first { c.local_p1 } else { c.local_p2 };
                        let world = vec3(pose.transform_point(local));
                        out[i].push((frame * Point3::from(world), frame.rotation * -to_object));
                    }
                }
            }
        }
        out
    }

    /// Object `i`'s linear (m/s) and angular (rad/s) velocity now, world frame.
    pub fn object_velocity(&self, i: usize) -> (Vector3<f64>, Vector3<f64>) {
        let b = &self.world.bodies[self.objects[i]];
        (vec3(b.linvel()), vec3(b.angvel()))
    }

    /// The grasp frame (palm pose) of the last step, world.
    pub fn palm_pose(&self) -> Isometry3<f64> {
        self.palm_pose
    }

    /// Number of scene objects.
    pub fn object_count(&self) -> usize {
        self.objects.len()
    }

    /// How far object `i` has risen since the start, m.
    pub fn rise(&self, i: usize) -> f64 {
        self.world.bodies[self.objects[i]].translation().z as f64 - self.start_heights[i]
    }

    /// Object `i`'s pose now.
    pub fn object_pose(&self, i: usize) -> Isometry3<f64> {
        let p = self.world.bodies[self.objects[i]].position();
        let q = p.rotation;
        Isometry3::from_parts(
            Translation3::from(vec3(p.translation)),
            UnitQuaternion::from_quaternion(Quaternion::new(
                q.w as f64, q.x as f64, q.y as f64, q.z as f64,
            )),
        )
    }
}

fn vec3(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

fn hand_collider(
    b: &HandBox,
    cfg: &PhysicsConfig,
    rule: CoefficientCombineRule,
    groups: InteractionGroups,
) -> ColliderBuilder {
    ColliderBuilder::cuboid(b.half[0] as f32, b.half[1] as f32, b.half[2] as f32)
        .translation(Vector::new(
            b.centre[0] as f32,
            b.centre[1] as f32,
            b.centre[2] as f32,
        ))
        .friction(cfg.finger_friction as f32)
        .friction_combine_rule(rule)
        .collision_groups(groups)
        // The kinematic hand must report contacts with the fixed table too.
        .active_collision_types(ActiveCollisionTypes::all())
}

/// The colliders of one object, in its body frame, with its mass shared by volume.
fn object_colliders(o: &SceneObject, mass_scale: f64) -> Vec<ColliderBuilder> {
    let mass = o.mass * mass_scale;
    match &o.shape {
        Shape::Box { half } => {
            vec![
                ColliderBuilder::cuboid(half.x as f32, half.y as f32, half.z as f32)
                    .mass(mass as f32),
            ]
        }
        Shape::Cylinder {
            radius,
            half_height,
        } => {
            // rapier's cylinders stand along y; ours along z.
            vec![
                ColliderBuilder::cylinder(*half_height as f32, *radius as f32)
                    .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0))
                    .mass(mass as f32),
            ]
        }
        Shape::Parts(parts) => {
            let total: f64 = parts.parts.iter().map(|p| p.volume).sum();
            let mut colliders = Vec::new();
            for p in &parts.parts {
                let pts: Vec<Vector> = p.vertices.iter().map(|v| to_vec(&v.coords)).collect();
                let Some(hull) = ConvexPolyhedron::from_convex_hull(&pts) else {
                    continue;
                };
                // parry uses four vertices of a face: massless support for the wider ones.
                for pyramid in support_pyramids(&hull) {
                    if let Some(c) = ColliderBuilder::convex_hull(&pyramid) {
                        colliders.push(c.density(0.0));
                    }
                }
                let share = mass * p.volume / total.max(1e-12);
                colliders.push(ColliderBuilder::new(SharedShape::new(hull)).mass(share as f32));
            }
            colliders
        }
    }
}

//! `[physics]`: the grasp physics of the simulator (rapier3d).
//!
//! The defaults (preset `"pcag"`) let a typical household object be held at all: rubber-like
//! finger pads (friction 1.0) squeezing with 20 N under the multiply rule hold 2 kg of an object
//! with friction 0.5. Preset `"paper"` takes the paper's PyBullet values (object 0.2 × finger
//! 0.5 multiplied, 10 N per finger), under which nothing over 0.2 kg can be held. Keys given
//! explicitly override the preset's values. The solver values are those measured in
//! `../shared/sim-notes.md` to agree with PyBullet.

use serde::{Deserialize, Serialize};

/// A named set of physics values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PhysicsPreset {
    /// Ours: objects keep their own friction, finger pads 1.0, 20 N.
    Pcag,
    /// The paper's PyBullet values: every object 0.2, fingers 0.5, multiplied, 10 N.
    Paper,
}

/// How two friction coefficients combine into the coefficient of a contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrictionCombine {
    /// The product (PyBullet).
    Multiply,
    /// The mean (rapier's default).
    Average,
    /// The smaller.
    Min,
    /// The larger.
    Max,
}

/// `[physics]`: grasp physics settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// The preset the other keys start from.
    pub preset: PhysicsPreset,
    /// How the object's and the finger's friction combine.
    pub friction_combine: FrictionCombine,
    /// Friction coefficient of the finger pads.
    pub finger_friction: f64,
    /// When true, every object gets `object_friction` instead of its own.
    pub override_object_friction: bool,
    /// Object friction used when `override_object_friction` is set.
    pub object_friction: f64,
    /// Squeezing force per finger, N.
    pub finger_force_n: f64,
    /// Factor on every object's mass (from its density or its URDF).
    pub mass_scale: f64,
    /// Mass of one finger, kg.
    pub finger_mass_kg: f64,
    /// Physics steps per second, Hz.
    pub step_rate_hz: f64,
    /// Solver substeps per step (rapier's `num_solver_iterations`).
    pub substeps: u32,
    /// Inner solver iterations per substep (rapier's `num_internal_pgs_iterations`).
    pub inner_iterations: u32,
    /// rapier's `length_unit`, m (sets the allowed penetration and prediction distance).
    pub length_unit_m: f64,
    /// Natural frequency of contact softness, Hz (rapier's default 30 lets fingers sink 7 mm).
    pub contact_frequency_hz: f64,
    /// rapier's contact recycling (on, it froze finger–cylinder contacts).
    pub contact_recycling: bool,
    /// Closing speed of each finger, m/s.
    pub closing_speed_m_s: f64,
    /// A contact closer than this counts as touching, m (resting contacts report ≈ 0.4 mm).
    pub contact_tolerance_m: f64,
    /// The target must have risen at least this much, still held by both fingers, for success, m.
    pub success_rise_m: f64,
}

impl PhysicsConfig {
    /// The values of a preset.
    pub fn preset(preset: PhysicsPreset) -> Self {
        let ours = Self {
            preset,
            friction_combine: FrictionCombine::Multiply,
            finger_friction: 1.0,
            override_object_friction: false,
            object_friction: 0.5,
            finger_force_n: 20.0,
            mass_scale: 1.0,
            finger_mass_kg: 0.05,
            step_rate_hz: 240.0,
            substeps: 4,
            inner_iterations: 4,
            length_unit_m: 0.1,
            contact_frequency_hz: 300.0,
            contact_recycling: false,
            closing_speed_m_s: 0.1,
            contact_tolerance_m: 0.001,
            success_rise_m: 0.08,
        };
        match preset {
            PhysicsPreset::Pcag => ours,
            PhysicsPreset::Paper => Self {
                finger_friction: 0.5,
                override_object_friction: true,
                object_friction: 0.2,
                finger_force_n: 10.0,
                ..ours
            },
        }
    }

    /// The most mass one grasp can hold against gravity with friction μ: 2·μ·F/g, kg.
    pub fn liftable_mass_kg(&self, effective_friction: f64) -> f64 {
        2.0 * effective_friction * self.finger_force_n / 9.81
    }

    /// The effective friction of a contact between an object of friction `object` and a finger.
    pub fn effective_friction(&self, object: f64) -> f64 {
        let object = if self.override_object_friction {
            self.object_friction
        } else {
            object
        };
        let finger = self.finger_friction;
        match self.friction_combine {
            FrictionCombine::Multiply => object * finger,
            FrictionCombine::Average => 0.5 * (object + finger),
            FrictionCombine::Min => object.min(finger),
            FrictionCombine::Max => object.max(finger),
        }
    }

    /// One line naming every setting, printed with each result.
    pub fn summary(&self) -> String {
        format!(
            "physics preset {:?}: friction {:?} (fingers {}, objects {}), {} N per finger, \
             mass ×{}, {} Hz × {} substeps × {} iterations, length unit {} m, contacts {} Hz, \
             recycling {}",
            self.preset,
            self.friction_combine,
            self.finger_friction,
            if self.override_object_friction {
                format!("{} for all", self.object_friction)
            } else {
                "their own".to_string()
            },
            self.finger_force_n,
            self.mass_scale,
            self.step_rate_hz,
            self.substeps,
            self.inner_iterations,
            self.length_unit_m,
            self.contact_frequency_hz,
            if self.contact_recycling { "on" } else { "off" },
        )
    }
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self::preset(PhysicsPreset::Pcag)
    }
}

/// Fills the keys of `[physics]` that `table` leaves out from the preset it names, so that
/// explicit keys override the preset. Returns an error text for an unknown preset.
pub fn apply_preset(table: &mut toml::Table) -> Result<(), String> {
    let Some(physics) = table.get_mut("physics").and_then(|v| v.as_table_mut()) else {
        return Ok(());
    };
    let Some(name) = physics.get("preset") else {
        return Ok(());
    };
    let preset: PhysicsPreset = name
        .clone()
        .try_into()
        .map_err(|_| format!("unknown preset {name}; expected \"pcag\" or \"paper\""))?;
    let base = toml::Table::try_from(PhysicsConfig::preset(preset)).expect("serialises");
    for (key, value) in base {
        physics.entry(key).or_insert(value);
    }
    Ok(())
}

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

config_section! {
    /// `[physics]`: grasp physics settings.
    PhysicsConfig "physics" (p) {
        /// "pcag" (objects' own friction, pads 1.0, 20 N) or "paper" (objects 0.2, fingers 0.5, 10
        /// N); keys given explicitly override it
        preset: PhysicsPreset = PhysicsPreset::Pcag;
        /// how object and finger friction combine: "multiply" (PyBullet), "average" (rapier's
        /// default), "min", "max"
        friction_combine: FrictionCombine = FrictionCombine::Multiply;
        /// friction coefficient of the finger pads (paper: 0.5)
        finger_friction: f64 = 1.0, [0.0, 10.0];
        /// give every object `object_friction` instead of its own (paper: true)
        override_object_friction: bool = false;
        /// object friction when overridden (paper: 0.2)
        object_friction: f64 = 0.5, [0.0, 10.0];
        /// squeezing force per finger [N] (paper: 10)
        finger_force_n: f64 = 20.0, [0.1, 1000.0];
        /// factor on every object's mass (from its density or URDF)
        mass_scale: f64 = 1.0, [0.001, 1000.0];
        /// mass of one finger [kg]
        finger_mass_kg: f64 = 0.05, [0.001, 10.0];
        /// physics steps per second [Hz] (PyBullet: 240)
        step_rate_hz: f64 = 240.0, [60.0, 10_000.0];
        /// solver substeps per step, 1..=16
        substeps: u32 = 4, [1.0, 16.0];
        /// solver iterations per substep, 1..=16 (1 lets cylinders squeeze out)
        inner_iterations: u32 = 4, [1.0, 16.0];
        /// rapier's length unit [m]: scales allowed penetration and prediction distance
        length_unit_m: f64 = 0.1, [0.001, 10.0];
        /// natural frequency of contact softness [Hz] (rapier's 30 lets fingers sink 7 mm)
        contact_frequency_hz: f64 = 300.0, [1.0, 10_000.0];
        /// rapier's contact recycling (froze finger–cylinder contacts: off)
        contact_recycling: bool = false;
        /// closing speed of each finger [m/s]
        closing_speed_m_s: f64 = 0.1, [0.001, 1.0];
        /// a contact closer than this counts as touching [m]
        contact_tolerance_m: f64 = 0.001, [0.0, 0.01];
        /// success: the target rose at least this much and both fingers still hold it [m]
        success_rise_m: f64 = 0.08, [0.001, pcag_core::hand::LIFT_M];
    }
}

impl PhysicsConfig {
    /// The values of a preset.
    pub fn preset(preset: PhysicsPreset) -> Self {
        // The declared defaults are preset "pcag"'s values.
        let ours = Self {
            preset,
            ..Self::default()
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

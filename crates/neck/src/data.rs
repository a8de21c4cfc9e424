//! The neck model's figures as the project keeps them: `data/neck_model.json`, converted once from
//! the OpenSim model `Mortensen2014_rigidTorso.osim` by [`crate::osim::convert`] (the command is in
//! the crate's docs and in `examples/convert_osim.rs`). SI units throughout (m, kg, kg m^2, N, rad,
//! N m/rad, N m s/rad); coordinates as in OpenSim: x anterior, y superior, z to the right.

use serde::{Deserialize, Serialize};

use crate::NeckError;

/// The fixed base: T1 and the torso (the osim's spine, ribcage, scapulae and clavicles, all
/// welded together). Muscle points on it are given in the spine frame.
pub const BASE: &str = "torso";

/// The whole model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NeckData {
    /// Where the figures come from.
    pub source: String,
    /// Gravity in the torso frame, m/s^2.
    pub gravity: [f64; 3],
    /// The moving bodies from C7 up to the skull, in chain order.
    pub bodies: Vec<BodyData>,
    /// The eight joints T1-C7 .. C1-skull, in chain order (joint `i` moves body `i`).
    pub joints: Vec<JointData>,
    /// The 72 muscle-tendon units.
    pub muscles: Vec<MuscleData>,
}

/// A rigid body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodyData {
    /// OpenSim name (`cerv7` .. `cerv1`, `skull`).
    pub name: String,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the body frame, m.
    pub mass_center: [f64; 3],
    /// Inertia about the centre of mass, `[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]`, kg m^2.
    pub inertia: [f64; 6],
}

/// A three-degree-of-freedom rotational joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointData {
    /// OpenSim name (`auxt1jnt`, `aux7jnt` .. `aux1jnt`).
    pub name: String,
    /// Parent body ([`BASE`] for the first joint).
    pub parent: String,
    /// Child body.
    pub child: String,
    /// The joint centre in the parent frame, m.
    pub location_in_parent: [f64; 3],
    /// The joint centre in the child frame, m.
    pub location_in_child: [f64; 3],
    /// Lower limits of the rotation about x (lateral bending), y (axial rotation) and z
    /// (flexion +, extension -), rad.
    pub range_min: [f64; 3],
    /// Upper limits, rad.
    pub range_max: [f64; 3],
    /// Passive rotational stiffness about x, y, z (the osim's bushing), N m/rad.
    pub stiffness: [f64; 3],
    /// Passive rotational damping about x, y, z (the osim's bushing), N m s/rad.
    pub damping: [f64; 3],
}

/// A Hill-type muscle-tendon unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MuscleData {
    /// OpenSim name; left and right are `_L` / `_R` (or `_l` / `_r`) where the osim says so.
    pub name: String,
    /// Maximum isometric force, N.
    pub max_isometric_force: f64,
    /// Optimal fibre length, m.
    pub optimal_fiber_length: f64,
    /// Tendon slack length, m.
    pub tendon_slack_length: f64,
    /// Pennation angle at optimal fibre length, rad.
    pub pennation_angle: f64,
    /// Origin, via points and insertion.
    pub path: Vec<PathPointData>,
}

/// A point of a muscle path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathPointData {
    /// The body it is fixed to ([`BASE`] or a moving body).
    pub body: String,
    /// Its position in that body's frame, m.
    pub location: [f64; 3],
}

/// The model shipped with the crate.
pub const DEFAULT_JSON: &str = include_str!("../data/neck_model.json");

impl NeckData {
    /// The model shipped with the crate (`data/neck_model.json`).
    pub fn default_model() -> Self {
        Self::from_json(DEFAULT_JSON).expect("the shipped neck model is valid")
    }

    /// Reads and checks a model from JSON.
    pub fn from_json(text: &str) -> Result<Self, NeckError> {
        let data: NeckData =
            serde_json::from_str(text).map_err(|e| NeckError::Model(format!("JSON: {e}")))?;
        data.validate()?;
        Ok(data)
    }

    /// The model as pretty JSON (what the conversion writes).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("plain data serialises")
    }

    /// Checks the chain, the bodies that points refer to and that every figure is finite and
    /// physical.
    pub fn validate(&self) -> Result<(), NeckError> {
        let bad = |m: String| Err(NeckError::Model(m));
        if self.joints.len() != self.bodies.len() || self.bodies.is_empty() {
            return bad(format!(
                "{} joints for {} bodies: each body needs the joint that moves it",
                self.joints.len(),
                self.bodies.len()
            ));
        }
        for (i, (j, b)) in self.joints.iter().zip(&self.bodies).enumerate() {
            let parent = if i == 0 {
                BASE
            } else {
                &self.bodies[i - 1].name
            };
            if j.parent != parent || j.child != b.name {
                return bad(format!(
                    "joint {} connects {} to {}, expected {parent} to {}",
                    j.name, j.parent, j.child, b.name
                ));
            }
            let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
            if !(b.mass > 0.0 && finite(&b.mass_center) && finite(&b.inertia)) {
                return bad(format!(
                    "body {}: mass and inertia must be finite, mass > 0",
                    b.name
                ));
            }
            if !(0..3).all(|k| j.range_min[k] <= 0.0 && j.range_max[k] >= 0.0)
                || !finite(&j.stiffness)
                || !finite(&j.damping)
            {
                return bad(format!(
                    "joint {}: ranges must contain 0 and figures be finite",
                    j.name
                ));
            }
        }
        for m in &self.muscles {
            if !(m.max_isometric_force > 0.0
                && m.optimal_fiber_length > 0.0
                && m.tendon_slack_length >= 0.0
                && (0.0..1.5).contains(&m.pennation_angle))
            {
                return bad(format!("muscle {}: parameters out of range", m.name));
            }
            if m.path.len() < 2 {
                return bad(format!("muscle {}: a path needs two points", m.name));
            }
            for p in &m.path {
                if p.body != BASE && !self.bodies.iter().any(|b| b.name == p.body) {
                    return bad(format!("muscle {}: unknown body {}", m.name, p.body));
                }
            }
        }
        Ok(())
    }
}

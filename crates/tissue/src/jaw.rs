//! The jaw: an opening about a hinge axis (the effective centre of the temporomandibular
//! joints' rotation and glide), protrusion and lateral deviation, and which part of the skull
//! surface moves with it.

use glam::{Mat3, Vec3};

/// Jaw pose, each value in [0, 1] as in the activation vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JawPose {
    /// Opening: 0 closed, 1 rotated by [`JawGeometry::max_rotation_deg`].
    pub rotation: f32,
    /// Protrusion: 0.5 neutral, 0 / 1 moved back / forward by [`JawGeometry::max_slide_mm`].
    pub slide: f32,
    /// Lateral deviation: 0.5 neutral, 0 / 1 turned to the subject's right / left by
    /// [`JawGeometry::max_twist_deg`].
    pub twist: f32,
}

impl Default for JawPose {
    fn default() -> Self {
        Self {
            rotation: 0.0,
            slide: 0.5,
            twist: 0.5,
        }
    }
}

/// Where the jaw hinges and how far it moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JawGeometry {
    /// A point on the hinge axis, mm. The axis is the x axis through it. This is the effective
    /// centre of the mandible's opening, which lies below and behind the condyles: as the jaw
    /// opens the condyles also glide forward and down, and a rotation with such a glide is a
    /// rotation about a lower, further-back point. Default `[0, -20, -45]`
    /// ([`JawGeometry::for_canonical`]).
    pub hinge: [f32; 3],
    /// Opening angle at rotation 1, degrees. Default 26.
    pub max_rotation_deg: f32,
    /// Protrusion at slide 0 or 1, mm. Default 6.
    pub max_slide_mm: f32,
    /// Lateral turn at twist 0 or 1, degrees. Default 8.
    pub max_twist_deg: f32,
    /// Height of the inner-lip corners, mm: the mandible starts below it in front and below the
    /// line from it to the hinge further back.
    pub mouth_corner: [f32; 3],
    /// Width of the blend from skull to mandible, centred on the line, mm. Default 6.
    pub blend_mm: f32,
}

/// A rigid motion `p -> rotation * p + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidMotion {
    /// Rotation matrix.
    pub rotation: Mat3,
    /// Translation, mm.
    pub translation: Vec3,
}

impl RigidMotion {
    /// Applies the motion to a point.
    pub fn point(&self, p: Vec3) -> Vec3 {
        self.rotation * p + self.translation
    }
}

impl JawGeometry {
    /// The default jaw of the canonical face. The hinge lies 27 mm below and 21 mm behind the
    /// face's outline at the ears (landmarks 234 and 454, at y 6.7 and z -23.8 mm), 23 mm below
    /// the eye-to-nose-base midline. It was chosen by the face detector's renders
    /// (`tests/render_faces.rs`): with the hinge at `[0, -5, -35]`, about where the condyles
    /// are, MediaPipe read the opened jaw's line and chin up to 11% of the inter-ocular
    /// distance lower than the model's at yaw +30, and its landmarks of the surprise render
    /// (the weights of `data/expressions/surprise.json`) lay 3.04% of the IOD from the model's
    /// there; at `[0, -20, -45]` 2.69%. The lower hinge also moves the line below which the
    /// skull surface follows the mandible ([`JawGeometry::mandible_weight`]) down behind the
    /// mouth: with the old line and the new hinge, 2.91%.
    pub fn for_canonical(mouth_corner: [f32; 3]) -> Self {
        Self {
            hinge: [0.0, -20.0, -45.0],
            max_rotation_deg: 26.0,
            max_slide_mm: 6.0,
            max_twist_deg: 8.0,
            mouth_corner,
            blend_mm: 6.0,
        }
    }

    /// The motion of the mandible for a pose.
    pub fn motion(&self, pose: JawPose) -> RigidMotion {
        let h = Vec3::from(self.hinge);
        let open = Mat3::from_rotation_x(
            pose.rotation.clamp(0.0, 1.0) * self.max_rotation_deg.to_radians(),
        );
        let twist = Mat3::from_rotation_y(
            (pose.twist.clamp(0.0, 1.0) - 0.5) * 2.0 * self.max_twist_deg.to_radians(),
        );
        let slide = Vec3::Z * (pose.slide.clamp(0.0, 1.0) - 0.5) * 2.0 * self.max_slide_mm;
        let rotation = twist * open;
        RigidMotion {
            rotation,
            translation: h - rotation * h + slide,
        }
    }

    /// How much a rest point belongs to the mandible, 0 to 1.
    pub fn mandible_weight(&self, p: [f32; 3]) -> f32 {
        let c = self.mouth_corner;
        let h = self.hinge;
        let line_y = if p[2] >= c[2] {
            c[1]
        } else {
            let t = ((c[2] - p[2]) / (c[2] - h[2])).clamp(0.0, 1.0);
            c[1] + t * (h[1] - c[1])
        };
        // Half-way at the line: the mouth corners move half as far as the mandible.
        let below = (line_y - p[1]) / self.blend_mm + 0.5;
        let t = below.clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    }
}

/// Blends a point between its rest place and the mandible's motion by weight `w`.
pub fn blend(p: Vec3, w: f32, motion: &RigidMotion) -> Vec3 {
    if w <= 0.0 {
        p
    } else {
        p + (motion.point(p) - p) * w
    }
}

/// Blends a unit normal between its rest direction and the mandible's rotation by weight `w`.
pub fn blend_normal(n: Vec3, w: f32, motion: &RigidMotion) -> Vec3 {
    if w <= 0.0 {
        n
    } else {
        (n + (motion.rotation * n - n) * w).normalize_or(n)
    }
}

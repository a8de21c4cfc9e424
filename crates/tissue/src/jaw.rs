//! The jaw: a hinge about the temporomandibular axis with the condyles' glide, protrusion and
//! lateral deviation, and which part of the skull surface moves with it.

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

impl JawPose {
    /// Each value must be in [0, 1], as in the activation vector (NaN is not).
    pub fn validate(&self) -> crate::Result<()> {
        for (name, v) in [
            ("rotation", self.rotation),
            ("slide", self.slide),
            ("twist", self.twist),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(crate::TissueError::InvalidActivations(format!(
                    "jaw {name} {v}: expected 0 to 1, as in the activation vector"
                )));
            }
        }
        Ok(())
    }
}

/// Where the jaw hinges and how far it moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JawGeometry {
    /// A point on the hinge axis (between the condyles), mm. The axis is the x axis through it.
    /// Default `[0, -5, -35]`.
    pub hinge: [f32; 3],
    /// How far the condyles glide per degree of opening, forward and down, mm per degree: as
    /// the jaw opens they slide down the articular eminence's slope. Default `[0.26, 0.17]`: a
    /// slope of 33 degrees, and at full opening (26 degrees) 8.1 mm of glide, 6.8 mm forward
    /// and 4.4 mm down ([`JawGeometry::for_canonical`]).
    pub glide_mm_per_deg: [f32; 2],
    /// Opening angle at rotation 1, degrees. Default 26.
    pub max_rotation_deg: f32,
    /// Protrusion at slide 0 or 1, mm. Default 6.
    pub max_slide_mm: f32,
    /// Lateral turn at twist 0 or 1, degrees. Default 8.
    pub max_twist_deg: f32,
    /// Height of the inner-lip corners, mm: the mandible starts below it in front and below the
    /// line from it to [`JawGeometry::region_back`] further back.
    pub mouth_corner: [f32; 3],
    /// The back end of the line below which the skull surface moves with the mandible, mm
    /// (only its y and z count): over the ramus, below the ear. Default `[0, -20, -45]`.
    pub region_back: [f32; 3],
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
    /// The default jaw of the canonical face. The hinge lies between the condyles, 12 mm below
    /// and 11 mm behind the face's outline at the ears (landmarks 234 and 454, at y 6.7 and z
    /// -23.8 mm). The glide and the region's back end were chosen by the face detector's
    /// renders (`tests/render_faces.rs`). With a pure hinge and the region's line ending at
    /// the hinge, MediaPipe read the opened jaw's line and chin up to 11% of the inter-ocular
    /// distance lower than the model's at yaw +30, and its landmarks of the surprise render
    /// (the weights of `data/expressions/surprise.json`) lay 3.04% of the IOD from the model's
    /// there. A rotation about a point 15 mm lower and 10 mm further back (the same as this
    /// glide, to first order) gave 2.91%, and with the region's line ending at that point too,
    /// 2.69%. This glide and region gave 2.86% (the detector moves by tenths of a percent
    /// for changes of a tenth of a millimetre: the two motions differ by 0.1 mm here), and
    /// 2.76% once the solver's stop also held the nodes' moves.
    pub fn for_canonical(mouth_corner: [f32; 3]) -> Self {
        Self {
            hinge: [0.0, -5.0, -35.0],
            glide_mm_per_deg: [0.26, 0.17],
            max_rotation_deg: 26.0,
            max_slide_mm: 6.0,
            max_twist_deg: 8.0,
            mouth_corner,
            region_back: [0.0, -20.0, -45.0],
            blend_mm: 6.0,
        }
    }

    /// The motion of the mandible for a pose.
    pub fn motion(&self, pose: JawPose) -> RigidMotion {
        let h = Vec3::from(self.hinge);
        let open_deg = pose.rotation.clamp(0.0, 1.0) * self.max_rotation_deg;
        let open = Mat3::from_rotation_x(open_deg.to_radians());
        // The eminence is the skull's: the glide does not turn with the twist.
        let [forward, down] = self.glide_mm_per_deg;
        let glide = Vec3::new(0.0, -down, forward) * open_deg;
        let twist = Mat3::from_rotation_y(
            (pose.twist.clamp(0.0, 1.0) - 0.5) * 2.0 * self.max_twist_deg.to_radians(),
        );
        let slide = Vec3::Z * (pose.slide.clamp(0.0, 1.0) - 0.5) * 2.0 * self.max_slide_mm;
        let rotation = twist * open;
        RigidMotion {
            rotation,
            translation: h - rotation * h + slide + glide,
        }
    }

    /// How much a rest point belongs to the mandible, 0 to 1.
    pub fn mandible_weight(&self, p: [f32; 3]) -> f32 {
        let c = self.mouth_corner;
        let h = self.region_back;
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

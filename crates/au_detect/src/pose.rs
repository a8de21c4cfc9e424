//! Head pose: MediaPipe's face geometry pipeline. The 468 face landmarks are lifted into a
//! perspective camera's metric space (vertical field of view 63 degrees, near plane 1, origin at
//! the image's top-left corner), the depth is fixed by two rounds of weighted Procrustes fits of
//! the canonical face, and a last fit gives the pose that maps the canonical face (cm) into
//! camera space.
//!
//! The canonical face and the fit's weights come from the bundle's geometry metadata; they are
//! passed in ([`HeadPoseSolver::new`]) so this crate does not read the bundle itself.
//!
//! Reported like OpenFace ([`HeadPose::openface`]): translation in mm and rotation in radians
//! about x, y, z in OpenCV's camera frame (x right, y down, z forward), `R = Rx Ry Rz`.

/// A solved head pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadPose {
    /// Row-major 4x4 `[s R | t; 0 0 0 1]` from canonical-face coordinates (cm) to the camera
    /// (OpenGL convention: x right, y up, z toward the viewer; cm), as MediaPipe reports it.
    pub matrix: [[f32; 4]; 4],
    /// The fit's scale `s`.
    pub scale: f32,
}

impl HeadPose {
    /// The rotation (without scale), row-major.
    pub fn rotation(&self) -> [[f32; 3]; 3] {
        std::array::from_fn(|i| std::array::from_fn(|j| self.matrix[i][j] / self.scale))
    }

    /// OpenFace's `pose_Tx, pose_Ty, pose_Tz` (mm) and `pose_Rx, pose_Ry, pose_Rz` (radians).
    pub fn openface(&self) -> ([f32; 3], [f32; 3]) {
        let r = self.rotation();
        // OpenGL to OpenCV camera axes: y and z flip, R' = F R F, t' = F t.
        let f = [1.0, -1.0, -1.0];
        let rc: [[f32; 3]; 3] =
            std::array::from_fn(|i| std::array::from_fn(|j| f[i] * r[i][j] * f[j]));
        let t = [
            self.matrix[0][3] * 10.0,
            -self.matrix[1][3] * 10.0,
            -self.matrix[2][3] * 10.0,
        ];
        let ry = rc[0][2].clamp(-1.0, 1.0).asin();
        let rx = (-rc[1][2]).atan2(rc[2][2]);
        let rz = (-rc[0][1]).atan2(rc[0][0]);
        (t, [rx, ry, rz])
    }
}

/// The solver: the canonical face and the landmarks' weights.
#[derive(Debug, Clone)]
pub struct HeadPoseSolver {
    canonical: Vec<[f64; 3]>,
    weights: Vec<f64>,
}

/// Vertical field of view of the virtual camera, degrees.
pub const VERTICAL_FOV_DEGREES: f64 = 63.0;
/// Near plane of the virtual camera.
pub const NEAR: f64 = 1.0;

impl HeadPoseSolver {
    /// From the canonical face's 468 vertices in cm and `(landmark, weight)` pairs.
    pub fn new(canonical_cm: &[[f32; 3]], weights: &[(u32, f32)]) -> Option<Self> {
        if canonical_cm.len() != 468 {
            return None;
        }
        let mut w = vec![0.0; 468];
        for &(i, v) in weights {
            *w.get_mut(i as usize)? = f64::from(v);
        }
        Some(Self {
            canonical: canonical_cm.iter().map(|p| p.map(f64::from)).collect(),
            weights: w,
        })
    }

    /// The pose of a face from its landmarks (normalised to a `width` x `height` image; only the
    /// first 468 are used). `None` when the landmarks collapse to a point or a line in the
    /// image (their spread across its narrowest direction, the root mean square, under a
    /// thousandth of the image), which is no face, or the fit fails, and for a size or one of
    /// those landmarks that is not finite.
    pub fn solve(&self, landmarks: &[[f32; 3]], width: f32, height: f32) -> Option<HeadPose> {
        let size = |v: f32| v.is_finite() && v > 0.0;
        if landmarks.len() < 468 || !size(width) || !size(height) {
            return None;
        }
        if !landmarks[..468].iter().flatten().all(|v| v.is_finite()) {
            return None;
        }
        let pts: Vec<[f64; 3]> = landmarks[..468].iter().map(|p| p.map(f64::from)).collect();
        let mean = pts
            .iter()
            .fold([0.0; 2], |a, p| [a[0] + p[0] / 468.0, a[1] + p[1] / 468.0]);
        // The spread across the landmarks' narrowest direction in the image: the square root
        // of the smaller eigenvalue of their 2x2 covariance. Landmarks on a point or a line of
        // the image are no face (a fit to them, depths and all, would still give a pose).
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for p in &pts {
            let (dx, dy) = (p[0] - mean[0], p[1] - mean[1]);
            sxx += dx * dx / 468.0;
            sxy += dx * dy / 468.0;
            syy += dy * dy / 468.0;
        }
        let half_trace = 0.5 * (sxx + syy);
        let narrowest = (half_trace - (0.25 * (sxx - syy).powi(2) + sxy * sxy).sqrt())
            .max(0.0)
            .sqrt();
        if narrowest <= 1e-3 {
            return None;
        }
        let h_near = 2.0 * NEAR * (0.5 * VERTICAL_FOV_DEGREES.to_radians()).tan();
        let w_near = f64::from(width) * h_near / f64::from(height);
        let (l, r, b, t) = (-w_near / 2.0, w_near / 2.0, -h_near / 2.0, h_near / 2.0);
        let projected: Vec<[f64; 3]> = pts
            .iter()
            .map(|p| {
                [
                    p[0] * (r - l) + l,
                    (1.0 - p[1]) * (t - b) + b,
                    p[2] * (r - l),
                ]
            })
            .collect();
        let depth_offset = projected.iter().map(|p| p[2]).sum::<f64>() / 468.0;
        let unproject = |scale: f64| -> Vec<[f64; 3]> {
            projected
                .iter()
                .map(|p| {
                    let z = (p[2] - depth_offset + NEAR) / scale;
                    [p[0] * z / NEAR, p[1] * z / NEAR, -z]
                })
                .collect()
        };
        let first: Vec<[f64; 3]> = projected.iter().map(|p| [p[0], p[1], -p[2]]).collect();
        let (s1, _, _) = procrustes(&self.canonical, &first, &self.weights)?;
        let (s2, _, _) = procrustes(&self.canonical, &unproject(s1), &self.weights)?;
        let (s, rot, tr) = procrustes(&self.canonical, &unproject(s1 * s2), &self.weights)?;
        let mut m = [[0f32; 4]; 4];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = (s * rot[i][j]) as f32;
            }
            m[i][3] = tr[i] as f32;
        }
        m[3][3] = 1.0;
        if m.iter().flatten().any(|v| !v.is_finite()) {
            return None;
        }
        Some(HeadPose {
            matrix: m,
            scale: s as f32,
        })
    }
}

/// Weighted similarity fit `tgt ~ s R src + t` (MediaPipe's procrustes solver, with the rotation
/// by Horn's quaternion method, the same optimum as its SVD with the reflection fixed).
/// Returns `(s, R, t)`, `R` row-major; `None` when the weights sum to zero or the points are
/// degenerate (all in one place).
pub fn procrustes(
    src: &[[f64; 3]],
    tgt: &[[f64; 3]],
    w: &[f64],
) -> Option<(f64, [[f64; 3]; 3], [f64; 3])> {
    let total: f64 = w.iter().sum();
    if total <= 0.0 {
        return None;
    }
    let sw: Vec<f64> = w.iter().map(|v| v.sqrt()).collect();
    let a: Vec<[f64; 3]> = src.iter().zip(&sw).map(|(p, s)| p.map(|v| v * s)).collect();
    let bm: Vec<[f64; 3]> = tgt.iter().zip(&sw).map(|(p, s)| p.map(|v| v * s)).collect();
    let c: [f64; 3] =
        std::array::from_fn(|k| src.iter().zip(w).map(|(p, wi)| p[k] * wi).sum::<f64>() / total);
    let ac: Vec<[f64; 3]> = a
        .iter()
        .zip(&sw)
        .map(|(p, s)| std::array::from_fn(|k| p[k] - c[k] * s))
        .collect();
    // M[j][k] = sum_i ac_i[j] b_i[k]
    let mut m = [[0f64; 3]; 3];
    for (p, q) in ac.iter().zip(&bm) {
        for j in 0..3 {
            for k in 0..3 {
                m[j][k] += p[j] * q[k];
            }
        }
    }
    let norm = m.iter().flatten().map(|v| v * v).sum::<f64>().sqrt();
    if norm <= 1e-9 {
        return None;
    }
    let rot = horn_rotation(&m);
    let mut num = 0.0;
    let mut den = 0.0;
    for ((p, q), pa) in ac.iter().zip(&bm).zip(&a) {
        for i in 0..3 {
            let rp: f64 = (0..3).map(|j| rot[i][j] * p[j]).sum();
            num += rp * q[i];
            den += p[i] * pa[i];
        }
    }
    if den <= 1e-9 {
        return None;
    }
    let s = num / den;
    if s <= 1e-9 {
        return None;
    }
    let mut t = [0f64; 3];
    for ((p, q), si) in a.iter().zip(&bm).zip(&sw) {
        for i in 0..3 {
            let rp: f64 = (0..3).map(|j| rot[i][j] * p[j]).sum();
            t[i] += si * (q[i] - s * rp);
        }
    }
    Some((s, rot, t.map(|v| v / total)))
}

/// The rotation maximising `sum_i b_i . R a_i` for `M = sum_i a_i b_i^T` (Horn 1987): the unit
/// quaternion of the largest eigenvalue of his symmetric 4x4 matrix, found by Jacobi sweeps.
fn horn_rotation(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let (sxx, sxy, sxz) = (m[0][0], m[0][1], m[0][2]);
    let (syx, syy, syz) = (m[1][0], m[1][1], m[1][2]);
    let (szx, szy, szz) = (m[2][0], m[2][1], m[2][2]);
    let mut n = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ];
    let mut v = [[0f64; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _ in 0..50 {
        let off: f64 = (0..4)
            .flat_map(|i| (0..4).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| n[i][j] * n[i][j])
            .sum();
        if off < 1e-30 {
            break;
        }
        for p in 0..4 {
            for q in p + 1..4 {
                if n[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (n[q][q] - n[p][p]) / (2.0 * n[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..4 {
                    let (a, b) = (n[k][p], n[k][q]);
                    n[k][p] = c * a - s * b;
                    n[k][q] = s * a + c * b;
                }
                for k in 0..4 {
                    let (a, b) = (n[p][k], n[q][k]);
                    n[p][k] = c * a - s * b;
                    n[q][k] = s * a + c * b;
                }
                for row in v.iter_mut() {
                    let (a, b) = (row[p], row[q]);
                    row[p] = c * a - s * b;
                    row[q] = s * a + c * b;
                }
            }
        }
    }
    let best = (0..4)
        .max_by(|&a, &b| n[a][a].total_cmp(&n[b][b]))
        .unwrap_or(0);
    let q: [f64; 4] = std::array::from_fn(|i| v[i][best]);
    let len = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    let [w, x, y, z] = q.map(|x| x / len);
    [
        [
            w * w + x * x - y * y - z * z,
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            w * w - x * x + y * y - z * z,
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            w * w - x * x - y * y + z * z,
        ],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn procrustes_recovers_a_known_similarity() {
        let src: Vec<[f64; 3]> = (0..20)
            .map(|i| {
                let f = i as f64;
                [
                    (f * 0.37).sin() * 5.0,
                    (f * 0.91).cos() * 3.0,
                    f * 0.2 - 2.0,
                ]
            })
            .collect();
        let (ax, ay) = (0.3f64, -0.5f64);
        let rx = [
            [1.0, 0.0, 0.0],
            [0.0, ax.cos(), -ax.sin()],
            [0.0, ax.sin(), ax.cos()],
        ];
        let ry = [
            [ay.cos(), 0.0, ay.sin()],
            [0.0, 1.0, 0.0],
            [-ay.sin(), 0.0, ay.cos()],
        ];
        let r: [[f64; 3]; 3] = std::array::from_fn(|i| {
            std::array::from_fn(|j| (0..3).map(|k| rx[i][k] * ry[k][j]).sum())
        });
        let (s, t) = (1.7, [0.5, -2.0, 30.0]);
        let tgt: Vec<[f64; 3]> = src
            .iter()
            .map(|p| {
                std::array::from_fn(|i| s * (0..3).map(|j| r[i][j] * p[j]).sum::<f64>() + t[i])
            })
            .collect();
        let w: Vec<f64> = (0..20).map(|i| 0.5 + (i % 3) as f64).collect();
        let (s2, r2, t2) = procrustes(&src, &tgt, &w).unwrap();
        assert!((s2 - s).abs() < 1e-9, "{s2}");
        for i in 0..3 {
            assert!((t2[i] - t[i]).abs() < 1e-9);
            for j in 0..3 {
                assert!((r2[i][j] - r[i][j]).abs() < 1e-9);
            }
        }
    }
}

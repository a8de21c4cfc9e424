//! The spatial (6D) vector algebra of Featherstone's "Rigid Body Dynamics Algorithms" (2008),
//! as much of it as the neck needs: motion and force vectors, Plücker transforms and 6x6
//! inertias. Vectors are (angular; linear) and expressed in a body's frame.

use glam::{DMat3, DVec3};

/// A spatial motion vector: angular velocity and the linear velocity of the frame's origin.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Motion {
    /// Angular part.
    pub w: DVec3,
    /// Linear part (at the origin).
    pub v: DVec3,
}

/// A spatial force vector: moment about the frame's origin and force.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Force {
    /// Moment about the origin.
    pub n: DVec3,
    /// Force.
    pub f: DVec3,
}

impl Motion {
    /// `self x m` (motion cross product).
    pub fn cross_motion(self, m: Motion) -> Motion {
        Motion {
            w: self.w.cross(m.w),
            v: self.w.cross(m.v) + self.v.cross(m.w),
        }
    }

    /// `self x* f` (force cross product).
    pub fn cross_force(self, f: Force) -> Force {
        Force {
            n: self.w.cross(f.n) + self.v.cross(f.f),
            f: self.w.cross(f.f),
        }
    }

    /// Power of a force on this motion.
    pub fn dot(self, f: Force) -> f64 {
        self.w.dot(f.n) + self.v.dot(f.f)
    }

    /// As a column `[w; v]`.
    pub fn to_array(self) -> [f64; 6] {
        [self.w.x, self.w.y, self.w.z, self.v.x, self.v.y, self.v.z]
    }
}

impl std::ops::Add for Motion {
    type Output = Motion;
    fn add(self, o: Motion) -> Motion {
        Motion {
            w: self.w + o.w,
            v: self.v + o.v,
        }
    }
}

impl std::ops::Add for Force {
    type Output = Force;
    fn add(self, o: Force) -> Force {
        Force {
            n: self.n + o.n,
            f: self.f + o.f,
        }
    }
}

impl std::ops::Sub for Force {
    type Output = Force;
    fn sub(self, o: Force) -> Force {
        Force {
            n: self.n - o.n,
            f: self.f - o.f,
        }
    }
}

impl Force {
    /// From a column `[n; f]`.
    pub fn from_array(a: [f64; 6]) -> Force {
        Force {
            n: DVec3::new(a[0], a[1], a[2]),
            f: DVec3::new(a[3], a[4], a[5]),
        }
    }
}

/// A Plücker transform from frame A to frame B: `e` turns A coordinates into B coordinates and
/// `r` is B's origin in A coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Xform {
    /// Rotation, A coordinates to B coordinates.
    pub e: DMat3,
    /// B's origin in A.
    pub r: DVec3,
}

impl Xform {
    /// A motion vector of A, expressed in B.
    pub fn motion(&self, m: Motion) -> Motion {
        Motion {
            w: self.e * m.w,
            v: self.e * (m.v - self.r.cross(m.w)),
        }
    }

    /// A force vector of B, expressed in A (the transpose of [`Xform::motion`]).
    pub fn force_to_parent(&self, f: Force) -> Force {
        let n = self.e.transpose() * f.n;
        let ff = self.e.transpose() * f.f;
        Force {
            n: n + self.r.cross(ff),
            f: ff,
        }
    }

    /// The 6x6 matrix of [`Xform::motion`].
    pub fn matrix(&self) -> Mat6 {
        let rx = skew(self.r);
        let lower = -(self.e * rx);
        let mut m = Mat6::zero();
        m.set_block(0, 0, self.e);
        m.set_block(3, 0, lower);
        m.set_block(3, 3, self.e);
        m
    }
}

/// The cross-product matrix of `v`.
pub fn skew(v: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, v.z, -v.y),
        DVec3::new(-v.z, 0.0, v.x),
        DVec3::new(v.y, -v.x, 0.0),
    )
}

/// A 6x6 matrix, row-major: inertias map motion to force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mat6(pub [[f64; 6]; 6]);

impl Mat6 {
    /// All zeros.
    pub fn zero() -> Self {
        Mat6([[0.0; 6]; 6])
    }

    /// The spatial inertia of a rigid body of mass `m`, centre of mass `c` and rotational
    /// inertia `ic` about it, about the frame's origin.
    pub fn rigid_body(m: f64, c: DVec3, ic: DMat3) -> Self {
        let cx = skew(c);
        let mut out = Mat6::zero();
        out.set_block(0, 0, ic + cx * cx.transpose() * m);
        out.set_block(0, 3, cx * m);
        out.set_block(3, 0, cx.transpose() * m);
        out.set_block(3, 3, DMat3::IDENTITY * m);
        out
    }

    /// Writes a 3x3 block at (`row`, `col`).
    pub fn set_block(&mut self, row: usize, col: usize, b: DMat3) {
        for i in 0..3 {
            for j in 0..3 {
                self.0[row + i][col + j] = b.col(j)[i];
            }
        }
    }

    /// The 3x3 block at (`row`, `col`).
    pub fn block(&self, row: usize, col: usize) -> DMat3 {
        DMat3::from_cols_array_2d(&std::array::from_fn(|j| {
            std::array::from_fn(|i| self.0[row + i][col + j])
        }))
    }

    /// `self * m`.
    #[inline]
    pub fn mul_motion(&self, m: Motion) -> Force {
        let x = m.to_array();
        let mut out = [0.0; 6];
        for (o, row) in out.iter_mut().zip(&self.0) {
            *o = row[0] * x[0]
                + row[1] * x[1]
                + row[2] * x[2]
                + row[3] * x[3]
                + row[4] * x[4]
                + row[5] * x[5];
        }
        Force::from_array(out)
    }

    /// `self * o`.
    pub fn mul(&self, o: &Mat6) -> Mat6 {
        let mut out = [[0.0; 6]; 6];
        for (out_row, row) in out.iter_mut().zip(&self.0) {
            for (k, &a) in row.iter().enumerate() {
                for (v, &b) in out_row.iter_mut().zip(&o.0[k]) {
                    *v += a * b;
                }
            }
        }
        Mat6(out)
    }

    /// The transpose.
    pub fn transpose(&self) -> Mat6 {
        Mat6(std::array::from_fn(|i| {
            std::array::from_fn(|j| self.0[j][i])
        }))
    }

    /// `self + o`.
    pub fn add(&self, o: &Mat6) -> Mat6 {
        let mut out = self.0;
        for (row, orow) in out.iter_mut().zip(&o.0) {
            for (v, &w) in row.iter_mut().zip(orow) {
                *v += w;
            }
        }
        Mat6(out)
    }

    /// The inertia of a child, expressed in the parent: `X^T I X`, computed by 3x3 blocks
    /// (rotation, then the shift of the reference point) for a symmetric `I = [A B; B^T C]`.
    pub fn to_parent(&self, x: &Xform) -> Mat6 {
        let (e, et) = (x.e, x.e.transpose());
        let a = et * self.block(0, 0) * e;
        let b = et * self.block(0, 3) * e;
        let c = et * self.block(3, 3) * e;
        let rx = skew(x.r);
        // [1 rx; 0 1] [A B; B^T C] [1 0; -rx 1]
        let b_shift = b + rx * c;
        let mut out = Mat6::zero();
        out.set_block(0, 0, a + rx * b.transpose() - b_shift * rx);
        out.set_block(0, 3, b_shift);
        out.set_block(3, 0, b_shift.transpose());
        out.set_block(3, 3, c);
        out
    }

    /// `X^T I X` by full 6x6 products (the reference that [`Mat6::to_parent`] is tested
    /// against).
    pub fn to_parent_dense(&self, x: &Xform) -> Mat6 {
        let xm = x.matrix();
        xm.transpose().mul(&self.mul(&xm))
    }
}

/// A symmetric 6x6 inertia kept as its 3x3 blocks `[a b; b^T c]`: what the articulated-body
/// algorithm works with, so that no step builds or reads a dense [`Mat6`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockInertia {
    /// Angular-angular block.
    pub a: DMat3,
    /// Angular-linear block.
    pub b: DMat3,
    /// Linear-linear block.
    pub c: DMat3,
}

impl BlockInertia {
    /// The blocks of a symmetric [`Mat6`].
    pub fn from_mat6(m: &Mat6) -> Self {
        Self {
            a: m.block(0, 0),
            b: m.block(0, 3),
            c: m.block(3, 3),
        }
    }

    /// As a dense matrix.
    pub fn to_mat6(&self) -> Mat6 {
        let mut m = Mat6::zero();
        m.set_block(0, 0, self.a);
        m.set_block(0, 3, self.b);
        m.set_block(3, 0, self.b.transpose());
        m.set_block(3, 3, self.c);
        m
    }

    /// `self * m`.
    #[inline]
    pub fn mul_motion(&self, m: Motion) -> Force {
        Force {
            n: self.a * m.w + self.b * m.v,
            f: self.b.transpose() * m.w + self.c * m.v,
        }
    }

    /// `self + o`.
    #[inline]
    pub fn add(&self, o: &BlockInertia) -> BlockInertia {
        BlockInertia {
            a: self.a + o.a,
            b: self.b + o.b,
            c: self.c + o.c,
        }
    }

    /// `X^T [0 0; 0 c] X`: a child's inertia with only a linear block (what a ball joint
    /// passes on to its parent) expressed in the parent, for a symmetric `c`. With `E` and
    /// `r` the transform's rotation and offset and `C = E^T c E`: the blocks `-[r]x C [r]x`,
    /// `[r]x C` and `C`, the skew products taken as cross products and the symmetric blocks
    /// computed once per pair of entries.
    #[inline]
    pub fn linear_to_parent(c: DMat3, x: &Xform) -> BlockInertia {
        let c = congruence(&x.e, &c);
        let r = x.r;
        let b = DMat3::from_cols(r.cross(c.x_axis), r.cross(c.y_axis), r.cross(c.z_axis));
        // Row i of -(b [r]x) is r x (row i of b); the block is symmetric, so rows are columns.
        let bt = b.transpose();
        let a = DMat3::from_cols(r.cross(bt.x_axis), r.cross(bt.y_axis), r.cross(bt.z_axis));
        BlockInertia { a, b, c }
    }
}

/// A symmetric matrix from its upper triangle.
#[inline]
fn symmetric(xx: f64, xy: f64, xz: f64, yy: f64, yz: f64, zz: f64) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(xx, xy, xz),
        DVec3::new(xy, yy, yz),
        DVec3::new(xz, yz, zz),
    )
}

/// `e^T c e` for a symmetric `c`: `m = c e`, then one dot per entry of the upper triangle.
#[inline]
pub fn congruence(e: &DMat3, c: &DMat3) -> DMat3 {
    let m = *c * *e;
    let (e0, e1, e2) = (e.x_axis, e.y_axis, e.z_axis);
    let (m0, m1, m2) = (m.x_axis, m.y_axis, m.z_axis);
    symmetric(
        e0.dot(m0),
        e0.dot(m1),
        e0.dot(m2),
        e1.dot(m1),
        e1.dot(m2),
        e2.dot(m2),
    )
}

/// The adjugate (symmetric too) and determinant of a symmetric 3x3 matrix: its inverse is
/// `adj / det`. Kept apart so that a caller can multiply by the adjugate while the division
/// is under way.
#[inline]
pub fn adjugate_symmetric(m: &DMat3) -> (DMat3, f64) {
    let (xx, xy, xz) = (m.x_axis.x, m.y_axis.x, m.z_axis.x);
    let (yy, yz, zz) = (m.y_axis.y, m.z_axis.y, m.z_axis.z);
    let c00 = yy * zz - yz * yz;
    let c01 = xz * yz - xy * zz;
    let c02 = xy * yz - xz * yy;
    let adj = symmetric(
        c00,
        c01,
        c02,
        xx * zz - xz * xz,
        xy * xz - xx * yz,
        xx * yy - xy * xy,
    );
    (adj, xx * c00 + xy * c01 + xz * c02)
}

/// `c - s k^T b` where the product `k^T b` is known to be symmetric (as `(adj A B)^T B` is):
/// one dot of columns per entry of the upper triangle, mirrored.
#[inline]
pub fn sub_symmetric_product(c: &DMat3, s: f64, k: &DMat3, b: &DMat3) -> DMat3 {
    let (k0, k1, k2) = (k.x_axis, k.y_axis, k.z_axis);
    let (b0, b1, b2) = (b.x_axis, b.y_axis, b.z_axis);
    symmetric(
        c.x_axis.x - s * k0.dot(b0),
        c.y_axis.x - s * k0.dot(b1),
        c.z_axis.x - s * k0.dot(b2),
        c.y_axis.y - s * k1.dot(b1),
        c.z_axis.y - s * k1.dot(b2),
        c.z_axis.z - s * k2.dot(b2),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocked_inertia_transform_equals_dense() {
        let i = Mat6::rigid_body(
            1.3,
            DVec3::new(0.02, -0.05, 0.01),
            DMat3::from_cols_array(&[0.02, 0.001, 0.0, 0.001, 0.03, 0.002, 0.0, 0.002, 0.01]),
        );
        let x = Xform {
            e: DMat3::from_euler(glam::EulerRot::YZX, 0.3, -0.2, 0.5),
            r: DVec3::new(0.01, 0.3, -0.02),
        };
        let (a, b) = (i.to_parent(&x), i.to_parent_dense(&x));
        for r in 0..6 {
            for c in 0..6 {
                assert!((a.0[r][c] - b.0[r][c]).abs() < 1e-14, "{r} {c}");
            }
        }
    }

    #[test]
    fn symmetric_helpers_equal_the_plain_products() {
        let c = DMat3::from_cols_array(&[2.0, 0.3, -0.1, 0.3, 1.5, 0.2, -0.1, 0.2, 1.1]);
        let e = DMat3::from_euler(glam::EulerRot::YZX, -0.4, 0.25, 0.1);
        let b = DMat3::from_cols_array(&[0.1, -0.2, 0.3, 0.05, 0.4, -0.1, 0.2, 0.0, 0.7]);
        let close = |x: DMat3, y: DMat3| (x - y).to_cols_array().iter().all(|d| d.abs() < 1e-14);
        assert!(close(congruence(&e, &c), e.transpose() * c * e));
        let (adj, det) = adjugate_symmetric(&c);
        assert!(close(adj * (1.0 / det), c.inverse()));
        let k = c.inverse() * b;
        assert!(close(
            sub_symmetric_product(&c, 1.0, &k, &b),
            c - k.transpose() * b
        ));
    }

    #[test]
    fn linear_block_transform_equals_dense() {
        let c = DMat3::from_cols_array(&[2.0, 0.3, -0.1, 0.3, 1.5, 0.2, -0.1, 0.2, 1.1]);
        let x = Xform {
            e: DMat3::from_euler(glam::EulerRot::YZX, -0.4, 0.25, 0.1),
            r: DVec3::new(-0.02, 0.03, 0.01),
        };
        let only_c = BlockInertia {
            a: DMat3::ZERO,
            b: DMat3::ZERO,
            c,
        };
        let fast = BlockInertia::linear_to_parent(c, &x).to_mat6();
        let dense = only_c.to_mat6().to_parent_dense(&x);
        for r in 0..6 {
            for k in 0..6 {
                assert!((fast.0[r][k] - dense.0[r][k]).abs() < 1e-14, "{r} {k}");
            }
        }
        let m = Motion {
            w: DVec3::new(0.3, -1.0, 0.2),
            v: DVec3::new(0.5, 0.1, -0.7),
        };
        let (f1, f2) = (
            fast.mul_motion(m),
            BlockInertia::from_mat6(&fast).mul_motion(m),
        );
        assert!((f1.n - f2.n).length() < 1e-14 && (f1.f - f2.f).length() < 1e-14);
    }
}

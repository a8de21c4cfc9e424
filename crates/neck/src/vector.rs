//! Three-component vectors of SIMD lanes, for the passes that run on [`pulp`]'s vectors (the
//! muscle paths, the joints' passive torques): each lane is one segment or one joint.
//!
//! The vector code takes no closures (no `array::from_fn`, no `map`): a closure is a function
//! of its own, compiled without the dispatched instruction set, and the intrinsics inside it
//! become calls (measured: a physics step three times slower with one codegen unit).

/// x, y and z, each a vector of lanes.
pub(crate) type Vec3s<S> = [<S as pulp::Simd>::f64s; 3];

/// `a . b`, lane by lane.
#[inline(always)]
pub(crate) fn dot<S: pulp::Simd>(simd: S, a: Vec3s<S>, b: Vec3s<S>) -> S::f64s {
    let ab = simd.mul_f64s(a[0], b[0]);
    simd.mul_add_e_f64s(a[2], b[2], simd.mul_add_e_f64s(a[1], b[1], ab))
}

/// `a x b`, lane by lane.
#[inline(always)]
pub(crate) fn cross<S: pulp::Simd>(simd: S, a: Vec3s<S>, b: Vec3s<S>) -> Vec3s<S> {
    [
        simd.sub_f64s(simd.mul_f64s(a[1], b[2]), simd.mul_f64s(a[2], b[1])),
        simd.sub_f64s(simd.mul_f64s(a[2], b[0]), simd.mul_f64s(a[0], b[2])),
        simd.sub_f64s(simd.mul_f64s(a[0], b[1]), simd.mul_f64s(a[1], b[0])),
    ]
}

/// `v` in every lane.
#[inline(always)]
pub(crate) fn splat<S: pulp::Simd>(simd: S, v: [f64; 3]) -> Vec3s<S> {
    [
        simd.splat_f64s(v[0]),
        simd.splat_f64s(v[1]),
        simd.splat_f64s(v[2]),
    ]
}

/// Which instruction set a vector pass runs on: the best the processor has (what [`pulp`]
/// picks), or, for the tests that hold the others to it, AVX2 or plain scalar code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Isa {
    /// What [`pulp::Arch`] finds: AVX-512, AVX2 with FMA, or scalar code.
    Best,
    /// AVX2 with FMA where the processor has it, scalar code otherwise.
    #[cfg_attr(not(test), allow(dead_code))]
    Avx2,
    /// Scalar code (vectors of one lane).
    #[cfg_attr(not(test), allow(dead_code))]
    Scalar,
}

/// Runs `op` on the instruction set `isa`.
#[inline]
pub(crate) fn dispatch<Op: pulp::WithSimd>(isa: Isa, op: Op) -> Op::Output {
    match isa {
        Isa::Best => pulp::Arch::new().dispatch(op),
        Isa::Scalar => pulp::Simd::vectorize(pulp::Scalar::new(), op),
        Isa::Avx2 => {
            #[cfg(target_arch = "x86_64")]
            if let Some(v3) = pulp::x86::V3::try_new() {
                return pulp::Simd::vectorize(v3, op);
            }
            pulp::Simd::vectorize(pulp::Scalar::new(), op)
        }
    }
}

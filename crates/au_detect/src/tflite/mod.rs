//! The TFLite reader and interpreter (design section 8): a hand-written FlatBuffers reader of
//! `.tflite` files and an NHWC `f32` interpreter for exactly the operators MediaPipe's
//! FaceLandmarker networks use. `f16` weights are dequantised when the model is read; the
//! operator code is the larger of `builtin_code` and `deprecated_builtin_code`.
//!
//! Speed: the convolutions run on SIMD kernels (`gemm`, `depthwise`) dispatched by `pulp` to
//! the widest instruction set the processor has; the ADD, RELU and PRELU after a convolution
//! are folded into it when nothing else reads their tensors; a tensor is dropped after its last
//! reader. `benches/tflite.rs` times all three networks against LiteRT.

pub mod depthwise;
mod flatbuf;
pub mod gemm;
mod interp;
mod model;
pub mod ops;

pub use interp::{Interpreter, Tensor};
pub use model::{Activation, Data, Model, Node, Op, Padding, SliceMasks, TensorInfo, Window};

/// An error reading or running a model.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TfliteError {
    /// The file is not a well-formed TFLite model (truncated, corrupt offsets).
    #[error("corrupt TFLite model: {0}")]
    Corrupt(String),
    /// The model uses something this interpreter does not implement.
    #[error("unsupported in this TFLite interpreter: {0}")]
    Unsupported(String),
    /// Shapes or inputs do not fit.
    #[error("tensor shapes: {0}")]
    Shape(String),
    /// A setting of the pipeline around the networks is out of its range.
    #[error("landmarker setting: {0}")]
    Setting(String),
}

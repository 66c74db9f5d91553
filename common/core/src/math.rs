//! The elementary functions of the model and the controller (`exp`, `ln`, `sin`/`cos`, `tanh`,
//! `pow`, `atan2`, `asin`), from the pure-Rust `libm` crate instead of the C library.
//!
//! Why: an agent process runs its step on cold caches and a cold TLB (50 agent processes
//! share each core at N = 100). glibc's double-precision `asin`, `atan2`, `sin`/`cos` are
//! table-driven (IBM's correctly rounded routines), so one agent step touched 16 pages of
//! `libm.so` alone; `libm`'s polynomial routines are compiled into our binary, inlined by LTO,
//! and touch a few cache lines of constants. Both are accurate to < 1 ulp; they differ in the
//! last bit for some arguments, so every caller here uses these, the in-process reference and
//! every process alike (bit-identity holds because it is the same code). `sqrt` stays the
//! IEEE instruction of `f64::sqrt`.

/// `eˣ`.
#[inline]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}

/// Natural logarithm `ln x`.
#[inline]
pub fn ln(x: f64) -> f64 {
    libm::log(x)
}

/// `(sin x, cos x)`, `x` in radians.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// `cos x`, `x` in radians.
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// `tanh x`.
#[inline]
pub fn tanh(x: f64) -> f64 {
    libm::tanh(x)
}

/// `xʸ`.
#[inline]
pub fn powf(x: f64, y: f64) -> f64 {
    libm::pow(x, y)
}

/// The angle of `(x, y)` in radians, in `(−π, π]`.
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

/// `arcsin x` in radians, `x ∈ [−1, 1]`.
#[inline]
pub fn asin(x: f64) -> f64 {
    libm::asin(x)
}

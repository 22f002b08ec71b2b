//! Platform-independent math for values that feed the simulation.
//!
//! `f32::sin` and friends may lower to platform intrinsics whose last bit differs
//! between x86-64 and wasm32; `libm` is pure Rust and identical everywhere.
//! `sqrt` is IEEE-754 correctly rounded on every platform, so it is safe as is.

#[inline]
pub fn sin(x: f32) -> f32 {
    libm::sinf(x)
}
#[inline]
pub fn cos(x: f32) -> f32 {
    libm::cosf(x)
}
#[inline]
pub fn atan2(y: f32, x: f32) -> f32 {
    libm::atan2f(y, x)
}
#[inline]
pub fn tan(x: f32) -> f32 {
    libm::tanf(x)
}
#[inline]
pub fn hypot2(x: f32, y: f32) -> f32 {
    (x * x + y * y).sqrt()
}
/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f32) -> f32 {
    let two_pi = 2.0 * core::f32::consts::PI;
    let mut a = libm::fmodf(a, two_pi);
    if a <= -core::f32::consts::PI {
        a += two_pi;
    } else if a > core::f32::consts::PI {
        a -= two_pi;
    }
    a
}

/// `sin` in f64, for values (such as a recorded log's headings) kept in double precision.
#[inline]
pub fn sin_f64(x: f64) -> f64 {
    libm::sin(x)
}
/// `cos` in f64.
#[inline]
pub fn cos_f64(x: f64) -> f64 {
    libm::cos(x)
}
/// Wraps an f64 angle to (-pi, pi].
pub fn wrap_angle_f64(a: f64) -> f64 {
    let two_pi = 2.0 * core::f64::consts::PI;
    let mut a = libm::fmod(a, two_pi);
    if a <= -core::f64::consts::PI {
        a += two_pi;
    } else if a > core::f64::consts::PI {
        a -= two_pi;
    }
    a
}

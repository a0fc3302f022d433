//! Numbers as the record's CSV writes them: `format!("{x:.6e}")`, the same bytes, by
//! floating-point arithmetic where it is provably right and by the standard library
//! elsewhere. The standard library's exact-digit generation was most of
//! [`crate::Record::to_csv`]'s time (63 ms for the paper cycle's 12 000 rows of 85 columns;
//! docs/perf.md).
//!
//! Why the arithmetic is right. For `|x|` between `10^E` and `10^(E+1)` the seven digits are
//! `round(|x|·10^(6−E))`, a number between 10⁶ and 10⁷, rounded as the exact product is.
//! With `|6 − E| ≤ 22` the power of ten is exact as a double, so the computed product `y` is
//! the exact one rounded once: off by at most half an ulp of a number below 2²⁴, 1e-9.
//! Rounding `y` to an integer gives the exact product's rounding unless the exact product
//! lies within that 1e-9 of a half-integer; `y` farther than 1e-6 from one proves it does
//! not. Zero is written as the standard library writes it (`0.000000e0`, `-0.000000e0`);
//! everything else — `y` that close to a half-integer, exponents out of that range,
//! subnormals, infinities and NaN — goes to the standard library.

use std::fmt::Write as _;

/// The powers of ten a double holds exactly.
const EXACT_POWERS: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Appends `x` to `out` exactly as `write!(out, "{x:.6e}")` would.
pub(crate) fn push_sci6(out: &mut String, x: f64) {
    if x == 0.0 {
        out.push_str(if x.is_sign_negative() {
            "-0.000000e0"
        } else {
            "0.000000e0"
        });
        return;
    }
    match seven_digits(x) {
        Some((mantissa, power)) => push_digits(out, x < 0.0, mantissa, power),
        None => {
            let _ = write!(out, "{x:.6e}");
        }
    }
}

/// The seven significant digits of `x` as an integer in `10⁶..10⁷` and the decimal exponent
/// of the first, when the arithmetic proves them (module doc); `None` otherwise.
fn seven_digits(x: f64) -> Option<(u32, i32)> {
    if !x.is_normal() {
        return None;
    }
    let a = x.abs();
    // log₁₀ 2 times the binary exponent: the decimal exponent, or one below it.
    let binary = ((a.to_bits() >> 52) & 0x7ff) as i32 - 1023;
    let mut power = (f64::from(binary) * std::f64::consts::LOG10_2).floor() as i32;
    for _ in 0..3 {
        let shift = 6 - power;
        let scale = *EXACT_POWERS.get(shift.unsigned_abs() as usize)?;
        let y = if shift >= 0 { a * scale } else { a / scale };
        if y >= 1e7 {
            power += 1;
        } else if y < 1e6 {
            power -= 1;
        } else if ((y - y.floor()) - 0.5).abs() <= 1e-6 {
            return None;
        } else {
            // 9 999 999.5 and above round up to the next power (`1.000000e(E+1)`).
            let rounded = y.round() as u32;
            return Some(if rounded == 10_000_000 {
                (1_000_000, power + 1)
            } else {
                (rounded, power)
            });
        }
    }
    None
}

/// Appends `d.dddddde±p` for the seven digits `mantissa` and the exponent `power`.
fn push_digits(out: &mut String, negative: bool, mut mantissa: u32, power: i32) {
    // `-d.dddddde-ddd` at most: built here, appended once.
    let mut text = [0u8; 16];
    let mut len = 0;
    let mut put = |b: u8| {
        text[len] = b;
        len += 1;
    };
    if negative {
        put(b'-');
    }
    let mut seven = [0u8; 7];
    for slot in seven.iter_mut().rev() {
        *slot = b'0' + (mantissa % 10) as u8;
        mantissa /= 10;
    }
    put(seven[0]);
    put(b'.');
    for &d in &seven[1..] {
        put(d);
    }
    put(b'e');
    if power < 0 {
        put(b'-');
    }
    // Within the exact powers' range the exponent has at most two digits.
    let p = power.unsigned_abs();
    if p >= 10 {
        put(b'0' + (p / 10 % 10) as u8);
    }
    put(b'0' + (p % 10) as u8);
    // ASCII by construction.
    if let Ok(t) = std::str::from_utf8(&text[..len]) {
        out.push_str(t);
    }
}

#[cfg(test)]
mod tests {
    use super::push_sci6;
    use proptest::prelude::*;

    fn ours(x: f64) -> String {
        let mut s = String::new();
        push_sci6(&mut s, x);
        s
    }

    #[test]
    fn the_awkward_values_are_the_standard_librarys() {
        let cases = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            2.0,
            9.9999995,
            9.999_999_5e10,
            0.999_999_95,
            1.234_567_5,
            -1.718_586e-8,
            0.1 + 0.2,
            1e16,
            1.5e17,
            123_456_789.0,
            0.001,
            1e-5,
            0.000_123,
            1e21,
            1e22,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            -2.5e-310,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            12_345_678_901_234_567_890.0,
            1.000_000_5,
            1.000_000_49,
            1.000_000_51,
        ];
        for x in cases {
            assert_eq!(ours(x), format!("{x:.6e}"), "{x:e}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(50_000))]

        #[test]
        fn any_double_is_written_as_the_standard_library_writes_it(bits in any::<u64>()) {
            let x = f64::from_bits(bits);
            prop_assert_eq!(ours(x), format!("{x:.6e}"));
        }

        #[test]
        fn any_double_the_arithmetic_takes_too(
            bits in any::<u64>(),
            binary in -60i64..100,
        ) {
            // Uniform bits seldom land where the exact powers of ten reach (decimal
            // exponents −16 to 28): every mantissa and sign there.
            let x = f64::from_bits(
                (bits & 0x800f_ffff_ffff_ffff) | (((binary + 1023) as u64) << 52),
            );
            prop_assert_eq!(ours(x), format!("{x:.6e}"));
        }

        #[test]
        fn doubles_next_to_the_rounding_midpoints_too(
            mantissa in 1_000_000u64..10_000_000,
            power in -300i32..300,
            nudge in -3i64..=3,
        ) {
            // The double nearest (m + ½)·10^p, and its neighbours a few ulps away: where
            // shortest digits and exact digits could round apart.
            let mid: f64 = format!("{mantissa}5e{}", power - 7).parse().unwrap_or(1.0);
            let x = f64::from_bits((mid.to_bits() as i64 + nudge) as u64);
            prop_assert_eq!(ours(x), format!("{x:.6e}"));
            prop_assert_eq!(ours(-x), format!("{:.6e}", -x));
        }
    }
}

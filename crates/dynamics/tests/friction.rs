//! The smooth Coulomb law's sign against the standard library's `tanh`.

use rac_dynamics::{COULOMB_SPEED, friction_torque, smooth_sign};

/// From 1e-12 to 40 (both signs, 0.55 and the float just below it included): within 3
/// units in the last place of `f64::tanh` from 0.55 up, within 4e-16 absolute below; odd,
/// exactly ±1 far out, NaN kept.
#[test]
fn the_smooth_sign_is_tanh_to_the_last_places() {
    let (mut worst_ulps, mut worst_abs): (f64, f64) = (0.0, 0.0);
    let mut at_switch = 0;
    for k in 0..200_000 {
        let x = 10f64.powf(-12.0 + 13.6 * k as f64 / 200_000.0);
        for x in [x, -x, 0.55, 0.55f64.next_down()] {
            let (got, want) = (smooth_sign(x), x.tanh());
            if x.abs() >= 0.55 {
                worst_ulps = worst_ulps.max((got - want).abs() / (want.abs() * f64::EPSILON));
            } else {
                worst_abs = worst_abs.max((got - want).abs());
            }
            assert_eq!(smooth_sign(-x), -got, "odd at {x}");
            assert!(got.abs() <= 1.0);
            if x.abs() == 0.55 {
                at_switch += 1;
            }
        }
    }
    assert!(worst_ulps <= 3.0, "{worst_ulps} units in the last place");
    assert!(worst_abs <= 4e-16, "{worst_abs:e} absolute");
    assert!(at_switch > 0);
    assert_eq!(smooth_sign(40.0), 1.0);
    assert_eq!(smooth_sign(f64::INFINITY), 1.0);
    assert_eq!(smooth_sign(f64::NEG_INFINITY), -1.0);
    assert_eq!(smooth_sign(0.0), 0.0);
    assert!(smooth_sign(f64::NAN).is_nan());
    // The friction torque uses it: viscous plus Coulomb, saturating at F.
    let t = friction_torque(2.0, 10.0, 1.0);
    assert!((t - (2.0 + 10.0 * (1.0 / COULOMB_SPEED).tanh())).abs() < 1e-13);
}

//! Root location by regula falsi with the Illinois modification, shared by the event location
//! on the full state and the local correction.

/// The root of `g` in `[lo, hi]` with `g(lo) > 0 ≥ g(hi)` by regula falsi with the Illinois
/// modification (the retained end's value halved when the same end is kept twice in a row):
/// at most 60 iterations, stopping when the bracket is at most `tol` wide or `g(hi) = 0`.
/// `lo = (t, g)`, `hi = (t, g, tag)`; `g(t)` returns its value and a tag (e.g. the branch
/// there). Returns the final upper end (where `g ≤ 0`) and its tag.
#[inline(always)]
pub(super) fn illinois<T>(
    (mut lo, mut glo): (f64, f64),
    (mut hi, mut ghi, mut thi): (f64, f64, T),
    tol: f64,
    mut g: impl FnMut(f64) -> (f64, T),
) -> (f64, T) {
    let mut side = 0i8;
    for _ in 0..60 {
        if hi - lo <= tol || ghi == 0.0 {
            break;
        }
        let mut t = hi - ghi * (hi - lo) / (ghi - glo);
        if !(t > lo && t < hi) {
            t = 0.5 * (lo + hi);
        }
        let (gt, tag) = g(t);
        if gt > 0.0 {
            (lo, glo) = (t, gt);
            if side == -1 {
                ghi *= 0.5;
            }
            side = -1;
        } else {
            (hi, ghi, thi) = (t, gt, tag);
            if side == 1 {
                glo *= 0.5;
            }
            side = 1;
        }
    }
    (hi, thi)
}

#[cfg(test)]
mod tests {
    use super::illinois;

    #[test]
    fn illinois_brackets_the_root_from_above_to_the_tolerance() {
        // cos on [0, 2]: root π/2; the tag counts the evaluations on the upper side
        let half_pi = std::f64::consts::FRAC_PI_2;
        let mut calls = 0;
        let (t, tag) = illinois((0.0, 1.0), (2.0, 2f64.cos(), 0), 1e-12, |t| {
            calls += 1;
            (t.cos(), calls)
        });
        assert!(t >= half_pi && t - half_pi < 1e-9, "{t}");
        assert!(t.cos() <= 0.0);
        assert!(tag > 0 && calls < 60, "{tag} {calls}");
        // a linear function is found at the first secant
        let (t, _) = illinois((0.0, 0.3), (1.0, -0.7, ()), 1e-9, |t| (0.3 - t, ()));
        assert!((t - 0.3).abs() < 1e-15, "{t}");
        // nothing to do when the bracket is already within the tolerance
        let (t, tag) = illinois((0.0, 1.0), (1e-6, -1.0, 'h'), 1e-5, |_| (0.0, 'x'));
        assert_eq!((t, tag), (1e-6, 'h'));
    }
}

//! Tick labels. A linear axis gets as many decimals as its tick step needs, so ticks 0, 10, 20
//! read "10", not "10.0"; a log axis gets a tick at every decade, labelled as a power of ten
//! with Unicode superscripts ("10⁻³"; DejaVu Sans, the embedded font, has the glyphs).

use std::ops::Range;

use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;

/// More decimals than this and the step is no round number: plotters' own format is used.
const MAX_DECIMALS: usize = 8;
/// Beyond this many decades a log axis labels every k-th one (always the bottom one): a
/// 700 px axis has room for about two dozen labels.
const MAX_DECADE_LABELS: usize = 24;

/// Labels of a linear axis over `range` with `n_labels` ticks, as plotters places them.
#[derive(Debug, Clone, Copy)]
pub struct LinearLabels {
    /// Decimals every tick needs, or `None` when no count up to [`MAX_DECIMALS`] does.
    decimals: Option<usize>,
    /// Ticks this close to zero are printed as zero (no "-0.0" from a rounding error).
    zero_tolerance: f64,
}

impl LinearLabels {
    /// The labels for `range` with (at most) `n_labels` ticks, the hint plotters gets.
    pub fn new(range: &Range<f64>, n_labels: usize) -> Self {
        let ticks = RangedCoordf64::from(range.clone()).key_points(n_labels);
        Self {
            decimals: (0..=MAX_DECIMALS).find(|&d| ticks.iter().all(|&t| has_decimals(t, d))),
            zero_tolerance: 1e-9 * (range.end - range.start).abs(),
        }
    }

    /// The text of the tick at `value`.
    pub fn format(&self, value: f64) -> String {
        let value = if value.abs() <= self.zero_tolerance {
            0.0
        } else {
            value
        };
        match self.decimals {
            Some(decimals) => format!("{value:.decimals$}"),
            None => RangedCoordf64::format(&value),
        }
    }
}

/// `value` is written exactly (to a part in a million) with `decimals` decimals.
fn has_decimals(value: f64, decimals: usize) -> bool {
    let scaled = value * 10f64.powi(i32::try_from(decimals).unwrap_or(0));
    (scaled - scaled.round()).abs() <= 1e-6 * scaled.abs().max(1.0)
}

/// `value` as a power of ten, "10⁻³", when it is one; otherwise its shortest decimal form.
pub fn power_of_ten(value: f64) -> String {
    if value > 0.0 && value.is_finite() {
        let exponent = value.log10().round();
        if (value.log10() - exponent).abs() < 1e-9 {
            return format!("10{}", superscript(exponent as i64));
        }
    }
    format!("{value}")
}

/// `exponent` in Unicode superscript digits, with a superscript minus.
fn superscript(exponent: i64) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let digits = exponent.unsigned_abs().to_string();
    let sign = (exponent < 0).then_some('⁻');
    sign.into_iter()
        .chain(digits.bytes().map(|b| DIGITS[usize::from(b - b'0')]))
        .collect()
}

/// Whole decades `10^a..10^b` of a log axis whose range is already snapped to decades: every
/// one of them (every k-th, starting at the bottom, beyond `MAX_DECADE_LABELS`).
pub fn decades(range: &Range<f64>) -> Vec<f64> {
    let (lo, hi) = exponents(range);
    let count = usize::try_from(hi - lo + 1).unwrap_or(1);
    let step = count.div_ceil(MAX_DECADE_LABELS).max(1);
    (lo..=hi).step_by(step).map(decade).collect()
}

/// The faint lines between decades (2..9 times each), when there are few enough decades for
/// them to be told apart; none otherwise.
pub fn minor_points(range: &Range<f64>) -> Vec<f64> {
    let (lo, hi) = exponents(range);
    if hi - lo > 6 {
        return Vec::new();
    }
    (lo..hi)
        .flat_map(|e| (2..=9).map(move |k| f64::from(k) * decade(e)))
        .collect()
}

/// The exponents of a range's ends, rounded (the range is snapped to decades).
fn exponents(range: &Range<f64>) -> (i32, i32) {
    let exponent = |v: f64| {
        let e = v.log10().round();
        if e.is_finite() {
            e.clamp(-400.0, 400.0) as i32
        } else {
            0
        }
    };
    let (lo, hi) = (exponent(range.start), exponent(range.end));
    (lo.min(hi), lo.max(hi))
}

fn decade(exponent: i32) -> f64 {
    10f64.powi(exponent)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_ticks_have_no_decimals_and_fractional_ones_all_the_same() {
        let ticks = LinearLabels::new(&(0.0..100.0), 10);
        assert_eq!(ticks.format(10.0), "10");
        assert_eq!(ticks.format(-1e-15), "0");
        let halves = LinearLabels::new(&(0.0..2.0), 6);
        assert_eq!(halves.format(1.0), "1.0");
        assert_eq!(halves.format(0.5), "0.5");
        let quarters = LinearLabels::new(&(0.0..1.0), 6);
        assert_eq!(quarters.format(0.2), "0.2");
    }

    #[test]
    fn powers_of_ten_read_as_superscripts() {
        assert_eq!(power_of_ten(1e-3), "10⁻³");
        assert_eq!(power_of_ten(1.0), "10⁰");
        assert_eq!(power_of_ten(1e12), "10¹²");
        assert_eq!(power_of_ten(2.5), "2.5");
    }

    #[test]
    fn every_decade_is_a_tick_including_the_bottom_one() {
        let ticks = decades(&(1e-12..10.0));
        assert_eq!(ticks.len(), 14);
        assert_eq!(power_of_ten(ticks[0]), "10⁻¹²");
        assert_eq!(power_of_ten(ticks[13]), "10¹");
        // An absurd span labels every k-th decade, still from the bottom.
        let wide = decades(&(1e-300..1e300));
        assert!(wide.len() <= MAX_DECADE_LABELS, "{}", wide.len());
        assert_eq!(power_of_ten(wide[0]), "10⁻³⁰⁰");
        assert_eq!(minor_points(&(0.1..10.0)).len(), 16);
        assert!(minor_points(&(1e-12..1.0)).is_empty());
    }

    /// The superscripts must be in the embedded font, or they would render as boxes.
    #[test]
    fn the_embedded_font_has_the_superscript_glyphs() {
        use ab_glyph::Font;
        let font = ab_glyph::FontRef::try_from_slice(dejavu::sans::regular()).expect("font");
        for c in "⁰¹²³⁴⁵⁶⁷⁸⁹⁻–".chars() {
            assert_ne!(font.glyph_id(c).0, 0, "{c} is missing from DejaVu Sans");
        }
    }
}

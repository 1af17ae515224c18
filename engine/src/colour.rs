//! Colours shared by every view (the recording, the panel): the viridis map, the
//! colour of references, and how a field's values map onto the map
//! ([`Colouring`]: linear, log10 for errors and condition numbers, 0–1 for flags).

use crate::fields::{Field, Scale};

/// Viridis (van der Walt & Smith's perceptually uniform map) sampled at nine evenly
/// spaced points, sRGB; [`viridis`] interpolates linearly between them.
pub const VIRIDIS: [[u8; 3]; 9] = [
    [0x44, 0x01, 0x54],
    [0x47, 0x2c, 0x7a],
    [0x3b, 0x51, 0x8b],
    [0x2c, 0x71, 0x8e],
    [0x21, 0x90, 0x8d],
    [0x27, 0xad, 0x81],
    [0x5c, 0xc8, 0x63],
    [0xaa, 0xdc, 0x32],
    [0xfd, 0xe7, 0x25],
];

/// The colour of non-finite values (and of the walls).
pub const GREY: [u8; 3] = [0x8c, 0x8c, 0x8c];

/// Colours of the schemes in the 1D study's plots (colour-blind-safe, Okabe & Ito).
pub const SCHEME_COLOURS: [[u8; 3]; 8] = [
    [0xe6, 0x9f, 0x00],
    [0x56, 0xb4, 0xe9],
    [0x00, 0x9e, 0x73],
    [0xd5, 0x5e, 0x00],
    [0xcc, 0x79, 0xa7],
    [0x00, 0x72, 0xb2],
    [0xf0, 0xe4, 0x42],
    [0x99, 0x99, 0x99],
];

/// A scheme's own colour (its place in [`crate::scheme::Scheme::ALL`]), the same in every
/// figure that colours by scheme.
pub fn scheme_colour(scheme: crate::scheme::Scheme) -> [u8; 3] {
    let k = crate::scheme::Scheme::ALL
        .iter()
        .position(|s| *s == scheme)
        .unwrap_or(0);
    SCHEME_COLOURS[k % SCHEME_COLOURS.len()]
}

/// log10 of where a logarithmic field's automatic colour range starts (round-off).
pub const LOG_FLOOR: f64 = -16.0;

/// What a logarithmic field's 0 is taken as (its log10 is [`ZERO_MAPPED`]).
const ZERO: f64 = 1e-300;
/// log10 of [`ZERO`].
const ZERO_MAPPED: f64 = -300.0;

/// The colour of reference data (experiment, theory): it stands out on a dark
/// background.
pub const REFERENCE: [u8; 3] = [0xf0, 0xa0, 0x30];

/// The viridis-like colour of t ∈ [0, 1] (clamped; NaN is grey): dark blue → green →
/// yellow, lightness increasing monotonically so that the map reads the same in greyscale.
pub fn viridis(t: f64) -> [u8; 3] {
    if t.is_nan() {
        return GREY;
    }
    let s = t.clamp(0.0, 1.0) * (VIRIDIS.len() - 1) as f64;
    let k = (s.floor() as usize).min(VIRIDIS.len() - 2);
    let w = s - k as f64;
    let (a, b) = (VIRIDIS[k], VIRIDIS[k + 1]);
    std::array::from_fn(|c| (a[c] as f64 + w * (b[c] as f64 - a[c] as f64)).round() as u8)
}

/// The range [min, max] of the finite values (None if there are none); a flat range is
/// widened so the map stays defined.
pub fn finite_range(values: &[f64]) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return None;
    }
    if hi - lo <= f64::EPSILON * lo.abs().max(1.0) {
        let pad = 0.5 * lo.abs().max(1.0) * 1e-6;
        return Some((lo - pad, hi + pad));
    }
    Some((lo, hi))
}

/// How the particles are coloured: by which field, over which range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Colouring {
    /// The field.
    pub by: Field,
    /// Fixed ends of the map, in the field's own units (log10 is applied for the
    /// logarithmic fields); `None`: each frame's finite min and max.
    pub range: Option<(f64, f64)>,
}

impl Default for Colouring {
    fn default() -> Self {
        Colouring {
            by: Field::Pressure,
            range: None,
        }
    }
}

impl Colouring {
    /// The values mapped onto the colours: log10 for the logarithmic fields (errors and
    /// condition numbers span decades), as they are otherwise.
    pub fn mapped(&self, values: &[f64]) -> Vec<f64> {
        match self.by.info().scale {
            // NaN stays NaN (grey); 0 is taken as ZERO
            Scale::Log => values
                .iter()
                .map(|&x| if x.is_nan() { x } else { x.max(ZERO).log10() })
                .collect(),
            Scale::Linear | Scale::Flag => values.to_vec(),
        }
    }

    /// The ends of the map for these mapped values: the fixed range (log10 of it for a
    /// logarithmic field), 0–1 for a flag, else their finite min and max (None if no
    /// value is finite); a logarithmic field's automatic range starts at 1e-16
    /// (round-off).
    pub fn ends(&self, mapped: &[f64]) -> Option<(f64, f64)> {
        let scale = self.by.info().scale;
        match (self.range, scale) {
            (Some((lo, hi)), Scale::Log) => Some((lo.max(ZERO).log10(), hi.max(ZERO).log10())),
            (Some(r), _) => Some(r),
            (None, Scale::Flag) => Some((0.0, 1.0)),
            // a logarithmic field's automatic range spans its non-zero values, from at
            // least round-off (1e-16, about f64's epsilon) and over at least a decade. An
            // exact 0 (a consistency error of an exact scheme, a wall pressure that is its
            // exact value; taken as 1e-300) is drawn at the map's bottom and does not set
            // it: it would stretch the map over 285 decades and show every error that
            // matters in one colour
            (None, Scale::Log) => {
                let (lo, hi) = mapped
                    .iter()
                    .filter(|v| v.is_finite() && **v > ZERO_MAPPED)
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                        (lo.min(v), hi.max(v))
                    });
                (lo <= hi).then(|| {
                    let lo = lo.max(LOG_FLOOR);
                    (lo.min(hi - 1.0), hi)
                })
            }
            (None, _) => finite_range(mapped),
        }
    }

    /// The colour of every value (grey where not finite), and the ends used.
    pub fn colours(&self, values: &[f64]) -> (Vec<[u8; 3]>, Option<(f64, f64)>) {
        let mapped = self.mapped(values);
        let ends = self.ends(&mapped);
        (paint(&mapped, ends), ends)
    }

    /// The colour of every value on a map whose ends another set of values chose (the
    /// walls on the fluid's map: one colour bar for both).
    pub fn colours_on(&self, values: &[f64], ends: Option<(f64, f64)>) -> Vec<[u8; 3]> {
        paint(&self.mapped(values), ends)
    }

    /// The unit of the colour bar ("log10" for the logarithmic fields).
    pub fn unit(&self) -> &'static str {
        match self.by.info().scale {
            Scale::Log => "log10",
            _ => self.by.info().unit,
        }
    }
}

/// Mapped values' colours between the ends (grey where not finite).
fn paint(mapped: &[f64], ends: Option<(f64, f64)>) -> Vec<[u8; 3]> {
    let (lo, hi) = ends.unwrap_or((0.0, 1.0));
    let span = if hi > lo { hi - lo } else { 1.0 };
    mapped
        .iter()
        .map(|&v| {
            if v.is_finite() {
                viridis((v - lo) / span)
            } else {
                GREY
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_runs_dark_to_light_and_greys_nan() {
        assert_eq!(viridis(0.0), VIRIDIS[0]);
        assert_eq!(viridis(1.0), VIRIDIS[8]);
        assert_eq!(viridis(-3.0), VIRIDIS[0]);
        assert_eq!(viridis(7.0), VIRIDIS[8]);
        assert_eq!(viridis(0.5), VIRIDIS[4]);
        assert_eq!(viridis(f64::NAN), GREY);
        // lightness (Rec. 709 luma) increases monotonically
        let luma = |c: [u8; 3]| 0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64;
        let mut prev = -1.0;
        for k in 0..=100 {
            let l = luma(viridis(k as f64 / 100.0));
            assert!(l >= prev, "luma falls at {k}: {l} < {prev}");
            prev = l;
        }
    }

    #[test]
    fn range_ignores_non_finite_and_widens_flat_data() {
        assert_eq!(
            finite_range(&[2.0, f64::NAN, -1.0, f64::INFINITY]),
            Some((-1.0, 2.0))
        );
        assert_eq!(finite_range(&[f64::NAN]), None);
        let (lo, hi) = finite_range(&[5.0, 5.0]).unwrap();
        assert!(lo < 5.0 && hi > 5.0);
    }

    #[test]
    fn errors_are_coloured_by_their_decade_and_flags_by_zero_and_one() {
        let c = Colouring {
            by: Field::FirstError,
            range: None,
        };
        let (col, ends) = c.colours(&[1e-12, 1e-6, 1.0, f64::NAN]);
        assert_eq!(ends, Some((-12.0, 0.0)));
        assert_eq!(
            (col[0], col[1], col[2], col[3]),
            (VIRIDIS[0], VIRIDIS[4], VIRIDIS[8], GREY)
        );
        let f = Colouring {
            by: Field::FreeSurface,
            range: None,
        };
        assert_eq!(f.colours(&[1.0, 1.0]).1, Some((0.0, 1.0)));
        let fixed = Colouring {
            by: Field::Condition,
            range: Some((1.0, 1e4)),
        };
        assert_eq!(fixed.colours(&[100.0]).0[0], VIRIDIS[4]);
    }

    #[test]
    fn an_exact_zero_does_not_stretch_a_log_map_past_round_off() {
        let c = Colouring {
            by: Field::FirstError,
            range: None,
        };
        // an exact scheme's 0 beside a surface error of 1e-2: the map spans 1e-16 to 1e-2
        let (col, ends) = c.colours(&[0.0, 1e-16, 1e-9, 1e-2]);
        assert_eq!(ends, Some((-16.0, -2.0)));
        assert_eq!(
            (col[0], col[1], col[2], col[3]),
            (VIRIDIS[0], VIRIDIS[0], VIRIDIS[4], VIRIDIS[8])
        );
        // every error at round-off or below: one decade below the largest
        assert_eq!(c.colours(&[0.0, 1e-17]).1, Some((-18.0, -17.0)));
        // errors far above round-off beside an exact 0: the map spans the errors, the 0
        // at its bottom
        let (col, ends) = c.colours(&[0.0, 1e-3, 1e-1]);
        assert_eq!(ends, Some((-3.0, -1.0)));
        assert_eq!(
            (col[0], col[1], col[2]),
            (VIRIDIS[0], VIRIDIS[0], VIRIDIS[8])
        );
    }
}

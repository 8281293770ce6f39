//! Rendered frames and their display: the output buffers (linear RGB, the
//! primary ray's distance and traversal counts per pixel), totals of the
//! paper's §III operation counts, the sRGB encoding, and the heatmap ramp
//! for the traversal-cost views.
//!
//! Invariants of a [`Frame`] made by `render`: every per-pixel buffer holds
//! `width * height` entries, row by row from the top; `rgb` is linear, meant
//! to be shown through [`to_srgb8`] (the false-colour views are stored so
//! that this gives back their intended display colours exactly).

use std::fmt;
use std::str::FromStr;
use std::sync::OnceLock;

use rayon::prelude::*;

/// What a frame shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Aov {
    /// Whitted-style shading.
    #[default]
    Shaded,
    /// The shading normal, mapped from [-1, 1] to display [0, 1] per axis.
    Normal,
    /// Distance to the primary hit: near white, far dark grey, miss black.
    Depth,
    /// Heatmap of the voxels each primary ray stepped through (next-cell
    /// calculations, the paper's eq. 6).
    Steps,
    /// Heatmap of each primary ray's intersection tests: initial tests plus
    /// checks answered by the ray signature (eqs. 7a, 7b, 8).
    Tests,
}

impl Aov {
    /// Every AOV, in menu order.
    pub const ALL: [Aov; 5] = [Aov::Shaded, Aov::Normal, Aov::Depth, Aov::Steps, Aov::Tests];

    /// The lower-case name (`shaded`, `normal`, `depth`, `steps`, `tests`),
    /// as [`FromStr`] reads it.
    pub fn name(self) -> &'static str {
        match self {
            Aov::Shaded => "shaded",
            Aov::Normal => "normal",
            Aov::Depth => "depth",
            Aov::Steps => "steps",
            Aov::Tests => "tests",
        }
    }

    /// Whether this AOV is a heatmap of a traversal counter.
    pub fn is_heatmap(self) -> bool {
        matches!(self, Aov::Steps | Aov::Tests)
    }
}

impl fmt::Display for Aov {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An AOV name that is not one of [`Aov::ALL`]'s.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownAov(pub String);

impl fmt::Display for UnknownAov {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "unknown AOV \"{}\" (expected shaded, normal, depth, steps or tests)",
            self.0
        )
    }
}

impl std::error::Error for UnknownAov {}

impl FromStr for Aov {
    type Err = UnknownAov;

    fn from_str(s: &str) -> Result<Aov, UnknownAov> {
        Aov::ALL
            .into_iter()
            .find(|a| a.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| UnknownAov(s.to_owned()))
    }
}

/// Totals over a frame. Rays actually traced are counted, so with
/// `downscale` k one primary ray stands for a k × k block.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Totals {
    /// Every ray traced: primary, shadow, reflected and refracted.
    pub rays: u64,
    /// Primary (camera) rays.
    pub primary_rays: u64,
    /// Voxels stepped by the primary rays (next-cell calculations).
    pub voxels_stepped: u64,
    /// Intersection tests of the primary rays: initial tests plus repeated
    /// checks answered by the ray signature.
    pub intersection_tests: u64,
    /// The primary rays whose steps and tests were counted (traced alone):
    /// all of them without packets or in a heatmap AOV, none with packets
    /// ([`crate::RenderSettings::packets`]). Per-ray figures are
    /// `voxels_stepped / counted_rays`.
    pub counted_rays: u64,
}

/// A rendered frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// What `rgb` shows.
    pub aov: Aov,
    /// Linear RGB per pixel, row by row from the top; see [`to_srgb8`].
    pub rgb: Vec<[f32; 3]>,
    /// Distance from the eye to the primary hit, `+inf` for a miss.
    pub depth: Vec<f32>,
    /// Voxels the primary ray stepped through.
    pub steps: Vec<u32>,
    /// Intersection tests of the primary ray (initial + repeated).
    pub tests: Vec<u32>,
    /// For the heatmap AOVs, the counter value shown at the top of the ramp
    /// (the frame's maximum), for a legend; 0 otherwise.
    pub heat_max: u32,
    /// Totals over the frame.
    pub totals: Totals,
}

/// The heatmap ramp (an approximation of matplotlib's "inferno": dark
/// purple through red and orange to pale yellow, perceptually ordered and
/// readable in grey), as sRGB stops at equal spacing.
const HEAT_STOPS: [[u8; 3]; 6] = [
    [0, 0, 4],
    [66, 10, 104],
    [147, 38, 103],
    [221, 81, 58],
    [252, 165, 10],
    [252, 255, 164],
];

/// The display colour (sRGB) of the heatmap at `t` in [0, 1] (clamped; NaN
/// is 0): for drawing a legend next to a steps or tests frame, whose top
/// stands for [`Frame::heat_max`].
pub fn heat_colour(t: f32) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (HEAT_STOPS.len() - 1) as f32;
    let i = (x as usize).min(HEAT_STOPS.len() - 2);
    let f = x - i as f32;
    let (a, b) = (HEAT_STOPS[i], HEAT_STOPS[i + 1]);
    core::array::from_fn(|c| {
        let v = f32::from(a[c]) + (f32::from(b[c]) - f32::from(a[c])) * f;
        v.round().clamp(0.0, 255.0) as u8
    })
}

/// The sRGB transfer function's inverse: display value in [0, 1] to linear.
pub(crate) fn srgb_to_linear(v: f32) -> f32 {
    let v = f64::from(v.clamp(0.0, 1.0));
    let linear = if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    };
    linear as f32
}

/// Linear value of an sRGB byte.
pub(crate) fn srgb8_to_linear(b: u8) -> f32 {
    srgb_to_linear(f32::from(b) / 255.0)
}

/// Bins of the first guess in [`linear_to_srgb8`]: with 4096 bins even the
/// steepest part of the curve (slope 12.92 · 255 per unit near black) spans
/// under one byte per bin, so the exact answer is at most one step away.
const ENCODE_BINS: usize = 4096;

/// Tables for exact sRGB encoding without a `powf` per channel.
struct Encoder {
    /// `thresholds[b]` is the smallest linear value that encodes to byte
    /// `b` or more (the linear value of display level b − ½); `[0]` unused.
    thresholds: [f32; 256],
    /// The byte of linear value `i / ENCODE_BINS`.
    start: Vec<u8>,
}

fn encoder() -> &'static Encoder {
    static ENCODER: OnceLock<Encoder> = OnceLock::new();
    ENCODER.get_or_init(|| {
        let mut thresholds = [f32::NEG_INFINITY; 256];
        for (b, t) in thresholds.iter_mut().enumerate().skip(1) {
            *t = srgb_to_linear((b as f32 - 0.5) / 255.0);
        }
        let start = (0..=ENCODE_BINS)
            .map(|i| {
                let c = i as f32 / ENCODE_BINS as f32;
                thresholds[1..].iter().take_while(|&&t| t <= c).count() as u8
            })
            .collect();
        Encoder { thresholds, start }
    })
}

/// A linear value as an sRGB byte, rounded to the nearest display level
/// (values outside [0, 1] are clamped, NaN is 0).
#[inline]
pub fn linear_to_srgb8(c: f32) -> u8 {
    let e = encoder();
    let c = if c.is_nan() { 0.0 } else { c.clamp(0.0, 1.0) };
    let mut b = e.start[(c * ENCODE_BINS as f32) as usize];
    while b < 255 && c >= e.thresholds[usize::from(b) + 1] {
        b += 1;
    }
    b
}

/// The frame as 8-bit sRGB, 3 bytes per pixel, row by row from the top.
pub fn to_srgb8(frame: &Frame) -> Vec<u8> {
    /// Pixels per parallel work item.
    const CHUNK: usize = 4096;
    let mut out = vec![0u8; frame.rgb.len() * 3];
    out.par_chunks_mut(CHUNK * 3)
        .zip(frame.rgb.par_chunks(CHUNK))
        .for_each(|(bytes, pixels)| {
            for (b, p) in bytes.chunks_exact_mut(3).zip(pixels) {
                for c in 0..3 {
                    b[c] = linear_to_srgb8(p[c]);
                }
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sRGB encoding straight from its definition, in f64.
    fn reference(c: f32) -> u8 {
        let c = f64::from(c).clamp(0.0, 1.0);
        let v = if c <= 0.0031308 {
            12.92 * c
        } else {
            1.055 * c.powf(1.0 / 2.4) - 0.055
        };
        (v * 255.0).round() as u8
    }

    #[test]
    fn encoding_matches_the_definition() {
        for i in 0..=100_000 {
            let c = i as f32 / 100_000.0;
            assert_eq!(linear_to_srgb8(c), reference(c), "{c}");
        }
        assert_eq!(linear_to_srgb8(-1.0), 0);
        assert_eq!(linear_to_srgb8(7.0), 255);
        assert_eq!(linear_to_srgb8(f32::NAN), 0);
        assert_eq!(linear_to_srgb8(f32::INFINITY), 255);
    }

    #[test]
    fn bytes_survive_decoding_and_encoding() {
        for b in 0..=255u8 {
            assert_eq!(linear_to_srgb8(srgb8_to_linear(b)), b);
        }
    }

    #[test]
    fn heat_ramp_ends_and_brightens() {
        assert_eq!(heat_colour(0.0), HEAT_STOPS[0]);
        assert_eq!(heat_colour(1.0), HEAT_STOPS[5]);
        assert_eq!(heat_colour(2.0), HEAT_STOPS[5]);
        assert_eq!(heat_colour(f32::NAN), HEAT_STOPS[0]);
        assert_eq!(heat_colour(0.2), HEAT_STOPS[1]);
        let luma = |c: [u8; 3]| {
            0.2126 * f32::from(c[0]) + 0.7152 * f32::from(c[1]) + 0.0722 * f32::from(c[2])
        };
        let mut last = -1.0;
        for i in 0..=50 {
            let l = luma(heat_colour(i as f32 / 50.0));
            assert!(l > last, "the ramp brightens monotonically");
            last = l;
        }
    }

    #[test]
    fn aov_names_round_trip() {
        for aov in Aov::ALL {
            assert_eq!(aov.name().parse::<Aov>(), Ok(aov));
            assert_eq!(aov.to_string(), aov.name());
        }
        assert_eq!("Steps".parse::<Aov>(), Ok(Aov::Steps));
        assert!("albedo".parse::<Aov>().is_err());
    }

    #[test]
    fn to_srgb8_is_row_major_rgb() {
        let frame = Frame {
            width: 2,
            height: 1,
            aov: Aov::Shaded,
            rgb: vec![[1.0, 0.0, 0.5], [0.0, 0.2, 2.0]],
            depth: vec![f32::INFINITY; 2],
            steps: vec![0; 2],
            tests: vec![0; 2],
            heat_max: 0,
            totals: Totals::default(),
        };
        assert_eq!(
            to_srgb8(&frame),
            vec![255, 0, reference(0.5), 0, reference(0.2), 255]
        );
        assert_eq!(reference(0.5), 188);
    }
}

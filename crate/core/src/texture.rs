//! Procedural bark and leaf textures, encoded as PNG for the .glb (DESIGN §7).
//!
//! Bark follows the bark function of the Eurographics 2002 tutorial "Modeling and
//! Rendering of Synthetic Plants" (Deussen & Lintermann, the Oppenheimer section):
//! `bark(x, y) = sawteeth(N · (x + R · noise(x, y)))` with a noise periodic in `x` and
//! `y`, here fractal value noise on a wrapping integer lattice, so the texture tiles
//! (the exporter's bark sampler repeats). `x` runs around the branch, so the teeth are
//! furrows along it. The height field gives the base colour (dark in the furrows) and,
//! by central differences, a tangent-space normal map (+X right, +Y up in the image,
//! glTF 2.0 §3.9.3).
//!
//! The leaf texture is RGBA: an ovate blade with a petiole whose alpha is the
//! silhouette (1-pixel ramp, meant for alpha-mask mode with cutoff 0.5), a midrib and
//! pinnate lateral veins. Colour outside the silhouette is the blade colour so that
//! filtering does not darken the edge.
//!
//! Everything is integer hashing and `libm` arithmetic: the bytes are the same on every
//! platform. [`Textures::generate`] makes all three PNGs; call it once and reuse it
//! (`export::to_glb_with_textures`).

use crate::error::ExportError;

/// Bark texture side, pixels (tiles in both directions).
pub const BARK_SIZE: u32 = 256;
/// Leaf texture width, pixels.
pub const LEAF_WIDTH: u32 = 128;
/// Leaf texture height, pixels (tip at the top row, petiole at the bottom).
pub const LEAF_HEIGHT: u32 = 256;

/// Furrows around the branch per texture tile (`N` in the bark function).
const BARK_TEETH: f32 = 7.0;
/// Noise amplitude (`R` in the bark function).
const BARK_NOISE: f32 = 0.07;

/// The encoded textures of one export.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Textures {
    /// Bark base colour, RGB PNG, [`BARK_SIZE`]².
    pub bark_color: Vec<u8>,
    /// Bark tangent-space normal map, RGB PNG, [`BARK_SIZE`]².
    pub bark_normal: Vec<u8>,
    /// Leaf base colour with the silhouette in alpha, RGBA PNG, [`LEAF_WIDTH`]×[`LEAF_HEIGHT`].
    pub leaf_color: Vec<u8>,
}

impl Textures {
    /// Generates and encodes all textures (deterministic).
    pub fn generate() -> Result<Self, ExportError> {
        let h = bark_height();
        Ok(Self {
            bark_color: encode_png(&bark_rgb(&h), BARK_SIZE, BARK_SIZE, png::ColorType::Rgb)?,
            bark_normal: encode_png(&bark_normals(&h), BARK_SIZE, BARK_SIZE, png::ColorType::Rgb)?,
            leaf_color: encode_png(&leaf_rgba(), LEAF_WIDTH, LEAF_HEIGHT, png::ColorType::Rgba)?,
        })
    }
}

/// Encodes 8-bit pixels as PNG.
pub fn encode_png(
    pixels: &[u8],
    width: u32,
    height: u32,
    color: png::ColorType,
) -> Result<Vec<u8>, ExportError> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, width, height);
    enc.set_color(color);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().map_err(|e| ExportError::Png(e.to_string()))?;
    writer.write_image_data(pixels).map_err(|e| ExportError::Png(e.to_string()))?;
    writer.finish().map_err(|e| ExportError::Png(e.to_string()))?;
    Ok(out)
}

/// A hash of a lattice point to `[0, 1)`.
fn hash(x: i32, y: i32, salt: u32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343)
        ^ (y as u32).wrapping_mul(0xd816_3841)
        ^ salt.wrapping_mul(0xcb1a_b31f);
    h ^= h >> 15;
    h = h.wrapping_mul(0x2c1b_3c6d);
    h ^= h >> 12;
    h = h.wrapping_mul(0x297a_2d39);
    h ^= h >> 15;
    (h >> 8) as f32 / (1u32 << 24) as f32
}

/// Value noise at `(x, y)` on a lattice of `period` cells per unit, wrapping every unit.
fn periodic_noise(x: f32, y: f32, period: i32, salt: u32) -> f32 {
    let (fx, fy) = (x * period as f32, y * period as f32);
    let (ix, iy) = (libm::floorf(fx), libm::floorf(fy));
    let (tx, ty) = (fx - ix, fy - iy);
    let (sx, sy) = (tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty));
    let (ix, iy) = (ix as i32, iy as i32);
    let w = |v: i32| v.rem_euclid(period);
    let a = hash(w(ix), w(iy), salt);
    let b = hash(w(ix + 1), w(iy), salt);
    let c = hash(w(ix), w(iy + 1), salt);
    let d = hash(w(ix + 1), w(iy + 1), salt);
    let top = a + (b - a) * sx;
    let bottom = c + (d - c) * sx;
    top + (bottom - top) * sy
}

/// Fractal (Brownian) sum of four octaves of periodic noise, in about `[-0.5, 0.5]`.
fn fbm(x: f32, y: f32, base: i32, salt: u32) -> f32 {
    let (mut sum, mut amp, mut norm) = (0.0, 1.0, 0.0);
    for o in 0..4 {
        sum += amp * periodic_noise(x, y, base << o, salt + o as u32);
        norm += amp;
        amp *= 0.5;
    }
    sum / norm - 0.5
}

/// The bark height field in `[0, 1]`, row-major, [`BARK_SIZE`]².
pub fn bark_height() -> Vec<f32> {
    let n = BARK_SIZE as usize;
    let mut h = Vec::with_capacity(n * n);
    for row in 0..n {
        for col in 0..n {
            let (x, y) = (col as f32 / n as f32, row as f32 / n as f32);
            let warp = fbm(x, y, 4, 1) * 2.0;
            let saw = libm::fmodf(BARK_TEETH * (x + BARK_NOISE * warp) + 64.0, 1.0);
            // Soften the tooth into a ridge with a sharp furrow.
            let ridge = libm::powf(saw * (1.0 - saw) * 4.0, 0.6);
            let grain = fbm(x, y, 16, 7) + 0.5;
            h.push((ridge * 0.85 + grain * 0.15).clamp(0.0, 1.0));
        }
    }
    h
}

/// Bark base colour (sRGB bytes, RGB) from the height field.
fn bark_rgb(h: &[f32]) -> Vec<u8> {
    let n = BARK_SIZE as usize;
    let furrow = [0.16f32, 0.11, 0.075];
    let ridge = [0.50f32, 0.40, 0.31];
    let mut out = Vec::with_capacity(h.len() * 3);
    for (i, &v) in h.iter().enumerate() {
        let (x, y) = ((i % n) as f32 / n as f32, (i / n) as f32 / n as f32);
        let tint = 0.9 + 0.2 * (fbm(x, y, 8, 13) + 0.5);
        for k in 0..3 {
            let c = (furrow[k] + (ridge[k] - furrow[k]) * v) * tint;
            out.push((c.clamp(0.0, 1.0) * 255.0 + 0.5) as u8);
        }
    }
    out
}

/// Tangent-space normal map (RGB) from the height field by wrapped central differences.
fn bark_normals(h: &[f32]) -> Vec<u8> {
    let n = BARK_SIZE as usize;
    let at = |c: usize, r: usize| h[(r % n) * n + (c % n)];
    let strength = 3.0;
    let mut out = Vec::with_capacity(h.len() * 3);
    for r in 0..n {
        for c in 0..n {
            let dx = (at(c + 1, r) - at(c + n - 1, r)) * strength;
            // Image rows grow downwards; +Y of the normal map points up the image.
            let dy = (at(c, r + n - 1) - at(c, r + 1)) * strength;
            let (nx, ny, nz) = (-dx, -dy, 1.0f32);
            let len = libm::sqrtf(nx * nx + ny * ny + nz * nz);
            for v in [nx / len, ny / len, nz / len] {
                out.push(((v * 0.5 + 0.5).clamp(0.0, 1.0) * 255.0 + 0.5) as u8);
            }
        }
    }
    out
}

/// Half-width of the leaf silhouette (in units of half the texture width) at height
/// `y ∈ [0, 1]` from the petiole base to the tip.
pub fn leaf_half_width(y: f32) -> f32 {
    const PETIOLE: f32 = 0.12;
    if y < PETIOLE {
        0.04
    } else {
        let s = ((y - PETIOLE) / (1.0 - PETIOLE)).clamp(0.0, 1.0);
        // Ovate: widest below the middle, pointed tip.
        let blade = libm::powf(libm::sinf(std::f32::consts::PI * libm::powf(s, 0.8)), 0.9) * (1.0 - 0.2 * s);
        (0.92 * blade).max(0.04 * (1.0 - s))
    }
}

/// The leaf texture's pixels, RGBA, rows top (tip) to bottom (petiole).
pub fn leaf_rgba() -> Vec<u8> {
    let (w, h) = (LEAF_WIDTH as usize, LEAF_HEIGHT as usize);
    let blade = [0.16f32, 0.36, 0.08];
    let vein = [0.42f32, 0.55, 0.20];
    let mut out = Vec::with_capacity(w * h * 4);
    for row in 0..h {
        for col in 0..w {
            let x = ((col as f32 + 0.5) / w as f32) * 2.0 - 1.0;
            let y = 1.0 - (row as f32 + 0.5) / h as f32;
            let half = leaf_half_width(y);
            // Distance to the edge in pixels (x spans w / 2 pixels per unit).
            let edge = (half - x.abs()) * (w as f32 * 0.5);
            let alpha = (edge + 0.5).clamp(0.0, 1.0);
            let ax = x.abs();
            let midrib = (1.0 - ax / 0.035).clamp(0.0, 1.0);
            let lateral_phase = libm::fmodf(y * 9.0 - ax * 1.4 + 16.0, 1.0);
            let lateral =
                (1.0 - (lateral_phase - 0.5).abs() / 0.05).clamp(0.0, 1.0) * (ax < half * 0.9) as u8 as f32;
            let v = midrib.max(lateral * 0.6);
            let shade = 0.85 + 0.3 * (fbm(x * 0.5 + 0.5, y, 8, 21) + 0.5) * 0.5 + 0.1 * (ax / half.max(0.05));
            for k in 0..3 {
                let c = (blade[k] + (vein[k] - blade[k]) * v) * shade;
                out.push((c.clamp(0.0, 1.0) * 255.0 + 0.5) as u8);
            }
            out.push((alpha * 255.0 + 0.5) as u8);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bark_tiles_and_has_furrows() {
        let h = bark_height();
        let n = BARK_SIZE as usize;
        // Periodic noise: the left and right columns continue each other.
        let seam: f32 = (0..n).map(|r| (h[r * n] - h[r * n + n - 1]).abs()).sum::<f32>() / n as f32;
        let inner: f32 = (0..n).map(|r| (h[r * n + 100] - h[r * n + 101]).abs()).sum::<f32>() / n as f32;
        assert!(seam < inner * 4.0 + 0.05, "seam {seam} vs inner {inner}");
        let (lo, hi) = h.iter().fold((1.0f32, 0.0f32), |(a, b), &v| (a.min(v), b.max(v)));
        assert!(lo < 0.25 && hi > 0.75, "height range {lo}..{hi}");
    }

    #[test]
    fn leaf_alpha_is_a_silhouette() {
        let px = leaf_rgba();
        let (w, h) = (LEAF_WIDTH as usize, LEAF_HEIGHT as usize);
        let a = |c: usize, r: usize| px[(r * w + c) * 4 + 3];
        assert_eq!(a(0, h / 2), 0, "edge of the card is transparent");
        assert_eq!(a(w / 2, h / 2), 255, "centre of the blade is opaque");
        assert_eq!(a(w / 2, h - 2), 255, "petiole is opaque");
        assert_eq!(a(w / 4, h - 2), 0, "beside the petiole is transparent");
        let covered = px.chunks(4).filter(|p| p[3] >= 128).count() as f32 / (w * h) as f32;
        assert!((0.3..0.8).contains(&covered), "coverage {covered}");
    }

    #[test]
    fn pngs_decode_and_are_deterministic() {
        let t = Textures::generate().unwrap();
        assert_eq!(t, Textures::generate().unwrap());
        for (bytes, w, hgt) in [
            (&t.bark_color, BARK_SIZE, BARK_SIZE),
            (&t.bark_normal, BARK_SIZE, BARK_SIZE),
            (&t.leaf_color, LEAF_WIDTH, LEAF_HEIGHT),
        ] {
            let reader = png::Decoder::new(std::io::Cursor::new(bytes.as_slice())).read_info().unwrap();
            assert_eq!((reader.info().width, reader.info().height), (w, hgt));
        }
    }
}

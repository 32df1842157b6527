//! Texture images sampled bilinearly at USD `st`: channel images (paper 3.3, elasticity) as
//! one grey value, colour textures (paper 3.4) as linear-in-file RGB.
//!
//! `(0, 0)` is the bottom-left corner of the image, as USD texture coordinates are; sampling is
//! clamped to the edge. 8- and 16-bit, grey, RGB and RGBA images are read (alpha is ignored). A
//! grey value of an RGB texel is its Rec. 709 luma of the stored (encoded) values.
//!
//! What the file holds is the decoder's to say, not the file name's: its size in texels
//! ([`Texture::size`]) and whether its values are linear light ([`Texture::is_linear`]: a
//! floating-point image, EXR or float TIFF) or sRGB-encoded (8- and 16-bit integer images).

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::mesh::PAR_MIN_LEN;

/// An image with `C` channels in `[0, 1]`, row 0 at the top.
#[derive(Debug, Clone)]
pub struct Texture<const C: usize> {
    width: usize,
    height: usize,
    texels: Vec<[f32; C]>,
    /// The file stores linear values (floating point), not sRGB-encoded ones.
    linear: bool,
}

/// A single-channel image (an elasticity map).
pub type GreyImage = Texture<1>;
/// An RGB image (a colour texture).
pub type RgbImage = Texture<3>;

/// The image's values as RGB in `[0, 1]`-ish floats (as stored), and whether the file stores
/// them as floating point (linear light) rather than as integers (sRGB-encoded).
fn decode(path: &str) -> Result<(image::Rgb32FImage, bool)> {
    let texture_error = |problem: String| Error::Texture { path: path.to_owned(), problem };
    let image = image::ImageReader::open(path)
        .map_err(|e| texture_error(format!("cannot open it ({e}); check the path and permissions")))?
        .with_guessed_format()
        .map_err(|e| texture_error(format!("cannot read it ({e})")))?
        .decode()
        .map_err(|e| texture_error(format!("is not a readable image ({e}); use PNG, JPEG, TIFF or EXR")))?;
    if image.width() == 0 || image.height() == 0 {
        return Err(texture_error("has no pixels".into()));
    }
    let linear = matches!(image.color(), image::ColorType::Rgb32F | image::ColorType::Rgba32F);
    Ok((image.to_rgb32f(), linear))
}

impl GreyImage {
    /// Read an image file as grey values. Errors name the path and say what to do.
    pub fn open(path: &str) -> Result<Self> {
        let (rgb, linear) = decode(path)?;
        let texels =
            rgb.pixels().map(|p| [(0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]).clamp(0.0, 1.0)]).collect();
        Ok(Self { width: rgb.width() as usize, height: rgb.height() as usize, texels, linear })
    }

    /// An image from row-major values (row 0 at the top), for tests and callers with pixels in hand.
    pub fn from_texels(width: usize, height: usize, texels: Vec<f32>) -> Self {
        assert_eq!(texels.len(), width * height, "texel count must be width * height");
        Self { width, height, texels: texels.into_iter().map(|v| [v]).collect(), linear: false }
    }
}

impl RgbImage {
    /// Read an image file as RGB in `[0, 1]` (the stored values, not linearised).
    pub fn open(path: &str) -> Result<Self> {
        let (rgb, linear) = decode(path)?;
        let texels = rgb.pixels().map(|p| [p[0], p[1], p[2]].map(|v| v.clamp(0.0, 1.0))).collect();
        Ok(Self { width: rgb.width() as usize, height: rgb.height() as usize, texels, linear })
    }
}

impl<const C: usize> Texture<C> {
    #[inline]
    fn texel(&self, x: isize, y: isize) -> [f32; C] {
        let x = x.clamp(0, self.width as isize - 1) as usize;
        let y = y.clamp(0, self.height as isize - 1) as usize;
        self.texels[y * self.width + x]
    }

    /// Bilinear sample at texture coordinate `(s, t)`; non-finite coordinates give 0.
    pub fn sample_bilinear(&self, s: f32, t: f32) -> [f32; C] {
        if !(s.is_finite() && t.is_finite()) {
            return [0.0; C];
        }
        let x = s * self.width as f32 - 0.5;
        let y = (1.0 - t) * self.height as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as isize, y0 as isize);
        let (a, b, c, d) =
            (self.texel(x0, y0), self.texel(x0 + 1, y0), self.texel(x0, y0 + 1), self.texel(x0 + 1, y0 + 1));
        std::array::from_fn(|k| {
            let top = a[k] * (1.0 - fx) + b[k] * fx;
            let bottom = c[k] * (1.0 - fx) + d[k] * fx;
            top * (1.0 - fy) + bottom * fy
        })
    }

    /// Sample every `(s, t)` pair of `st` into `out`.
    pub fn par_sample_bilinear(&self, st: &[[f32; 2]], out: &mut [[f32; C]]) {
        out.par_iter_mut()
            .with_min_len(PAR_MIN_LEN)
            .zip(st.par_iter())
            .for_each(|(o, &[s, t])| *o = self.sample_bilinear(s, t));
    }

    /// Width and height in texels.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Whether the file stores linear values (a floating-point image), not sRGB-encoded ones.
    pub fn is_linear(&self) -> bool {
        self.linear
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_reproduces_a_linear_ramp_and_flips_t() {
        // 4 x 2 image: value = column / 3 on the top row, 1 on the bottom row.
        let img = GreyImage::from_texels(4, 2, vec![0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0, 1.0, 1.0, 1.0, 1.0]);
        // Texel centres: s = (x + 0.5) / 4; top row is t = 0.75.
        assert!((img.sample_bilinear(1.5 / 4.0, 0.75)[0] - 1.0 / 3.0).abs() < 1e-6);
        assert!((img.sample_bilinear(0.5, 0.75)[0] - 0.5).abs() < 1e-6);
        assert!((img.sample_bilinear(0.3, 0.25)[0] - 1.0).abs() < 1e-6);
        assert_eq!(img.sample_bilinear(-5.0, 0.75)[0], 0.0); // clamped to the edge texel
    }

    /// Whether values are linear is the decoder's to say: a floating-point EXR is, an 8-bit PNG
    /// is sRGB-encoded, whatever the file is called.
    #[test]
    fn the_decoder_says_the_size_and_whether_values_are_linear() {
        let folder = std::env::temp_dir().join(format!("skintouch-texture-{}", std::process::id()));
        std::fs::create_dir_all(&folder).unwrap();
        let exr = folder.join("float.png"); // an EXR under a misleading name
        image::Rgb32FImage::from_pixel(3, 2, image::Rgb([0.25, 0.5, 0.75]))
            .save_with_format(&exr, image::ImageFormat::OpenExr)
            .unwrap();
        let png = folder.join("eight.exr"); // a PNG under a misleading name
        image::RgbImage::from_pixel(5, 4, image::Rgb([64, 128, 192]))
            .save_with_format(&png, image::ImageFormat::Png)
            .unwrap();
        let float = RgbImage::open(exr.to_str().unwrap()).unwrap();
        assert_eq!((float.size(), float.is_linear()), ((3, 2), true));
        assert_eq!(float.sample_bilinear(0.5, 0.5), [0.25, 0.5, 0.75]);
        let eight = GreyImage::open(png.to_str().unwrap()).unwrap();
        assert_eq!((eight.size(), eight.is_linear()), ((5, 4), false));
        std::fs::remove_dir_all(&folder).unwrap();
    }
}

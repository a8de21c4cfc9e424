//! Images as the face pipeline sees them: 8-bit RGB, and crops of rotated rectangles resampled
//! into network input tensors the way MediaPipe's CPU `ImageToTensor` does it (OpenCV's
//! perspective warp of the rectangle's corners onto the tensor's corners, bilinear, pixel centres
//! at integer coordinates).

use std::path::Path;

/// An 8-bit RGB image.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Row-major RGB bytes.
    pub rgb: Vec<u8>,
}

/// A problem reading an image.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FrameError {
    /// The file could not be read or decoded.
    #[error("{path}: {detail}")]
    Decode {
        /// The file.
        path: String,
        /// What the decoder said.
        detail: String,
    },
    /// The image is larger than [`MAX_DECODED_BYTES`] decoded (a file's header can claim any
    /// size: 69 bytes of PNG can ask for 30 GB).
    #[error(
        "{path}: the image is {width} x {height} pixels, {} MiB decoded, more than the {} MiB \
         that myoface decodes; scale it down first",
        bytes >> 20,
        MAX_DECODED_BYTES >> 20
    )]
    TooLarge {
        /// The file.
        path: String,
        /// Width its header gives.
        width: u32,
        /// Height its header gives.
        height: u32,
        /// Bytes it takes decoded: in its own format or as 8-bit RGB, whichever is more.
        bytes: u64,
    },
    /// The image has no pixels.
    #[error("{path}: the image is empty ({width} x {height})")]
    Empty {
        /// The file.
        path: String,
        /// Width.
        width: u32,
        /// Height.
        height: u32,
    },
}

/// The most bytes an image may take decoded, in its own format or as 8-bit RGB: 512 MiB, the
/// `image` crate's default allocation limit (a 13,000 x 13,000 photo). The limit is checked
/// against the header's size before the pixels are decoded.
pub const MAX_DECODED_BYTES: u64 = 512 << 20;

fn rgb_bytes(width: u32, height: u32) -> u64 {
    u64::from(width) * u64::from(height) * 3
}

/// [`FrameError::TooLarge`] when `width` x `height` (or `decoded` bytes in the decoder's own
/// format) is over [`MAX_DECODED_BYTES`].
fn check_size(path: &Path, width: u32, height: u32, decoded: u64) -> Result<(), FrameError> {
    let bytes = rgb_bytes(width, height).max(decoded);
    if bytes > MAX_DECODED_BYTES {
        return Err(FrameError::TooLarge {
            path: path.display().to_string(),
            width,
            height,
            bytes,
        });
    }
    Ok(())
}

impl Frame {
    /// Reads JPEG, PNG, BMP, TIFF, WebP and GIF (its first frame) (grey, alpha and 16-bit images
    /// become 8-bit RGB; alpha is dropped, as OpenCV's colour read does). JPEGs are decoded by
    /// `jpeg-decoder`, whose pixels are closer to libjpeg-turbo's (see `open_jpeg`). An EXIF
    /// orientation (a phone's rotated photo) is applied, as OpenCV's `imread` applies it, so the
    /// frame is the photo as it is shown and as the MediaPipe reference reads it.
    pub fn open(path: &Path) -> Result<Self, FrameError> {
        if let Some(frame) = Self::open_jpeg(path)? {
            return Ok(frame);
        }
        let img = image::ImageReader::open(path)
            .and_then(|r| r.with_guessed_format())
            .map_err(|e| FrameError::Decode {
                path: path.display().to_string(),
                detail: e.to_string(),
            })?;
        // The `image` crate checks its allocation limit only in `decode`, not on this path
        // through the decoder (which the orientation needs), so `check_size` does.
        let decode_err = |e: image::ImageError| FrameError::Decode {
            path: path.display().to_string(),
            detail: e.to_string(),
        };
        let mut decoder = img.into_decoder().map_err(decode_err)?;
        let (width, height) = image::ImageDecoder::dimensions(&decoder);
        check_size(
            path,
            width,
            height,
            image::ImageDecoder::total_bytes(&decoder),
        )?;
        let orientation = image::ImageDecoder::orientation(&mut decoder).map_err(decode_err)?;
        let mut img = image::DynamicImage::from_decoder(decoder).map_err(decode_err)?;
        img.apply_orientation(orientation);
        Self::from_image(&img, &path.display().to_string())
    }

    /// JPEG files go through `jpeg-decoder`, whose pixels are much closer to libjpeg-turbo's
    /// (what OpenCV and so MediaPipe's reference read) than the `image` crate's decoder: on
    /// `pyfeat/multi_face.jpg` a mean difference of 0.08 against 0.18 levels. `None` when the
    /// file is not a JPEG (by its first bytes) or has a colour model this path does not take
    /// (CMYK), so the general decoder reads it.
    fn open_jpeg(path: &Path) -> Result<Option<Self>, FrameError> {
        let err = |detail: String| FrameError::Decode {
            path: path.display().to_string(),
            detail,
        };
        let bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
        if !bytes.starts_with(&[0xFF, 0xD8]) {
            return Ok(None);
        }
        let mut d = jpeg_decoder::Decoder::new(&bytes[..]);
        d.read_info().map_err(|e| err(format!("JPEG: {e}")))?;
        if let Some(info) = d.info() {
            // Decoded without an error but with its colours scrambled (ffmpeg's `ljpeg`; Pillow
            // and libjpeg 6 do not read it at all).
            if info.coding_process == jpeg_decoder::CodingProcess::Lossless {
                return Err(err(
                    "lossless JPEG is not read (its colours would come out wrong); convert it \
                     to PNG or an ordinary JPEG"
                        .into(),
                ));
            }
            // Its components, before any conversion (CMYK has four).
            let decoded = rgb_bytes(info.width.into(), info.height.into()) / 3
                * info.pixel_format.pixel_bytes() as u64;
            check_size(path, info.width.into(), info.height.into(), decoded)?;
        }
        d.set_max_decoding_buffer_size(MAX_DECODED_BYTES as usize);
        let pixels = d.decode().map_err(|e| err(format!("JPEG: {e}")))?;
        let info = d
            .info()
            .ok_or_else(|| err("JPEG without a header".into()))?;
        let (width, height) = (usize::from(info.width), usize::from(info.height));
        if width == 0 || height == 0 {
            return Err(FrameError::Empty {
                path: path.display().to_string(),
                width: u32::from(info.width),
                height: u32::from(info.height),
            });
        }
        let rgb = match info.pixel_format {
            jpeg_decoder::PixelFormat::RGB24 => pixels,
            jpeg_decoder::PixelFormat::L8 => pixels.iter().flat_map(|&v| [v, v, v]).collect(),
            jpeg_decoder::PixelFormat::L16 => pixels
                .chunks_exact(2)
                .flat_map(|b| {
                    let v = (u16::from_be_bytes([b[0], b[1]]) >> 8) as u8;
                    [v, v, v]
                })
                .collect(),
            jpeg_decoder::PixelFormat::CMYK32 => return Ok(None),
        };
        if rgb.len() != width * height * 3 {
            return Err(err("JPEG pixel count does not match its size".into()));
        }
        let frame = Self { width, height, rgb };
        let orientation = d
            .exif_data()
            .and_then(image::metadata::Orientation::from_exif_chunk);
        match orientation {
            Some(o) if o != image::metadata::Orientation::NoTransforms => {
                let buffer = image::RgbImage::from_raw(width as u32, height as u32, frame.rgb)
                    .ok_or_else(|| err("JPEG pixel count does not match its size".into()))?;
                let mut img = image::DynamicImage::ImageRgb8(buffer);
                img.apply_orientation(o);
                Ok(Some(Self::from_image(&img, &path.display().to_string())?))
            }
            _ => Ok(Some(frame)),
        }
    }

    /// From a decoded image.
    pub fn from_image(img: &image::DynamicImage, origin: &str) -> Result<Self, FrameError> {
        let rgb = img.to_rgb8();
        let (w, h) = rgb.dimensions();
        if w == 0 || h == 0 {
            return Err(FrameError::Empty {
                path: origin.to_owned(),
                width: w,
                height: h,
            });
        }
        Ok(Self {
            width: w as usize,
            height: h as usize,
            rgb: rgb.into_raw(),
        })
    }

    /// Bilinear sample of channel values at `(x, y)` (pixel centres at integers); outside the
    /// image, `border` decides. As OpenCV's `warpPerspective` on 8-bit images: the position is
    /// rounded to 1/32 pixel and the result to a whole 8-bit value.
    #[inline]
    fn sample(&self, x: f32, y: f32, border: Border) -> [f32; 3] {
        let (xq, yq) = ((x * 32.0).round(), (y * 32.0).round());
        let (x0, y0) = ((xq / 32.0).floor(), (yq / 32.0).floor());
        let (fx, fy) = ((xq - x0 * 32.0) / 32.0, (yq - y0 * 32.0) / 32.0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let mut out = [0f32; 3];
        for (dy, wy) in [(0, 1.0 - fy), (1, fy)] {
            for (dx, wx) in [(0, 1.0 - fx), (1, fx)] {
                let w = wx * wy;
                if w == 0.0 {
                    continue;
                }
                let (mut px, mut py) = (x0 + dx, y0 + dy);
                let inside =
                    px >= 0 && py >= 0 && (px as usize) < self.width && (py as usize) < self.height;
                if !inside {
                    match border {
                        Border::Zero => continue,
                        Border::Replicate => {
                            px = px.clamp(0, self.width as i64 - 1);
                            py = py.clamp(0, self.height as i64 - 1);
                        }
                    }
                }
                let i = (py as usize * self.width + px as usize) * 3;
                for (o, &p) in out.iter_mut().zip(&self.rgb[i..i + 3]) {
                    *o += w * f32::from(p);
                }
            }
        }
        out.map(f32::round)
    }

    /// The rotated rectangle `rect` (pixels) resampled to an `out_w` x `out_h` RGB tensor with
    /// values mapped from 0..255 to `range`.
    ///
    /// An empty frame crops to black (`range[0]`), whatever the border.
    ///
    /// # Panics
    ///
    /// If its `rgb` is not `width * height * 3` bytes (the fields are public;
    /// [`crate::landmarker::FaceLandmarker::detect`] checks them and returns an error).
    pub fn crop(
        &self,
        rect: &RotatedRect,
        out_w: usize,
        out_h: usize,
        border: Border,
        range: [f32; 2],
    ) -> Vec<f32> {
        assert!(
            self.width
                .checked_mul(self.height)
                .and_then(|n| n.checked_mul(3))
                == Some(self.rgb.len()),
            "crop of a frame of {} x {} pixels with {} bytes of RGB",
            self.width,
            self.height,
            self.rgb.len()
        );
        // No pixel to sample or replicate (Border::Replicate's clamp had panicked).
        if self.rgb.is_empty() {
            return vec![range[0]; out_w * out_h * 3];
        }
        let (s, c) = rect.rotation.sin_cos();
        let scale = (range[1] - range[0]) / 255.0;
        let mut out = Vec::with_capacity(out_w * out_h * 3);
        for y in 0..out_h {
            let v = (y as f32 / out_h as f32 - 0.5) * rect.height;
            for x in 0..out_w {
                let u = (x as f32 / out_w as f32 - 0.5) * rect.width;
                let sx = rect.cx + u * c - v * s;
                let sy = rect.cy + u * s + v * c;
                let px = self.sample(sx, sy, border);
                out.extend(px.iter().map(|&p| p * scale + range[0]));
            }
        }
        out
    }
}

/// What a crop reads outside the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Border {
    /// Black (pixel value 0).
    Zero,
    /// The nearest edge pixel.
    Replicate,
}

/// A rectangle rotated about its centre, in pixels; `rotation` in radians, clockwise in image
/// coordinates (y down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotatedRect {
    /// Centre x.
    pub cx: f32,
    /// Centre y.
    pub cy: f32,
    /// Width.
    pub width: f32,
    /// Height.
    pub height: f32,
    /// Rotation.
    pub rotation: f32,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An empty frame crops to black with either border (Border::Replicate had panicked on
    /// "min > max"); a frame whose bytes are not its size's is a panic that says so.
    #[test]
    fn an_empty_frame_crops_to_black() {
        let empty = Frame {
            width: 0,
            height: 0,
            rgb: Vec::new(),
        };
        let rect = RotatedRect {
            cx: 0.0,
            cy: 0.0,
            width: 4.0,
            height: 4.0,
            rotation: 0.0,
        };
        for border in [Border::Replicate, Border::Zero] {
            assert_eq!(empty.crop(&rect, 2, 2, border, [-1.0, 1.0]), vec![-1.0; 12]);
        }
        let short = Frame {
            width: 10,
            height: 10,
            rgb: vec![0; 3],
        };
        let panic = std::panic::catch_unwind(|| short.crop(&rect, 2, 2, Border::Zero, [0.0, 1.0]))
            .expect_err("a frame of 3 bytes for 100 pixels");
        let message = panic.downcast_ref::<String>().cloned().unwrap_or_default();
        assert!(message.contains("10 x 10 pixels with 3 bytes"), "{message}");
    }

    /// `jpeg` with an EXIF APP1 segment holding only the orientation tag, after the SOI marker.
    fn with_orientation(jpeg: &[u8], orientation: u16) -> Vec<u8> {
        let mut tiff = b"MM\0\x2a\0\0\0\x08\0\x01".to_vec();
        // Tag 0x0112 (orientation), type SHORT, count 1, the value, then no next IFD.
        tiff.extend([0x01, 0x12, 0, 3, 0, 0, 0, 1]);
        tiff.extend(orientation.to_be_bytes());
        tiff.extend([0, 0, 0, 0, 0, 0]);
        let mut app1 = b"Exif\0\0".to_vec();
        app1.extend(tiff);
        let mut out = jpeg[..2].to_vec();
        out.extend([0xFF, 0xE1]);
        out.extend(((app1.len() + 2) as u16).to_be_bytes());
        out.extend(app1);
        out.extend(&jpeg[2..]);
        out
    }

    fn crc32(data: &[u8]) -> u32 {
        let mut c = !0u32;
        for &b in data {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 == 1 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }

    /// A file whose header claims a huge image (PNGs and a JPEG of a few hundred bytes whose
    /// headers ask for up to 30 GB) is refused before its pixels are decoded, with the size it
    /// claims, instead of the process dying on the allocation; an image within the limit still
    /// reads. The size is the larger of the decoder's own and 8-bit RGB's: 549 MiB for a
    /// 12,000 x 12,000 RGBA PNG, which takes 411 MiB as RGB.
    #[test]
    fn an_image_too_large_to_decode_is_refused_by_its_header() {
        let dir = std::env::temp_dir().join(format!("myoface-bomb-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let small = image::RgbImage::from_pixel(16, 8, image::Rgb([200, 100, 50]));
        // `image` as a PNG whose header says `side` x `side`.
        let png_claiming = |image: image::DynamicImage, side: u32| {
            let mut png = Vec::new();
            image
                .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
                .unwrap();
            // IHDR follows the 8-byte signature: length (4), "IHDR", width, height, ..., CRC.
            assert_eq!(&png[12..16], b"IHDR");
            png[16..20].copy_from_slice(&side.to_be_bytes());
            png[20..24].copy_from_slice(&side.to_be_bytes());
            let crc = crc32(&png[12..29]);
            png[29..33].copy_from_slice(&crc.to_be_bytes());
            png
        };
        let png = png_claiming(small.clone().into(), 100_000);
        let rgba = png_claiming(
            image::DynamicImage::ImageRgba8(image::RgbaImage::new(4, 4)),
            12_000,
        );
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new(&mut jpeg)
            .encode_image(&small)
            .unwrap();
        // SOF0: marker, length (2), precision (1), height (2), width (2).
        let sof = jpeg.windows(2).position(|w| w == [0xFF, 0xC0]).unwrap();
        jpeg[sof + 5..sof + 7].copy_from_slice(&60_000u16.to_be_bytes());
        jpeg[sof + 7..sof + 9].copy_from_slice(&60_000u16.to_be_bytes());
        for (name, bytes, size) in [
            ("bomb.png", &png, "100000 x 100000 pixels, 28610 MiB"),
            ("bomb.jpg", &jpeg, "60000 x 60000 pixels, 10299 MiB"),
            ("rgba.png", &rgba, "12000 x 12000 pixels, 549 MiB"),
        ] {
            let path = dir.join(name);
            std::fs::write(&path, bytes).unwrap();
            let err = Frame::open(&path).unwrap_err();
            assert!(matches!(err, FrameError::TooLarge { .. }), "{name}: {err}");
            let text = err.to_string();
            assert!(text.contains(name) && text.contains(size), "{text}");
        }
        let path = dir.join("small.png");
        small.save(&path).unwrap();
        assert_eq!(Frame::open(&path).unwrap().width, 16);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The formats `myoface detect` takes from a folder besides JPEG and PNG read too: BMP,
    /// TIFF and WebP (lossless here) pixel for pixel, GIF (a palette of its own) at its size.
    #[test]
    fn bmp_tiff_webp_and_gif_read() {
        let dir = std::env::temp_dir().join(format!("myoface-formats-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let img = image::RgbImage::from_fn(20, 12, |x, y| {
            image::Rgb([(x * 12) as u8, (y * 20) as u8, 128])
        });
        for ext in ["bmp", "tiff", "webp", "gif"] {
            let path = dir.join(format!("face.{ext}"));
            img.save(&path).unwrap();
            let f = Frame::open(&path).unwrap_or_else(|e| panic!("{ext}: {e}"));
            assert_eq!((f.width, f.height), (20, 12), "{ext}");
            if ext != "gif" {
                assert_eq!(&f.rgb, img.as_raw(), "{ext}");
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A photo stored on its side with orientation 6 (a phone held upright: rotate 90 degrees
    /// clockwise to show) reads upright, as OpenCV's `imread` reads it.
    #[test]
    fn the_exif_orientation_is_applied() {
        let upright = image::RgbImage::from_fn(48, 32, |x, y| {
            image::Rgb([(x * 5) as u8, (y * 7) as u8, if x < 12 { 255 } else { 0 }])
        });
        let stored = image::imageops::rotate270(&upright);
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
            .encode_image(&stored)
            .unwrap();
        let dir = std::env::temp_dir().join(format!("myoface-exif-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (plain, tagged) = (dir.join("plain.jpg"), dir.join("tagged.jpg"));
        std::fs::write(&plain, &jpeg).unwrap();
        std::fs::write(&tagged, with_orientation(&jpeg, 6)).unwrap();
        let f = Frame::open(&plain).unwrap();
        assert_eq!((f.width, f.height), (32, 48), "no tag: as stored");
        let f = Frame::open(&tagged).unwrap();
        assert_eq!((f.width, f.height), (48, 32), "tag 6: turned upright");
        let diff = f
            .rgb
            .iter()
            .zip(upright.as_raw())
            .map(|(&a, &b)| (i32::from(a) - i32::from(b)).abs())
            .sum::<i32>() as f64
            / f.rgb.len() as f64;
        assert!(
            diff < 4.0,
            "mean difference {diff} levels from the upright image"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}

//! Driver buffers → the project's colour image ([`Rgb`], 8-bit R, G, B, rows packed). Every
//! length is checked against the format, size and stride first: a short, long or torn buffer is
//! an error naming the format, the size and the bytes expected, never a panic.

use super::{fourcc_text, PixelFormat, RawFrame};
use handclay_geometry::image::Rgb;

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum FormatError {
    #[error("pixel format {fourcc} is not supported (expected GREY, YUYV, MJPG or RGB3)")]
    Unsupported { fourcc: String },
    #[error("{format} {width}x{height}: a buffer of {got} bytes, expected {expected} (bytesperline {stride})")]
    Length {
        format: &'static str,
        width: u32,
        height: u32,
        stride: usize,
        got: usize,
        expected: usize,
    },
    #[error("{format} {width}x{height}: bytesperline {stride} is less than a row's {row} bytes")]
    Stride {
        format: &'static str,
        width: u32,
        height: u32,
        stride: usize,
        row: usize,
    },
    #[error("{format} {width}x{height}: {why}")]
    Size {
        format: &'static str,
        width: u32,
        height: u32,
        why: &'static str,
    },
    #[error("MJPEG {width}x{height}: not a decodable JPEG ({detail})")]
    Jpeg {
        width: u32,
        height: u32,
        detail: String,
    },
    #[error("MJPEG: the JPEG is {got_w}x{got_h} pixels, the stream {width}x{height}")]
    JpegSize {
        width: u32,
        height: u32,
        got_w: u32,
        got_h: u32,
    },
}

/// Largest frame side accepted (V4L2 drivers stay far below; it bounds allocations).
const MAX_SIDE: u32 = 16384;

/// The frame as a colour image of its own size.
pub fn to_rgb(frame: &RawFrame) -> Result<Rgb, FormatError> {
    let format =
        PixelFormat::from_fourcc(frame.fourcc).ok_or_else(|| FormatError::Unsupported {
            fourcc: fourcc_text(frame.fourcc),
        })?;
    let (w, h) = (frame.width, frame.height);
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(FormatError::Size {
            format: format.name(),
            width: w,
            height: h,
            why: "not a frame size (each side 1..=16384)",
        });
    }
    let mut img = Rgb::new(w, h, [0; 3]);
    match format {
        PixelFormat::Mjpeg => return decode_mjpeg(frame),
        PixelFormat::Grey => {
            for_rows(frame, format, |y, row| {
                let dst = &mut img.data[y * w as usize * 3..(y + 1) * w as usize * 3];
                for (d, &g) in dst.chunks_exact_mut(3).zip(row) {
                    d.copy_from_slice(&[g, g, g]);
                }
            })?;
        }
        PixelFormat::Rgb24 => {
            for_rows(frame, format, |y, row| {
                img.data[y * w as usize * 3..(y + 1) * w as usize * 3].copy_from_slice(row);
            })?;
        }
        PixelFormat::Yuyv => {
            if w % 2 != 0 {
                return Err(FormatError::Size {
                    format: format.name(),
                    width: w,
                    height: h,
                    why: "YUYV needs an even width (two pixels share U and V)",
                });
            }
            for_rows(frame, format, |y, row| {
                let dst = &mut img.data[y * w as usize * 3..(y + 1) * w as usize * 3];
                for (d, s) in dst.chunks_exact_mut(6).zip(row.chunks_exact(4)) {
                    let (y0, u, y1, v) = (s[0], s[1], s[2], s[3]);
                    d[..3].copy_from_slice(&yuv_to_rgb(y0, u, v));
                    d[3..].copy_from_slice(&yuv_to_rgb(y1, u, v));
                }
            })?;
        }
    }
    Ok(img)
}

/// BT.601 limited range (Y 16..235, U/V 16..240 around 128) — what UVC webcams send for
/// YUYV — in 8-bit fixed point (the coefficients ×256, rounded):
/// R = 1.164(Y−16) + 1.596(V−128), G = 1.164(Y−16) − 0.391(U−128) − 0.813(V−128),
/// B = 1.164(Y−16) + 2.018(U−128), clamped to 0..=255.
pub fn yuv_to_rgb(y: u8, u: u8, v: u8) -> [u8; 3] {
    let c = 298 * (y as i32 - 16);
    let (d, e) = (u as i32 - 128, v as i32 - 128);
    let px = |x: i32| ((x + 128) >> 8).clamp(0, 255) as u8;
    [px(c + 409 * e), px(c - 100 * d - 208 * e), px(c + 516 * d)]
}

/// Calls `f(y, row)` with each row's pixel bytes, after checking the stride and the length: at
/// least `stride·(h−1) + row` bytes (the last row's padding may be cut) and at most `stride·h`.
fn for_rows(
    frame: &RawFrame,
    format: PixelFormat,
    mut f: impl FnMut(usize, &[u8]),
) -> Result<(), FormatError> {
    let (w, h) = (frame.width, frame.height);
    let row = format.row_bytes(w).unwrap_or(0);
    let stride = if frame.stride == 0 {
        row
    } else {
        frame.stride as usize
    };
    if stride < row {
        return Err(FormatError::Stride {
            format: format.name(),
            width: w,
            height: h,
            stride,
            row,
        });
    }
    let (min, max) = (stride * (h as usize - 1) + row, stride * h as usize);
    let got = frame.bytes.len();
    if got < min || got > max {
        return Err(FormatError::Length {
            format: format.name(),
            width: w,
            height: h,
            stride,
            got,
            expected: max,
        });
    }
    for y in 0..h as usize {
        f(y, &frame.bytes[y * stride..y * stride + row]);
    }
    Ok(())
}

fn decode_mjpeg(frame: &RawFrame) -> Result<Rgb, FormatError> {
    use zune_jpeg::zune_core::bytestream::ZCursor;
    use zune_jpeg::zune_core::colorspace::ColorSpace;
    use zune_jpeg::zune_core::options::DecoderOptions;
    let (width, height) = (frame.width, frame.height);
    let jpeg = |detail: String| FormatError::Jpeg {
        width,
        height,
        detail,
    };
    // Bounded by the stream's size: a corrupt header cannot ask for a huge image.
    let options = DecoderOptions::new_safe()
        .jpeg_set_out_colorspace(ColorSpace::RGB)
        .set_max_width(width as usize)
        .set_max_height(height as usize);
    let bytes = with_mjpeg_tables(&frame.bytes);
    let mut dec = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(&bytes[..]), options);
    dec.decode_headers().map_err(|e| jpeg(format!("{e:?}")))?;
    let info = dec.info().ok_or_else(|| jpeg("no frame header".into()))?;
    let (got_w, got_h) = (info.width as u32, info.height as u32);
    if (got_w, got_h) != (width, height) {
        return Err(FormatError::JpegSize {
            width,
            height,
            got_w,
            got_h,
        });
    }
    let data = dec.decode().map_err(|e| jpeg(format!("{e:?}")))?;
    if data.len() != width as usize * height as usize * 3 {
        return Err(jpeg(format!(
            "decoded {} bytes, expected {} of RGB",
            data.len(),
            width as usize * height as usize * 3
        )));
    }
    Ok(Rgb {
        width,
        height,
        data,
    })
}

/// UVC cameras' MJPEG omits the Huffman tables (DHT) and relies on the standard ones (ITU
/// T.81 K.3). zune-jpeg supplies those only for frames marked as AVI MJPEG (an APP0 "AVI1"
/// segment): a frame without DHT before its scan gets that marker after SOI.
fn with_mjpeg_tables(jpeg: &[u8]) -> std::borrow::Cow<'_, [u8]> {
    use std::borrow::Cow;
    if jpeg.len() < 4 || jpeg[..2] != [0xFF, 0xD8] {
        return Cow::Borrowed(jpeg);
    }
    let mut i = 2;
    while i + 4 <= jpeg.len() && jpeg[i] == 0xFF {
        match jpeg[i + 1] {
            0xC4 => return Cow::Borrowed(jpeg),
            0xDA => break,
            // Fill bytes before a marker.
            0xFF => i += 1,
            _ => i += 2 + u16::from_be_bytes([jpeg[i + 2], jpeg[i + 3]]) as usize,
        }
    }
    let mut out = Vec::with_capacity(jpeg.len() + 9);
    out.extend_from_slice(&jpeg[..2]);
    out.extend_from_slice(&[0xFF, 0xE0, 0x00, 0x07, b'A', b'V', b'I', b'1', 0x00]);
    out.extend_from_slice(&jpeg[2..]);
    Cow::Owned(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(fourcc: &[u8; 4], w: u32, h: u32, stride: u32, bytes: Vec<u8>) -> RawFrame {
        RawFrame {
            fourcc: *fourcc,
            width: w,
            height: h,
            stride,
            bytes,
            timestamp_ns: 0,
            sequence: 0,
        }
    }

    #[test]
    fn grey_rows_with_padding() {
        // 3x2, bytesperline 4: the padding byte (99) is not a pixel.
        let f = frame(b"GREY", 3, 2, 4, vec![0, 128, 255, 99, 1, 2, 3, 99]);
        let img = to_rgb(&f).unwrap();
        assert_eq!(
            img.data,
            vec![0, 0, 0, 128, 128, 128, 255, 255, 255, 1, 1, 1, 2, 2, 2, 3, 3, 3]
        );
    }

    #[test]
    fn zero_sizes_are_errors() {
        let f = frame(b"GREY", 0, 2, 0, vec![]);
        assert!(matches!(to_rgb(&f), Err(FormatError::Size { .. })));
    }
}

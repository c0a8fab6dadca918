//! Each pixel format against values worked out by hand (YUYV: BT.601 limited range in 8-bit
//! fixed point), MJPEG against a JPEG encoded here (with and without its Huffman tables, as
//! webcams send it), and every malformed buffer an error that says what was expected.

use handclay_capture::camera::formats::{to_rgb, yuv_to_rgb, FormatError};
use handclay_capture::camera::RawFrame;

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

fn px(img: &handclay_geometry::image::Rgb, x: u32, y: u32) -> [u8; 3] {
    let i = ((y * img.width + x) * 3) as usize;
    [img.data[i], img.data[i + 1], img.data[i + 2]]
}

#[test]
fn yuyv_pixels_are_bt601_limited_range() {
    // Worked by hand: C = 298(Y−16), D = U−128, E = V−128, R = (C + 409E + 128) >> 8, …
    assert_eq!(yuv_to_rgb(16, 128, 128), [0, 0, 0], "video black");
    assert_eq!(yuv_to_rgb(235, 128, 128), [255, 255, 255], "video white");
    assert_eq!(yuv_to_rgb(128, 128, 128), [130, 130, 130]);
    assert_eq!(yuv_to_rgb(81, 90, 240), [255, 0, 0], "BT.601 red");
    // C = 25032, D = 22, E = −18: R 17798>>8 = 69, G 26704>>8 = 104, B 36512>>8 = 142
    // (floating point: 69.0, 103.8, 142.2).
    assert_eq!(yuv_to_rgb(100, 150, 110), [69, 104, 142]);
    // Full-range inputs clamp instead of wrapping.
    // Y 255, U = V = 255: C = 71222, G = (71222 − 12700 − 26416 + 128) >> 8 = 125.
    assert_eq!(yuv_to_rgb(255, 255, 255), [255, 125, 255]);
    assert_eq!(yuv_to_rgb(0, 0, 0), [0, 135, 0]);

    // 4x2 pixels, bytesperline 10 (2 padding bytes a row, 0xEE, never a pixel).
    let row = [16, 128, 235, 128, 100, 150, 100, 110, 0xEE, 0xEE];
    let bytes: Vec<u8> = row.iter().chain(row.iter()).copied().collect();
    let img = to_rgb(&frame(b"YUYV", 4, 2, 10, bytes)).unwrap();
    for y in 0..2 {
        assert_eq!(px(&img, 0, y), [0, 0, 0]);
        assert_eq!(px(&img, 1, y), [255, 255, 255]);
        assert_eq!(px(&img, 2, y), [69, 104, 142]);
        assert_eq!(px(&img, 3, y), [69, 104, 142]);
    }
}

#[test]
fn grey_is_copied_to_three_channels_and_rgb24_passes_through_with_its_stride() {
    let img = to_rgb(&frame(b"GREY", 2, 2, 0, vec![7, 200, 0, 255])).unwrap();
    assert_eq!(
        img.data,
        vec![7, 7, 7, 200, 200, 200, 0, 0, 0, 255, 255, 255]
    );
    // 2x2 RGB24, bytesperline 8 (≥ 3·2): two padding bytes a row.
    let bytes = vec![1, 2, 3, 4, 5, 6, 9, 9, 10, 11, 12, 13, 14, 15, 9, 9];
    let img = to_rgb(&frame(b"RGB3", 2, 2, 8, bytes)).unwrap();
    assert_eq!(img.data, vec![1, 2, 3, 4, 5, 6, 10, 11, 12, 13, 14, 15]);
    // The last row's padding may be missing (some drivers stop at the last pixel).
    let bytes = vec![1, 2, 3, 4, 5, 6, 9, 9, 10, 11, 12, 13, 14, 15];
    assert!(to_rgb(&frame(b"RGB3", 2, 2, 8, bytes)).is_ok());
}

#[test]
fn malformed_buffers_are_errors_that_name_format_size_and_bytes() {
    let e = to_rgb(&frame(b"YUYV", 4, 2, 8, vec![0; 15])).unwrap_err();
    assert_eq!(
        e.to_string(),
        "yuyv 4x2: a buffer of 15 bytes, expected 16 (bytesperline 8)"
    );
    let e = to_rgb(&frame(b"YUYV", 4, 2, 8, vec![0; 17])).unwrap_err();
    assert!(matches!(e, FormatError::Length { got: 17, .. }), "{e}");
    let e = to_rgb(&frame(b"RGB3", 4, 2, 10, vec![0; 20])).unwrap_err();
    assert_eq!(
        e.to_string(),
        "rgb24 4x2: bytesperline 10 is less than a row's 12 bytes"
    );
    let e = to_rgb(&frame(b"GREY", 640, 480, 0, vec![])).unwrap_err();
    assert!(
        e.to_string()
            .contains("grey 640x480: a buffer of 0 bytes, expected 307200"),
        "{e}"
    );
    let e = to_rgb(&frame(b"YUYV", 3, 2, 0, vec![0; 12])).unwrap_err();
    assert!(e.to_string().contains("even width"), "{e}");
    let e = to_rgb(&frame(b"NV12", 4, 2, 0, vec![0; 12])).unwrap_err();
    assert!(e.to_string().contains("pixel format NV12"), "{e}");
    let e = to_rgb(&frame(&[0, 1, 2, 3], 4, 2, 0, vec![0; 12])).unwrap_err();
    assert!(e.to_string().contains("[00, 01, 02, 03]"), "{e}");
}

/// 16x16: left half skin-like, right half backdrop blue, as a JPEG of quality 100.
fn two_colour_jpeg(sampling: jpeg_encoder::SamplingFactor) -> (Vec<u8>, [u8; 3], [u8; 3]) {
    let (left, right) = ([205u8, 150, 120], [40u8, 75, 190]);
    let mut rgb = Vec::new();
    for _y in 0..16 {
        for x in 0..16 {
            rgb.extend_from_slice(if x < 8 { &left } else { &right });
        }
    }
    let mut out = Vec::new();
    let mut enc = jpeg_encoder::Encoder::new(&mut out, 100);
    enc.set_sampling_factor(sampling);
    enc.encode(&rgb, 16, 16, jpeg_encoder::ColorType::Rgb)
        .unwrap();
    (out, left, right)
}

/// The JPEG without its DHT segments: MJPEG as UVC cameras send it (the decoder must supply
/// the standard tables, which the encoder used).
fn strip_huffman_tables(jpeg: &[u8]) -> Vec<u8> {
    let mut out = jpeg[..2].to_vec();
    let mut i = 2;
    while i + 4 <= jpeg.len() && jpeg[i] == 0xFF {
        let marker = jpeg[i + 1];
        if marker == 0xDA {
            break;
        }
        let len = u16::from_be_bytes([jpeg[i + 2], jpeg[i + 3]]) as usize;
        if marker != 0xC4 {
            out.extend_from_slice(&jpeg[i..i + 2 + len]);
        }
        i += 2 + len;
    }
    out.extend_from_slice(&jpeg[i..]);
    out
}

fn close(a: [u8; 3], b: [u8; 3], tol: i32) -> bool {
    a.iter()
        .zip(b)
        .all(|(&x, y)| (x as i32 - y as i32).abs() <= tol)
}

#[test]
fn mjpeg_decodes_with_and_without_huffman_tables() {
    use jpeg_encoder::SamplingFactor;
    for sampling in [SamplingFactor::R_4_4_4, SamplingFactor::R_4_2_2] {
        let (jpeg, left, right) = two_colour_jpeg(sampling);
        let bare = strip_huffman_tables(&jpeg);
        assert!(bare.len() < jpeg.len(), "no DHT segment was removed");
        for bytes in [jpeg, bare] {
            let img = to_rgb(&frame(b"MJPG", 16, 16, 0, bytes)).unwrap();
            assert_eq!(
                (img.width, img.height, img.data.len()),
                (16, 16, 16 * 16 * 3)
            );
            // Away from the edge between the halves (4:2:2 blurs the chroma across it).
            for y in [0, 7, 15] {
                for (x, want) in [(0, left), (5, left), (10, right), (15, right)] {
                    let got = px(&img, x, y);
                    assert!(
                        close(got, want, 6),
                        "{sampling:?} ({x},{y}): {got:?}, expected {want:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn broken_or_wrongly_sized_jpegs_are_errors() {
    let (jpeg, _, _) = two_colour_jpeg(jpeg_encoder::SamplingFactor::R_4_4_4);
    let e = to_rgb(&frame(b"MJPG", 32, 16, 0, jpeg.clone())).unwrap_err();
    assert_eq!(
        e.to_string(),
        "MJPEG: the JPEG is 16x16 pixels, the stream 32x16"
    );
    for bytes in [vec![], jpeg[..20].to_vec(), vec![0xFF; 64]] {
        let e = to_rgb(&frame(b"MJPG", 16, 16, 0, bytes)).unwrap_err();
        assert!(
            matches!(e, FormatError::Jpeg { .. } | FormatError::JpegSize { .. }),
            "{e}"
        );
    }
    // Cut in the entropy-coded data: an error or a frame, never a panic.
    let _ = to_rgb(&frame(b"MJPG", 16, 16, 0, jpeg[..jpeg.len() - 30].to_vec()));
}

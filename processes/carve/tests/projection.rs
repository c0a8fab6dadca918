//! The AVX2 projection path gives bitwise the same rectangles as the portable one.

mod scene;

use handclay_carve::{CarveConfig, Carver, Rect};

#[test]
fn avx_matches_portable() {
    for rig in ["thesis4", "poly8", "poly12", "ortho3"] {
        let cams = scene::cameras(rig);
        let cfg = CarveConfig::default();
        let p = Carver::new(&cams, cfg).unwrap().projector().clone();
        let n = cams.len();
        let (mut a, mut b) = (vec![Rect::default(); 8 * n], vec![Rect::default(); 8 * n]);
        let mut behind = 0;
        for level in [0u32, 1, 3, 6, 9] {
            let side = 1u32 << level;
            for k in 0..500u32 {
                let h = k.wrapping_mul(2654435761);
                let (x, y, z) = (h % side, (h >> 8) % side, (h >> 16) % side);
                p.children(level, x, y, z, &mut a);
                p.children_portable(level, x, y, z, &mut b);
                assert_eq!(a, b, "{rig} level {level} octant {x},{y},{z}");
                behind += a.iter().filter(|r| r.i0 < -16200).count();
            }
        }
        if rig == "poly8" {
            assert!(behind > 0, "poly8 should have octants behind its cameras");
        }
    }
}

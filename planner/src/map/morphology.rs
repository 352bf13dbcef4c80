//! Euclidean distance transforms and the morphological closing built on them.
//!
//! The squared distance transform is Felzenszwalb and Huttenlocher's (2012) exact linear-time
//! algorithm: a 1-D lower envelope of parabolas along every column, then along every row.
//! Closing a mask with radius `r` (dilate by `r`, then erode by `r`) sets every pixel whose
//! complement gap is narrower than about `2 r`: thin walls, scanner noise, narrow roads between
//! fields. Pixels beyond the raster count as unknown: the raster is padded by `r` so that a region
//! touching the border is neither grown into it nor eaten from it.

use crate::map::grid::Mask;

const INF: f64 = 1e20;

/// 1-D squared distance transform of `f` (0 on sites, `INF` elsewhere) into `out`: the lower
/// envelope of the parabolas rooted at the sites, sites at infinity left out.
fn transform_line(f: &[f64], v: &mut [usize], z: &mut [f64], out: &mut [f64]) {
    let mut k: Option<usize> = None;
    for q in 0..f.len() {
        if f[q] >= INF {
            continue;
        }
        let Some(mut kk) = k else {
            k = Some(0);
            v[0] = q;
            z[0] = -INF;
            z[1] = INF;
            continue;
        };
        let fq = f[q] + (q * q) as f64;
        loop {
            let p = v[kk];
            let s = (fq - (f[p] + (p * p) as f64)) / (2.0 * (q - p) as f64);
            if s <= z[kk] {
                // z[0] is minus infinity, so this never pops the last parabola.
                kk -= 1;
                continue;
            }
            kk += 1;
            v[kk] = q;
            z[kk] = s;
            z[kk + 1] = INF;
            break;
        }
        k = Some(kk);
    }
    if k.is_none() {
        out.fill(INF);
        return;
    }
    let mut kk = 0usize;
    for (q, o) in out.iter_mut().enumerate() {
        while z[kk + 1] < q as f64 {
            kk += 1;
        }
        let d = q as f64 - v[kk] as f64;
        *o = d * d + f[v[kk]];
    }
}

/// Squared distance, in pixels squared, from every pixel to the nearest pixel where `site` is
/// true (`INF`-like huge values where there is none), for a `w` x `h` raster.
pub fn squared_distance(site: &[bool], w: usize, h: usize) -> Vec<f64> {
    let mut d: Vec<f64> = site.iter().map(|&s| if s { 0.0 } else { INF }).collect();
    let n = w.max(h);
    let (mut v, mut z, mut line, mut out) =
        (vec![0; n], vec![0.0; n + 1], vec![0.0; n], vec![0.0; n]);
    for i in 0..w {
        for j in 0..h {
            line[j] = d[j * w + i];
        }
        transform_line(&line[..h], &mut v, &mut z, &mut out[..h]);
        for j in 0..h {
            d[j * w + i] = out[j];
        }
    }
    for j in 0..h {
        line[..w].copy_from_slice(&d[j * w..j * w + w]);
        transform_line(&line[..w], &mut v, &mut z, &mut out[..w]);
        d[j * w..j * w + w].copy_from_slice(&out[..w]);
    }
    d
}

/// `mask` closed with a disc of `radius` metres. A radius under half a pixel changes nothing.
pub fn close(mask: &Mask, radius: f64) -> Mask {
    let g = mask.grid;
    let rp = radius / g.resolution;
    if rp < 0.5 {
        return mask.clone();
    }
    let pad = rp.ceil() as usize + 1;
    let (w, h) = (g.width + 2 * pad, g.height + 2 * pad);
    let mut set = vec![false; w * h];
    for j in 0..g.height {
        for i in 0..g.width {
            set[(j + pad) * w + i + pad] = mask.get(i, j);
        }
    }
    let r2 = rp * rp;
    let grown_d = squared_distance(&set, w, h);
    let outside: Vec<bool> = grown_d.iter().map(|&d| d > r2).collect();
    // Padding stays "grown" for the erosion: the raster's edge is not a gap.
    let mut outside = outside;
    for j in 0..h {
        for i in 0..w {
            if i < pad || j < pad || i >= w - pad || j >= h - pad {
                outside[j * w + i] = false;
            }
        }
    }
    let shrink_d = squared_distance(&outside, w, h);
    let mut out = Mask::empty(g);
    for j in 0..g.height {
        for i in 0..g.width {
            let k = (j + pad) * w + i + pad;
            out.set(i, j, mask.get(i, j) || shrink_d[k] > r2);
        }
    }
    out
}

/// `mask` opened with a disc of `radius` metres (erode, then dilate within the mask): ragged
/// edges and specks narrower than about `2 radius` go, nothing else changes. A radius under half
/// a pixel changes nothing.
pub fn open(mask: &Mask, radius: f64) -> Mask {
    let g = mask.grid;
    let rp = radius / g.resolution;
    if rp < 0.5 {
        return mask.clone();
    }
    let r2 = rp * rp;
    let outside: Vec<bool> = mask.bits().iter().map(|b| !b).collect();
    let to_outside = squared_distance(&outside, g.width, g.height);
    let core: Vec<bool> = to_outside.iter().map(|&d| d > r2).collect();
    let to_core = squared_distance(&core, g.width, g.height);
    let bits = mask
        .bits()
        .iter()
        .zip(&to_core)
        .map(|(&b, &d)| b && d <= r2)
        .collect();
    Mask::from_bits(g, bits)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::grid::mask_from_rows;

    #[test]
    fn distance_is_exact_on_a_small_raster() {
        let site = [false, false, false, false, true, false, false, false, false];
        let d = squared_distance(&site, 3, 3);
        assert_eq!(d, vec![2.0, 1.0, 2.0, 1.0, 0.0, 1.0, 2.0, 1.0, 2.0]);
    }

    #[test]
    fn distance_matches_brute_force() {
        let (w, h) = (13, 9);
        let site: Vec<bool> = (0..w * h).map(|k| (k * 7919) % 17 == 3).collect();
        let d = squared_distance(&site, w, h);
        for j in 0..h {
            for i in 0..w {
                let best = (0..w * h)
                    .filter(|&k| site[k])
                    .map(|k| {
                        let (si, sj) = ((k % w) as f64, (k / w) as f64);
                        (si - i as f64).powi(2) + (sj - j as f64).powi(2)
                    })
                    .fold(INF, f64::min);
                assert_eq!(d[j * w + i], best, "({i}, {j})");
            }
        }
    }

    #[test]
    fn closing_fills_a_thin_wall_and_a_pinhole_but_not_a_pond() {
        let m = mask_from_rows(&[
            "##########.#########",
            "##########.#########",
            "##.#######.####...##",
            "##########.####...##",
            "##########.####...##",
            "##########.#########",
        ]);
        let c = close(&m, 1.0);
        assert!(c.get(10, 2), "the one-pixel wall is gone");
        assert!(c.get(2, 3), "the pinhole is gone");
        assert!(!c.get(16, 2), "the 3 x 3 pond stays");
        // Nothing set is ever cleared, and the border is not eaten.
        for j in 0..6 {
            for i in 0..20 {
                assert!(!m.get(i, j) || c.get(i, j));
            }
        }
    }

    #[test]
    fn opening_removes_a_spur_but_keeps_the_body() {
        let m = mask_from_rows(&[
            "..........",
            ".######...",
            ".######.#.",
            ".######...",
            ".#######..",
            "..........",
        ]);
        let o = open(&m, 1.0);
        assert!(!o.get(8, 3), "the lone speck goes");
        assert!(!o.get(7, 1), "the one-pixel spur goes");
        assert!(o.get(3, 3), "the body stays");
        for (a, b) in o.bits().iter().zip(m.bits()) {
            assert!(!a || *b, "nothing is added");
        }
    }

    #[test]
    fn zero_radius_is_the_identity() {
        let m = mask_from_rows(&["#.#", "..."]);
        assert_eq!(close(&m, 0.0), m);
    }
}

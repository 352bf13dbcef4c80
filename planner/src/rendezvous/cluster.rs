//! Clusters and legs (AG-Cvg step 3): cutting a path into consecutive pieces of bounded length.

/// Cut points `0 = c_0 < c_1 < ... < c_k = length` with pieces of `piece` metres, the last one
/// shorter. A path of zero length gives `[0, 0]` (one empty piece).
pub fn cut(length: f64, piece: f64) -> Vec<f64> {
    assert!(piece > 0.0, "piece length must be positive");
    let mut cuts = vec![0.0];
    let n = (length / piece - 1e-9).ceil().max(1.0) as usize;
    for k in 1..n {
        cuts.push(k as f64 * piece);
    }
    cuts.push(length);
    cuts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pieces_are_full_but_the_last() {
        assert_eq!(cut(10.0, 4.0), vec![0.0, 4.0, 8.0, 10.0]);
        assert_eq!(cut(8.0, 4.0), vec![0.0, 4.0, 8.0]);
        assert_eq!(cut(0.0, 4.0), vec![0.0, 0.0]);
    }
}

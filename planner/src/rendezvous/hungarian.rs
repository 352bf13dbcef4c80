//! Minimum-cost assignment (Kuhn 1955, Munkres 1957), in the O(n^2 m) shortest augmenting path
//! form with potentials (Jonker and Volgenant's formulation): every row gets a distinct column.

/// Assigns each of the `rows` rows of `cost` (row-major, `rows x cols`, `rows <= cols`) a distinct
/// column minimising the total. Returns the column of each row.
pub fn assign(cost: &[f64], rows: usize, cols: usize) -> Vec<usize> {
    assert!(rows <= cols, "more rows than columns");
    assert_eq!(cost.len(), rows * cols);
    if rows == 0 {
        return Vec::new();
    }
    let inf = f64::INFINITY;
    // 1-based arrays with a virtual column 0, as in the classic formulation.
    let mut u = vec![0.0; rows + 1];
    let mut v = vec![0.0; cols + 1];
    let mut p = vec![0usize; cols + 1]; // p[j]: row assigned to column j
    let mut way = vec![0usize; cols + 1];
    for i in 1..=rows {
        p[0] = i;
        let mut j0 = 0;
        let mut minv = vec![inf; cols + 1];
        let mut used = vec![false; cols + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = inf;
            let mut j1 = 0;
            for j in 1..=cols {
                if used[j] {
                    continue;
                }
                let cur = cost[(i0 - 1) * cols + (j - 1)] - u[i0] - v[j];
                if cur < minv[j] {
                    minv[j] = cur;
                    way[j] = j0;
                }
                if minv[j] < delta {
                    delta = minv[j];
                    j1 = j;
                }
            }
            for j in 0..=cols {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut out = vec![0usize; rows];
    for j in 1..=cols {
        if p[j] != 0 {
            out[p[j] - 1] = j - 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn total(cost: &[f64], cols: usize, a: &[usize]) -> f64 {
        a.iter().enumerate().map(|(i, &j)| cost[i * cols + j]).sum()
    }

    #[test]
    fn square_case_finds_the_optimum() {
        let cost = [4.0, 1.0, 3.0, 2.0, 0.0, 5.0, 3.0, 2.0, 2.0];
        let a = assign(&cost, 3, 3);
        assert_eq!(total(&cost, 3, &a), 5.0);
    }

    #[test]
    fn rectangular_case_matches_brute_force() {
        let cols = 5;
        let cost: Vec<f64> = (0..15).map(|k| ((k * 37 + 11) % 17) as f64).collect();
        let a = assign(&cost, 3, cols);
        let mut best = f64::MAX;
        for x in 0..cols {
            for y in 0..cols {
                for z in 0..cols {
                    if x != y && y != z && x != z {
                        best = best.min(cost[x] + cost[cols + y] + cost[2 * cols + z]);
                    }
                }
            }
        }
        assert_eq!(total(&cost, cols, &a), best);
        let mut seen = a.clone();
        seen.sort();
        seen.dedup();
        assert_eq!(seen.len(), 3);
    }
}

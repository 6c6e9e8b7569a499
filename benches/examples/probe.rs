use gfimu_benches::SplitMix;
use gfimu_core::linalg::*;
use gfimu_core::model::h_row;
fn main() {
    let what = std::env::args().nth(1).unwrap_or_default();
    let mut rng = SplitMix::new(42);
    let layouts: Vec<_> = (0..64).map(|_| rng.layout(12, 0.05)).collect();
    let grams: Vec<Square> = layouts
        .iter()
        .map(|l| {
            let mut g = ZERO;
            for s in l {
                let h = h_row(s);
                for a in 0..12 {
                    for b in 0..12 {
                        g[a][b] += h[a] * h[b];
                    }
                }
            }
            g
        })
        .collect();
    let n = 10000;
    let mut acc = 0.0;
    for k in 0..n {
        let mut b = grams[k % 64];
        match what.as_str() {
            "eig" => acc += largest_eigenvalue(&mut b, 12).unwrap(),
            "tri" => {
                let mut d = [0.0; 12];
                let mut e = [0.0; 12];
                tridiagonalize(&mut b, 12, &mut d, &mut e);
                acc += d[0] + e[1];
            }
            "chol" => {
                cholesky_in_place(&mut b, 12);
                let mut o = ZERO;
                cholesky_inverse(&b, 12, &mut o);
                acc += o[0][0];
            }
            "batch" => {
                if k == 0 {
                    let pos: Vec<[f64; 3]> = layouts
                        .iter()
                        .flatten()
                        .map(|s| (*s.position()).into())
                        .collect();
                    let dir: Vec<[f64; 3]> = layouts
                        .iter()
                        .flatten()
                        .map(|s| (*s.direction()).into())
                        .collect();
                    for _ in 0..(n / 64) {
                        gfimu_core::indices::indices_batch(
                            &pos,
                            &dir,
                            12,
                            gfimu_core::layout::GyroAxes::NONE,
                            &mut |_: usize, ix: &gfimu_core::indices::Indices| acc += ix.cond,
                        )
                        .unwrap();
                    }
                }
            }
            "ix" => {
                acc += gfimu_core::indices::indices(
                    &layouts[k % 64],
                    gfimu_core::layout::GyroAxes::NONE,
                )
                .unwrap()
                .cond;
            }
            _ => acc += b[0][0],
        }
    }
    println!("{acc}");
}

use mpcflow_core::rng::{CounterRng, Stream};
use std::time::Instant;
fn main() {
    let n = 2_500_000u64;
    let rng = CounterRng::new(1, 7, Stream::CollisionVelocity);
    for _ in 0..3 {
        let t = Instant::now();
        let mut s = 0u32;
        for i in 0..n {
            let w = rng.block(i, 0);
            s ^= w[0] ^ w[1] ^ w[2];
        }
        let a = t.elapsed().as_secs_f64() / n as f64 * 1e9;
        let t = Instant::now();
        let mut f = 0.0;
        for i in 0..n {
            let v = rng.normal3(i);
            f += v[0] + v[1] + v[2];
        }
        let b = t.elapsed().as_secs_f64() / n as f64 * 1e9;
        let ids: Vec<u32> = (0..n as u32).collect();
        let mut out = vec![[0.0; 3]; 1024];
        let t = Instant::now();
        for c in ids.chunks(1024) {
            rng.normal3_many(c, &mut out[..c.len()]);
            f += out[0][0];
        }
        let c = t.elapsed().as_secs_f64() / n as f64 * 1e9;
        println!("philox block {a:.2} ns, normal3 {b:.2} ns, normal3_many {c:.2} ns  ({s} {f})");
    }
}

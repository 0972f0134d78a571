//! Counter-based random streams keyed by (seed, frame, track, purpose).
//!
//! Every track draws from its own stream, derived only from the seed, the frame number and the
//! track id, so the result of a step does not depend on how tracks are spread over threads.

/// One independent stream (SplitMix64 over a keyed start state).
#[derive(Debug, Clone)]
pub struct Stream {
    state: u64,
}

fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl Stream {
    /// The stream for `(seed, frame, track, purpose)`.
    pub fn keyed(seed: u64, frame: u64, track: u64, purpose: u64) -> Self {
        let mut s = mix(seed ^ 0x9e37_79b9_7f4a_7c15);
        s = mix(s ^ frame.wrapping_mul(0xd1b5_4a32_d192_ed03));
        s = mix(s ^ track.wrapping_mul(0xaef1_7502_108e_f2d9));
        s = mix(s ^ purpose.wrapping_mul(0x2545_f491_4f6c_dd1d));
        Stream { state: s }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        mix(self.state)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in (-1, 1).
    pub fn symmetric(&mut self) -> f64 {
        2.0 * self.uniform() - 1.0
    }

    /// Two uniforms in [0, 1) from one draw, 32 bits each: the swarm's and the motion model's
    /// coefficients need no finer steps, and one draw costs half of two.
    pub fn uniform_pair(&mut self) -> (f64, f64) {
        const STEP: f64 = 1.0 / (1u64 << 32) as f64;
        let z = self.next_u64();
        ((z >> 32) as f64 * STEP, (z as u32) as f64 * STEP)
    }

    /// Two uniforms in [-1, 1) from one draw (see [`Stream::uniform_pair`]).
    pub fn symmetric_pair(&mut self) -> (f64, f64) {
        let (a, b) = self.uniform_pair();
        (2.0 * a - 1.0, 2.0 * b - 1.0)
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Uniform integer in [0, n).
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 {
            0
        } else {
            self.next_u64() % n
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_keyed_and_repeatable() {
        let a: Vec<u64> = (0..4).map(|_| 0).scan(Stream::keyed(1, 2, 3, 0), |s, _| Some(s.next_u64())).collect();
        let b: Vec<u64> = (0..4).map(|_| 0).scan(Stream::keyed(1, 2, 3, 0), |s, _| Some(s.next_u64())).collect();
        let c: Vec<u64> = (0..4).map(|_| 0).scan(Stream::keyed(1, 2, 4, 0), |s, _| Some(s.next_u64())).collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn uniform_in_range() {
        let mut s = Stream::keyed(7, 0, 0, 0);
        for _ in 0..1000 {
            let x = s.uniform();
            assert!((0.0..1.0).contains(&x));
            let (a, b) = s.uniform_pair();
            assert!((0.0..1.0).contains(&a) && (0.0..1.0).contains(&b));
        }
    }
}

//! Budding: when a mother buds and where its bud sits.
//!
//! Every random choice is drawn from a counter-based generator keyed by
//! `(seed, mother id, bud index, stream)`: a bud's site depends on nothing else — not on the order
//! mothers are visited in, nor on the thread count — and there is no generator state to save in a
//! checkpoint. (A counter-based hash is a dozen lines; the `rand` ecosystem's stream generators
//! would need their state threaded through the ECS for no gain.)

use crate::math::Vector;

/// Where successive buds of one mother go, as in budding yeast.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pattern {
    /// Uniformly random directions.
    Random,
    /// Next to the previous bud site (a daughter's first bud next to its birth scar).
    Axial,
    /// Alternating between the two poles of the mother's axis (a daughter's axis is the direction
    /// it budded in), with a small jitter.
    Bipolar,
}

/// The largest angular jitter of a bipolar bud about its pole, radians (15°).
pub const BIPOLAR_JITTER: f64 = std::f64::consts::PI / 12.0;

/// One grain's budding record.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BudState<V: Vector> {
    /// Buds produced so far.
    pub buds: u32,
    /// Direction of the last bud, if any.
    pub last_site: Option<V>,
    /// The grain's own axis: for a bud, the direction from its mother to it at birth.
    pub axis: Option<V>,
}

impl<V: Vector> BudState<V> {
    /// A grain that has not budded, with an optional birth axis.
    #[must_use]
    pub fn new(axis: Option<V>) -> Self {
        Self {
            buds: 0,
            last_site: None,
            axis,
        }
    }
}

/// Time of bud number `k` (0-based) of a grain mature at `maturity`: `maturity + delay + k·period`.
#[must_use]
pub fn bud_time(maturity: f64, delay: f64, period: f64, k: u32) -> f64 {
    maturity + delay + f64::from(k) * period
}

/// `SplitMix64`'s finaliser: a bijective 64-bit mix with full avalanche.
#[must_use]
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A uniform number in `[0, 1)` determined by `(seed, grain, k, stream)` alone.
#[must_use]
pub fn uniform(seed: u64, grain: u64, k: u32, stream: u32) -> f64 {
    let h = mix(mix(mix(seed) ^ grain) ^ (u64::from(k) << 32 | u64::from(stream)));
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Angle between adjacent bud sites: two buds of radius `bud` touching each other on a mother of
/// radius `mother`, `2 asin(bud / (mother + bud))` (60° for equal sizes).
#[must_use]
pub fn adjacent_angle(mother: f64, bud: f64) -> f64 {
    if mother + bud > 0.0 {
        2.0 * (bud / (mother + bud)).asin()
    } else {
        0.0
    }
}

/// The direction of bud number `state.buds` of grain `grain`.
#[must_use]
pub fn bud_direction<V: Vector>(
    pattern: Pattern,
    state: &BudState<V>,
    seed: u64,
    grain: u64,
    adjacent: f64,
) -> V {
    let k = state.buds;
    let u = |stream| uniform(seed, grain, k, stream);
    let random = V::unit_from_uniforms(u(0), u(1));
    match pattern {
        Pattern::Random => random,
        Pattern::Axial => match (state.last_site, state.axis) {
            (Some(last), _) => last.tilt(adjacent, u(2)),
            // A daughter's birth scar faces its mother: its first bud goes next to it.
            (None, Some(axis)) => (-axis).tilt(adjacent, u(2)),
            (None, None) => random,
        },
        Pattern::Bipolar => {
            // A founder's axis: random, but the same for all its buds (keyed by bud 0).
            let axis = state.axis.unwrap_or_else(|| {
                V::unit_from_uniforms(uniform(seed, grain, 0, 5), uniform(seed, grain, 0, 6))
            });
            // Distal pole first, then alternate.
            let pole = if k.is_multiple_of(2) { axis } else { -axis };
            pole.tilt(BIPOLAR_JITTER * u(3), u(4))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{DVec2, DVec3};

    #[test]
    fn bud_times_follow_maturity_delay_and_period() {
        assert_eq!(bud_time(0.75, 0.25, 1.0, 0), 1.0);
        assert_eq!(bud_time(0.75, 0.25, 1.0, 3), 4.0);
        // A period other than 1, so that `k · period` and `k / period` differ.
        assert_eq!(bud_time(0.5, 0.25, 0.5, 3), 2.25);
    }

    #[test]
    fn mix_is_splitmix64() {
        // SplitMix64 adds its increment to the state, then finalises: its published outputs from
        // state 0 (0xe220a8397b1dcdaf, 0x6e789e6aa1b965f4, 0x06c45d188009454f) and from state
        // 1234567 (Vigna's reference code, `splitmix64.c`) are `mix` of the states before each.
        let gamma = 0x9e37_79b9_7f4a_7c15_u64;
        let outputs =
            |state: u64| [0, 1, 2].map(|i| mix(state.wrapping_add(gamma.wrapping_mul(i))));
        assert_eq!(
            outputs(0),
            [
                0xe220_a839_7b1d_cdaf,
                0x6e78_9e6a_a1b9_65f4,
                0x06c4_5d18_8009_454f
            ]
        );
        assert_eq!(
            outputs(1_234_567),
            [
                6_457_827_717_110_365_317,
                3_203_168_211_198_807_973,
                9_817_491_932_198_370_423
            ]
        );
    }

    #[test]
    fn distinct_keys_give_distinct_uniforms() {
        // Keys that differ in a low bit of the grain, the bud index or the stream must not
        // collide (a key combined by `|` instead of `^` would merge some of them).
        let mut seen = std::collections::HashSet::new();
        for grain in 0..64 {
            for k in 0..16 {
                for stream in 0..8 {
                    assert!(
                        seen.insert(uniform(42, grain, k, stream).to_bits()),
                        "({grain}, {k}, {stream})"
                    );
                }
            }
        }
    }

    #[test]
    fn adjacent_angles_at_the_edges() {
        // No bud: no angle; no mother (a bud of any size on a point): the two sites are opposite.
        assert_eq!(adjacent_angle(1.0, 0.0), 0.0);
        assert_eq!(adjacent_angle(0.0, 0.0), 0.0);
        assert!((adjacent_angle(0.0, 1.0) - std::f64::consts::PI).abs() < 1e-15);
    }

    #[test]
    fn uniforms_are_in_range_and_depend_on_every_key() {
        let a = uniform(1, 2, 3, 4);
        assert!((0.0..1.0).contains(&a));
        for b in [
            uniform(0, 2, 3, 4),
            uniform(1, 0, 3, 4),
            uniform(1, 2, 0, 4),
            uniform(1, 2, 3, 0),
        ] {
            assert_ne!(a, b);
        }
        let mean = (0..10_000).map(|k| uniform(7, 0, k, 0)).sum::<f64>() / 10_000.0;
        assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
    }

    #[test]
    fn random_directions_are_unit_and_cover_the_circle() {
        let mut quadrants = [0; 4];
        for k in 0..400 {
            let s = BudState::<DVec2> {
                buds: k,
                last_site: None,
                axis: None,
            };
            let d = bud_direction(Pattern::Random, &s, 3, 9, 1.0);
            assert!((d.length() - 1.0).abs() < 1e-15);
            quadrants[usize::from(d.x > 0.0) * 2 + usize::from(d.y > 0.0)] += 1;
        }
        assert!(quadrants.iter().all(|&q| q > 70), "{quadrants:?}");
    }

    #[test]
    fn axial_buds_go_next_to_the_previous_site() {
        let angle = adjacent_angle(1.0, 1.0);
        assert!((angle - std::f64::consts::FRAC_PI_3).abs() < 1e-15);
        let last = DVec3::new(0.0, 0.6, 0.8);
        let s = BudState {
            buds: 4,
            last_site: Some(last),
            axis: None,
        };
        let d = bud_direction(Pattern::Axial, &s, 1, 2, angle);
        assert!((Vector::dot(d, last) - angle.cos()).abs() < 1e-12);
        // A daughter's first bud is next to its birth scar, which faces the mother.
        let axis = DVec2::X;
        let s = BudState {
            buds: 0,
            last_site: None,
            axis: Some(axis),
        };
        let d = bud_direction(Pattern::Axial, &s, 1, 2, angle);
        assert!((Vector::dot(d, -axis) - angle.cos()).abs() < 1e-12);
    }

    #[test]
    fn a_founders_bipolar_axis_is_fixed() {
        let dirs: Vec<DVec2> = (0..6)
            .map(|k| {
                let s = BudState::<DVec2> {
                    buds: k,
                    last_site: None,
                    axis: None,
                };
                bud_direction(Pattern::Bipolar, &s, 11, 4, 0.0)
            })
            .collect();
        for w in dirs.windows(2) {
            assert!(Vector::dot(w[0], w[1]) < -(2.0 * BIPOLAR_JITTER).cos() + 1e-12);
        }
    }

    #[test]
    fn bipolar_buds_alternate_poles() {
        let axis = DVec3::new(0.0, 0.0, 1.0);
        for k in 0..6 {
            let s = BudState {
                buds: k,
                last_site: None,
                axis: Some(axis),
            };
            let d = bud_direction(Pattern::Bipolar, &s, 5, 1, 0.0);
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            assert!(
                sign * Vector::dot(d, axis) >= BIPOLAR_JITTER.cos() - 1e-12,
                "bud {k}: {d:?}"
            );
        }
    }
}

//! The speed profile of a planned move: every move (an air move between approach points, an
//! approach, a retract) starts and ends at rest, its speed ramping linearly up from zero and
//! down to zero again over the ramp time `v / a` — the cell's travel speed over its
//! `acceleration` — and the move keeps to its path while it does (a trapezoidal profile in the
//! path parameter; a move too short to reach full speed is a triangle). Planner and agents
//! time moves with these two functions only, so the plan's times are the agents' times.

/// Duration (s) of a move that takes `nominal` s at full speed, when reaching full speed from
/// rest takes `ramp` s.
pub fn profiled_duration(nominal: f64, ramp: f64) -> f64 {
    if nominal <= 0.0 {
        0.0
    } else if ramp <= 0.0 {
        nominal
    } else if nominal >= ramp {
        nominal + ramp
    } else {
        2.0 * (nominal * ramp).sqrt()
    }
}

/// Progress along the move, in seconds at full speed (`0..=nominal`), after `t` s of the
/// profiled move ([`profiled_duration`] long).
pub fn profiled_progress(t: f64, nominal: f64, ramp: f64) -> f64 {
    if nominal <= 0.0 {
        return 0.0;
    }
    if ramp <= 0.0 {
        return t.clamp(0.0, nominal);
    }
    let total = profiled_duration(nominal, ramp);
    let t = t.clamp(0.0, total);
    // The length of each ramp and the speed fraction reached.
    let (ta, peak) = if nominal >= ramp {
        (ramp, 1.0)
    } else {
        let ta = (nominal * ramp).sqrt();
        (ta, ta / ramp)
    };
    if t <= ta {
        t * t / (2.0 * ramp)
    } else if t >= total - ta {
        let r = total - t;
        nominal - r * r / (2.0 * ramp)
    } else {
        ta * ta / (2.0 * ramp) + (t - ta) * peak
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_move_takes_one_ramp_longer_and_ends_where_it_should() {
        assert!((profiled_duration(1.0, 0.05) - 1.05).abs() < 1e-12);
        assert_eq!(profiled_progress(0.0, 1.0, 0.05), 0.0);
        assert!((profiled_progress(1.05, 1.0, 0.05) - 1.0).abs() < 1e-12);
        // Half way through the accelerating ramp: a quarter of the ramp's distance.
        assert!((profiled_progress(0.025, 1.0, 0.05) - 0.025 * 0.025 / 0.1).abs() < 1e-12);
    }

    #[test]
    fn a_short_move_is_a_triangle_and_symmetric() {
        let (n, r) = (0.015, 0.05);
        let d = profiled_duration(n, r);
        assert!((d - 2.0 * (n * r).sqrt()).abs() < 1e-12);
        assert!((profiled_progress(d / 2.0, n, r) - n / 2.0).abs() < 1e-12);
        assert!((profiled_progress(d, n, r) - n).abs() < 1e-12);
    }

    #[test]
    fn progress_is_monotone_continuous_and_within_the_speed_and_acceleration_limits() {
        for &(n, r) in &[(1.0, 0.05), (0.05, 0.05), (0.01, 0.05), (0.3, 0.0)] {
            let d = profiled_duration(n, r);
            let k = 10_000;
            let dt = d / k as f64;
            let mut prev_u = 0.0;
            let mut prev_v = 0.0;
            for i in 1..=k {
                let u = profiled_progress(i as f64 * dt, n, r);
                let v = (u - prev_u) / dt;
                assert!(
                    (-1e-9..=1.0 + 1e-6).contains(&v),
                    "speed fraction {v} at step {i} of {n}/{r}"
                );
                if r > 0.0 && i > 1 {
                    // Speed changes at most 1/ramp per second (finite differences, slack).
                    assert!((v - prev_v).abs() <= dt / r * 1.01 + 1e-9, "jerk at {i}");
                }
                prev_u = u;
                prev_v = v;
            }
            assert!((prev_u - n).abs() < 1e-9);
        }
    }
}

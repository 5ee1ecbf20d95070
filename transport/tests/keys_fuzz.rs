//! The robot index of a received Zenoh pose key, fuzzed: arbitrary text after the cell's robot
//! prefix names a robot only when it is digits then `/pose`.

use proptest::prelude::*;
use weldcell_transport::zen;

/// A fixed seed: the same cases every run.
const SEED: u64 = 0x5EED_2026;

proptest! {
    #![proptest_config(ProptestConfig { cases: 4000, rng_seed: proptest::test_runner::RngSeed::Fixed(SEED), ..ProptestConfig::default() })]

    #[test]
    fn received_pose_keys_name_a_robot_only_when_well_formed(
        k in "[ -~]{0,40}",
        n in any::<usize>(),
    ) {
        let prefix = zen::robot_prefix("default");
        // Arbitrary text after the prefix: a robot only for digits then "/pose".
        let key = format!("{prefix}{k}");
        let got = zen::robot_of_pose_key(&prefix, &key);
        let digits = k.strip_suffix("/pose").filter(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()));
        prop_assert_eq!(got.is_some(), digits.is_some_and(|d| d.parse::<usize>().is_ok()));
        // A real pose key names its robot; another cell's, or a command key, none.
        prop_assert_eq!(zen::robot_of_pose_key(&prefix, &zen::pose_key("default", n)), Some(n));
        prop_assert_eq!(zen::robot_of_pose_key(&prefix, &zen::pose_key("other", n)), None);
        prop_assert_eq!(zen::robot_of_pose_key(&prefix, &zen::command_key("default", n)), None);
    }
}

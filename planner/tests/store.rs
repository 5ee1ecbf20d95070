//! The move store on disk, against the default cell (see `weldcell_planner::costs::store`).

mod common;
use common::{cell, params};
use weldcell_planner::costs::{CostMode, CostModel, CostParams};

/// The move store on disk: what the engine planned reads back whole, so a second engine on
/// the same directory plans no move and builds the same model to the bit; a damaged file (a
/// joint sample out of the joint's limits, a truncated file, a foreign key) is refused by
/// name, and the engine then plans afresh and rewrites it whole.
#[test]
fn the_move_store_reads_back_and_a_damaged_one_is_replanned() {
    use weldcell_planner::costs::{MoveStore, engine, store_key};
    let c = cell();
    let p = CostParams { mode: CostMode::Lazy, ..params() };
    let dir = tempfile::tempdir().unwrap();
    let (mut e, why) = engine(c, &p, dir.path());
    assert!(why.is_none(), "{why:?}");
    let first = e.model().unwrap();
    assert!(e.timing().planned > 0 && e.timing().reused == 0);
    e.save().unwrap();
    let file = dir.path().join(format!("moves-{}.json", store_key(c, &p)));
    let bytes = std::fs::read(&file).unwrap();
    let bits = |m: &CostModel| {
        let mut v: Vec<u64> = Vec::new();
        for rc in &m.robots {
            for e in &rc.edges {
                v.extend(e.samples.iter().flatten().map(|x| x.to_bits()));
                v.extend([e.length, e.time, e.min_clearance].map(f64::to_bits));
            }
            v.push(rc.infeasible.len() as u64);
        }
        v
    };
    let (mut warm, why) = engine(c, &p, dir.path());
    assert!(why.is_none(), "{why:?}");
    let again = warm.model().unwrap();
    assert_eq!(warm.timing().planned, 0, "a warm store plans no move");
    assert_eq!(bits(&again), bits(&first), "the warm model is the cold one, to the bit");
    // Damaged: a sample far outside the joint limits; a truncated file; another key.
    let text = String::from_utf8(bytes.clone()).unwrap();
    // The second sample's first joint: past its limit.
    let at = text.find("\"samples\":[[").unwrap();
    let at = at + text[at..].find("],[").unwrap() + "],[".len();
    let end = at + text[at..].find(',').unwrap();
    let damaged = format!("{}100.0{}", &text[..at], &text[end..]);
    for (what, b) in [
        ("a sample out of the limits", damaged.into_bytes()),
        ("a truncated file", bytes[..bytes.len() / 2].to_vec()),
        ("another key", text.replacen(&store_key(c, &p), "0000", 1).into_bytes()),
    ] {
        std::fs::write(&file, &b).unwrap();
        let (store, why) = MoveStore::open(c, &p, dir.path());
        assert!(store.is_empty() && why.is_some(), "{what}: refused");
        let (mut e, _) = engine(c, &p, dir.path());
        let fresh = e.model().unwrap();
        assert!(e.timing().planned > 0, "{what}: planned afresh");
        assert_eq!(bits(&fresh), bits(&first), "{what}");
        e.save().unwrap();
        let (store, why) = MoveStore::open(c, &p, dir.path());
        assert!(why.is_none() && !store.is_empty(), "{what}: the rewritten store is whole");
    }
}

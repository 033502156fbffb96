use std::collections::HashMap;

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

use super::test_support::tetra;
use super::*;

#[test]
fn weights_are_respected() {
    let c = Corpus::new(vec![
        (tetra("a"), 1.0),
        (tetra("zero"), 0.0),
        (tetra("b"), 3.0),
    ])
    .unwrap();
    let mut rng = Pcg64Mcg::seed_from_u64(1);
    let mut counts: HashMap<String, usize> = HashMap::new();
    for _ in 0..2000 {
        let d = c.draw_named(&mut rng).unwrap();
        assert_eq!(d.mesh.triangles.len(), 4);
        *counts.entry(d.name).or_default() += 1;
    }
    let a = counts.get("a").copied().unwrap_or(0);
    let b = counts.get("b").copied().unwrap_or(0);
    // Binomial(2000, 1/4): mean 500, sd 19.4; ±80 is over 4 sd.
    assert!((a as i64 - 500).abs() < 80 && a + b == 2000, "{counts:?}");
    assert!(
        !counts.contains_key("zero"),
        "a zero-weight entry was drawn: {counts:?}"
    );
    assert_eq!(c.probability(2), Some(0.75));
    // Parsed once per entry, then served from the cache.
    assert_eq!(c.cached_count(), 2);
}

#[test]
fn bad_weights_and_empty_corpora_are_errors() {
    assert_eq!(Corpus::new(vec![]).unwrap_err(), CorpusError::Empty);
    let zero = Corpus::new(vec![(tetra("a"), 0.0), (tetra("b"), 0.0)]).unwrap_err();
    assert_eq!(zero, CorpusError::AllZeroWeights { count: 2 });
    for w in [-1.0, f32::NAN, f32::INFINITY, -0.0001] {
        let e = Corpus::new(vec![(tetra("a"), 1.0), (tetra("bad"), w)]).unwrap_err();
        assert!(
            matches!(&e, CorpusError::InvalidWeight { index: 1, name, .. } if name == "bad"),
            "weight {w}: {e:?}"
        );
    }
    assert!(Corpus::mixed(1.5, Corpus::procedural()).is_err());
    assert!(Corpus::mixed(f32::NAN, Corpus::procedural()).is_err());
    assert!(Corpus::blend(vec![(Corpus::procedural(), -1.0)]).is_err());
    assert_eq!(Corpus::blend(vec![]).unwrap_err(), CorpusError::Empty);
}

#[test]
fn draws_are_deterministic_for_a_seed() {
    let c = Corpus::new(vec![(MeshSource::ProceduralAny, 1.0), (tetra("t"), 1.0)]).unwrap();
    let run = |seed| {
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        (0..12)
            .map(|_| c.draw_named(&mut rng).unwrap())
            .collect::<Vec<_>>()
    };
    let (a, b, other) = (run(3), run(3), run(4));
    assert_eq!(a, b);
    assert_ne!(a, other);
    assert!(a.iter().any(|d| d.name.starts_with("procedural:")) && a.iter().any(|d| d.name == "t"));
}

#[test]
fn procedural_corpus_covers_every_family() {
    let c = Corpus::default();
    assert_eq!(c.len(), ShapeFamily::ALL.len());
    let mut rng = Pcg64Mcg::seed_from_u64(8);
    let mut seen = std::collections::HashSet::new();
    for _ in 0..80 {
        let d = c.draw_named(&mut rng).unwrap();
        d.mesh.validate().unwrap();
        assert!(!d.mesh.triangles.is_empty());
        assert_eq!(Some(d.name.clone()), c.name_of(d.entry));
        seen.insert(d.name);
    }
    assert_eq!(seen.len(), ShapeFamily::ALL.len(), "{seen:?}");
    assert_eq!(c.validate(), vec![], "procedural entries need no parsing");
    assert_eq!(c.cached_count(), 0);
}

#[test]
fn mixed_gives_the_procedural_share() {
    let files = Corpus::new(vec![(tetra("a"), 2.0), (tetra("b"), 6.0)]).unwrap();
    let c = Corpus::mixed(0.25, files).unwrap();
    assert_eq!(c.len(), 10);
    let procedural: f64 = (0..c.len())
        .filter(|&i| c.entries().get(i).is_some_and(|(s, _)| !s.is_parsed()))
        .filter_map(|i| c.probability(i))
        .sum();
    assert!((procedural - 0.25).abs() < 1e-6, "{procedural}");
    let b = c
        .entries()
        .iter()
        .position(|(s, _)| s.name() == "b")
        .unwrap();
    assert!((c.probability(b).unwrap() - 0.75 * 0.75).abs() < 1e-6);
}

#[test]
fn corpus_is_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<Corpus>();
    check::<MeshSource>();
    check::<CorpusError>();
}

//! The shipped data file is the conversion of the osim model, and its figures are the osim's.
//! Needs `../shared/neck/Mortensen2014_rigidTorso.osim` (or `MYOFACE_SHARED`); without it the
//! tests say so and pass, since the shipped file is all the crate uses.

use myoface_neck::data::NeckData;

#[path = "../../../tests/support/shared.rs"]
mod shared;

fn osim() -> Option<String> {
    let path = shared::shared_with(&["neck"])?.join("neck/Mortensen2014_rigidTorso.osim");
    match std::fs::read_to_string(&path) {
        Ok(t) => Some(t),
        Err(e) => {
            eprintln!(
                "skipped: {} is not readable ({e}); set MYOFACE_SHARED to the shared data folder",
                path.display()
            );
            None
        }
    }
}

/// The text of `<tag>` inside the first element `<kind name="name">` of the XML, found by
/// plain string search (independent of the converter's XML parsing).
fn field(xml: &str, kind: &str, name: &str, tag: &str) -> f64 {
    let start = xml
        .find(&format!("<{kind} name=\"{name}\">"))
        .unwrap_or_else(|| panic!("{kind} {name} not in the osim"));
    let end = start + xml[start..].find(&format!("</{kind}>")).unwrap();
    let block = &xml[start..end];
    let open = format!("<{tag}>");
    let a = block
        .find(&open)
        .unwrap_or_else(|| panic!("{name} has no {tag}"))
        + open.len();
    let b = a + block[a..].find('<').unwrap();
    block[a..b]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

#[test]
fn shipped_file_is_the_conversion() {
    let Some(xml) = osim() else { return };
    let converted = myoface_neck::osim::convert(&xml).unwrap().to_json();
    let shipped = myoface_neck::data::DEFAULT_JSON.trim_end();
    if let Some((line, (a, b))) = converted
        .lines()
        .zip(shipped.lines())
        .enumerate()
        .find(|(_, (a, b))| a != b)
    {
        panic!(
            "the shipped file differs from the conversion at line {}: `{b}` vs `{a}`; rerun the conversion (see the crate docs)",
            line + 1
        );
    }
    assert_eq!(converted.lines().count(), shipped.lines().count());
    assert_eq!(
        myoface_neck::osim::convert(&xml).unwrap(),
        NeckData::default_model()
    );
}

#[test]
fn figures_match_the_osim() {
    let Some(xml) = osim() else { return };
    let data = NeckData::default_model();
    assert_eq!(data.muscles.len(), 72);
    assert_eq!(data.joints.len(), 8);
    for m in &data.muscles {
        let k = "Millard2012EquilibriumMuscle";
        assert_eq!(
            m.max_isometric_force,
            field(&xml, k, &m.name, "max_isometric_force"),
            "{}",
            m.name
        );
        assert_eq!(
            m.optimal_fiber_length,
            field(&xml, k, &m.name, "optimal_fiber_length"),
            "{}",
            m.name
        );
        assert_eq!(
            m.tendon_slack_length,
            field(&xml, k, &m.name, "tendon_slack_length"),
            "{}",
            m.name
        );
        assert_eq!(
            m.pennation_angle,
            field(&xml, k, &m.name, "pennation_angle_at_optimal"),
            "{}",
            m.name
        );
    }
    for b in &data.bodies {
        assert_eq!(b.mass, field(&xml, "Body", &b.name, "mass"), "{}", b.name);
        assert_eq!(
            b.mass_center[0],
            field(&xml, "Body", &b.name, "mass_center"),
            "{}",
            b.name
        );
        assert_eq!(
            b.inertia[0],
            field(&xml, "Body", &b.name, "inertia"),
            "{}",
            b.name
        );
    }
    // Joint ranges: the head's range is the independent coordinates' range (pitch2 + pitch1).
    let pitch_hi: f64 = data.joints.iter().map(|j| j.range_max[2]).sum();
    let expected = 0.837_758_040_957 + 0.418_879_020_479;
    assert!(
        (pitch_hi - expected).abs() < 1e-3,
        "{pitch_hi} vs {expected}"
    );
    let first = &data.muscles[0];
    assert_eq!(first.name, "digastric_post");
    assert_eq!(first.path[1].body, "cerv3");
    assert_eq!(first.path[1].location[0], 0.025_351_601_327_317_55);
}

//! Every WGSL file in `shaders/` parses and validates with naga, so a broken shader fails the
//! suite without a GPU.

#[test]
fn every_shader_validates() {
    let dir = std::path::Path::new(
        &std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into()),
    )
    .join("shaders");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).expect("shaders/ exists") {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "wgsl") {
            continue;
        }
        let source = std::fs::read_to_string(&path).unwrap();
        let module = naga::front::wgsl::parse_str(&source)
            .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&source)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&source)));
        count += 1;
    }
    assert!(count >= 2, "expected the WGSL files in {}", dir.display());
}

/// The tissue kernel's structs have the byte layout of the records the host writes into them
/// (`myoface_tissue::layout`): the uniforms member by member, in order and at the same offsets,
/// and every per-node, per-prism and per-muscle record at the same size. A member added on one
/// side only, or two swapped, fails here rather than as wrong numbers on the GPU.
#[test]
fn the_tissue_kernels_structs_match_the_hosts_records() {
    use myoface::tissue::layout::{MuscleRecord, NodeRecord, Prism, StepUniforms};
    use std::mem::{offset_of, size_of};
    let source = include_str!("../shaders/tissue_step.wgsl");
    let module = naga::front::wgsl::parse_str(source).expect("the kernel parses");
    let layout = |name: &str| -> (Vec<(String, usize)>, usize) {
        module
            .types
            .iter()
            .find_map(|(_, t)| match &t.inner {
                naga::TypeInner::Struct { members, span } if t.name.as_deref() == Some(name) => {
                    let members = members
                        .iter()
                        .map(|m| (m.name.clone().unwrap_or_default(), m.offset as usize))
                        .collect();
                    Some((members, *span as usize))
                }
                _ => None,
            })
            .unwrap_or_else(|| panic!("the kernel has no struct {name}"))
    };
    let pad = offset_of!(StepUniforms, pad);
    let expected: Vec<(String, usize)> = [
        ("node_count", offset_of!(StepUniforms, node_count)),
        ("mode", offset_of!(StepUniforms, mode)),
        ("critical_strain", offset_of!(StepUniforms, critical_strain)),
        ("velocity_keep", offset_of!(StepUniforms, velocity_keep)),
        ("dt", offset_of!(StepUniforms, dt)),
        (
            "mass_per_stiffness",
            offset_of!(StepUniforms, mass_per_stiffness),
        ),
        ("max_speed", offset_of!(StepUniforms, max_speed)),
        ("move_weight", offset_of!(StepUniforms, move_weight)),
        ("barrier_start", offset_of!(StepUniforms, barrier_start)),
        ("barrier_gain", offset_of!(StepUniforms, barrier_gain)),
        ("barrier_floor", offset_of!(StepUniforms, barrier_floor)),
        (
            "contact_tolerance",
            offset_of!(StepUniforms, contact_tolerance),
        ),
        ("sphincter_soft", offset_of!(StepUniforms, sphincter_soft)),
        ("pad0", pad),
        ("pad1", pad + 4),
        ("pad2", pad + 8),
    ]
    .into_iter()
    .map(|(n, o)| (n.to_string(), o))
    .collect();
    let (uniforms, span) = layout("Uniforms");
    assert_eq!(
        uniforms, expected,
        "the kernel's Uniforms against StepUniforms"
    );
    assert_eq!(span, size_of::<StepUniforms>(), "Uniforms' size");
    for (name, size) in [
        ("Node", size_of::<NodeRecord>()),
        ("Prism", size_of::<Prism>()),
        ("Muscle", size_of::<MuscleRecord>()),
    ] {
        assert_eq!(
            layout(name).1,
            size,
            "the kernel's {name} against its record"
        );
    }
}

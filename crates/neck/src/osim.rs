//! Conversion of the OpenSim head-neck model (`Mortensen2014_rigidTorso.osim`, OpenSim 4 XML)
//! into the project's [`NeckData`].
//!
//! What carries over and how:
//! - Bodies `cerv7` .. `cerv1`, `skull`: mass, mass centre and inertia as they are. The `jaw`
//!   (massless, welded to the skull) is dropped.
//! - The torso: `spine` with everything welded to it (`ribcage`, scapulae, clavicles) is the
//!   fixed base; muscle points on the welded bodies are moved into the spine frame through the
//!   weld joints' offset frames (OpenSim orientations are body-fixed X-Y-Z Euler angles).
//! - Joints: the eight cervical CustomJoints. Their centres are the offset frames' translations.
//!   The osim moves all levels together through coupling constraints (each level's rotation is a
//!   fixed share of one independent coordinate per axis for C7-C2 and one for C2-skull); here
//!   each level is a free three-degree-of-freedom joint, and its range about each axis is its
//!   share of the independent coordinate's range. The small coupled translations of the osim
//!   (MultiplierFunctions of constant 0) are zero and dropped.
//! - Passive stiffness and damping per joint: the osim's BushingForces between the same bodies.
//! - Muscles: the 72 Millard2012EquilibriumMuscles' maximum isometric force, optimal fibre
//!   length, tendon slack length, pennation angle and path points (the file has no wrap objects
//!   and no moving or conditional points). The osim ignores tendon compliance for all of them,
//!   and so does this model. The Millard curves themselves are not carried over: the muscle
//!   model documents the curves it uses.
//! - Gravity: the model's gravity, with the torso upright (the osim's ground joint at 0).

use std::collections::HashMap;

use glam::{DMat3, DVec3};
use roxmltree::{Document, Node};

use crate::NeckError;
use crate::data::{BASE, BodyData, JointData, MuscleData, NeckData, PathPointData};

/// The cervical joints from T1 up, as named in the osim.
pub const JOINT_NAMES: [&str; 8] = [
    "auxt1jnt", "aux7jnt", "aux6jnt", "aux5jnt", "aux4jnt", "aux3jnt", "aux2jnt", "aux1jnt",
];

fn err(m: impl Into<String>) -> NeckError {
    NeckError::Osim(m.into())
}

fn child<'a>(n: Node<'a, 'a>, tag: &str) -> Option<Node<'a, 'a>> {
    n.children().find(|c| c.has_tag_name(tag))
}

fn text<'a>(n: Node<'a, 'a>, tag: &str) -> Result<&'a str, NeckError> {
    child(n, tag)
        .and_then(|c| c.text())
        .map(str::trim)
        .ok_or_else(|| {
            err(format!(
                "<{}> {:?} has no <{tag}>",
                n.tag_name().name(),
                n.attribute("name")
            ))
        })
}

fn numbers(s: &str) -> Result<Vec<f64>, NeckError> {
    s.split_whitespace()
        .map(|t| {
            t.parse::<f64>()
                .map_err(|_| err(format!("`{t}` is not a number")))
        })
        .collect()
}

fn vec3(n: Node, tag: &str) -> Result<[f64; 3], NeckError> {
    let v = numbers(text(n, tag)?)?;
    v.try_into()
        .map_err(|_| err(format!("<{tag}> needs three numbers")))
}

fn number(n: Node, tag: &str) -> Result<f64, NeckError> {
    text(n, tag)?
        .parse()
        .map_err(|_| err(format!("<{tag}> is not a number")))
}

/// OpenSim's body-fixed X-Y-Z rotation.
fn xyz_rotation(o: [f64; 3]) -> DMat3 {
    DMat3::from_rotation_x(o[0]) * DMat3::from_rotation_y(o[1]) * DMat3::from_rotation_z(o[2])
}

/// Reads the two offset frames of a joint: (parent body, parent frame), (child body, frame).
fn joint_frames<'a>(joint: Node<'a, 'a>) -> Result<[(String, DVec3, DMat3); 2], NeckError> {
    let frames: HashMap<&str, Node> = joint
        .descendants()
        .filter(|n| n.has_tag_name("PhysicalOffsetFrame"))
        .filter_map(|n| n.attribute("name").map(|a| (a, n)))
        .collect();
    let read = |socket: &str| -> Result<(String, DVec3, DMat3), NeckError> {
        let name = text(joint, socket)?;
        let f = frames
            .get(name)
            .ok_or_else(|| err(format!("joint frame {name} not found")))?;
        let body = text(*f, "socket_parent")?
            .rsplit('/')
            .next()
            .unwrap_or_default()
            .to_owned();
        Ok((
            body,
            DVec3::from_array(vec3(*f, "translation")?),
            xyz_rotation(vec3(*f, "orientation")?),
        ))
    };
    Ok([read("socket_parent_frame")?, read("socket_child_frame")?])
}

/// Slope of a coupling or transform function through the origin (LinearFunction or a
/// two-point SimmSpline, which is a straight line).
fn slope(f: Node) -> Result<f64, NeckError> {
    match f.tag_name().name() {
        "LinearFunction" => Ok(numbers(text(f, "coefficients")?)?[0]),
        "SimmSpline" | "NaturalCubicSpline" => {
            let (x, y) = (numbers(text(f, "x")?)?, numbers(text(f, "y")?)?);
            let line = x.len() == y.len()
                && x.len() >= 2
                && x.iter()
                    .zip(&y)
                    .all(|(a, b)| (b - a * y[0] / x[0]).abs() < 1e-9);
            if !line {
                return Err(err("a coupling spline is not a line through 0"));
            }
            Ok(y[0] / x[0])
        }
        other => Err(err(format!("unsupported coupling function {other}"))),
    }
}

/// Converts the osim XML text into the project's model.
pub fn convert(xml: &str) -> Result<NeckData, NeckError> {
    let doc = Document::parse(xml).map_err(|e| err(format!("XML: {e}")))?;
    let model = doc
        .descendants()
        .find(|n| n.has_tag_name("Model"))
        .ok_or_else(|| err("no <Model>"))?;
    let objects = |set: &str| -> Result<Vec<Node>, NeckError> {
        let s = child(model, set).ok_or_else(|| err(format!("no <{set}>")))?;
        let o = child(s, "objects").ok_or_else(|| err(format!("<{set}> has no <objects>")))?;
        Ok(o.children().filter(|n| n.is_element()).collect())
    };
    let bodies_xml = objects("BodySet")?;
    let joints_xml = objects("JointSet")?;
    let forces_xml = objects("ForceSet")?;
    let constraints_xml = objects("ConstraintSet").unwrap_or_default();

    // Coordinates: range of each independent coordinate, and dependent -> (independent, slope).
    let mut ranges: HashMap<String, [f64; 2]> = HashMap::new();
    for j in &joints_xml {
        for c in j.descendants().filter(|n| n.has_tag_name("Coordinate")) {
            let r = numbers(text(c, "range")?)?;
            ranges.insert(
                c.attribute("name").unwrap_or_default().to_owned(),
                [r[0], r[1]],
            );
        }
    }
    let mut couplings: HashMap<String, (String, f64)> = HashMap::new();
    for c in constraints_xml
        .iter()
        .filter(|n| n.has_tag_name("CoordinateCouplerConstraint"))
    {
        let f = child(*c, "coupled_coordinates_function")
            .and_then(|f| f.children().find(|n| n.is_element()))
            .ok_or_else(|| err("coupler without a function"))?;
        couplings.insert(
            text(*c, "dependent_coordinate_name")?.to_owned(),
            (
                text(*c, "independent_coordinate_names")?.to_owned(),
                slope(f)?,
            ),
        );
    }

    // The torso: frames of bodies welded to the spine, as (rotation, translation) into it.
    let mut base_frames: HashMap<String, (DMat3, DVec3)> = HashMap::new();
    base_frames.insert("spine".into(), (DMat3::IDENTITY, DVec3::ZERO));
    for j in joints_xml.iter().filter(|n| n.has_tag_name("WeldJoint")) {
        let [(pb, pt, pr), (cb, ct, cr)] = joint_frames(*j)?;
        if pb == "spine" {
            // p_spine = pt + pr * cr^T * (p_child - ct)
            let r = pr * cr.transpose();
            base_frames.insert(cb, (r, pt - r * ct));
        }
    }

    let body_names: Vec<&str> = vec![
        "cerv7", "cerv6", "cerv5", "cerv4", "cerv3", "cerv2", "cerv1", "skull",
    ];
    let mut bodies = Vec::new();
    for name in &body_names {
        let b = bodies_xml
            .iter()
            .find(|n| n.attribute("name") == Some(name))
            .ok_or_else(|| err(format!("no body {name}")))?;
        let inertia: [f64; 6] = numbers(text(*b, "inertia")?)?
            .try_into()
            .map_err(|_| err("inertia needs six numbers"))?;
        bodies.push(BodyData {
            name: (*name).to_owned(),
            mass: number(*b, "mass")?,
            mass_center: vec3(*b, "mass_center")?,
            inertia,
        });
    }

    let bushings: Vec<Node> = forces_xml
        .iter()
        .copied()
        .filter(|n| n.has_tag_name("BushingForce"))
        .collect();
    let mut joints = Vec::new();
    for (i, name) in JOINT_NAMES.iter().enumerate() {
        let j = joints_xml
            .iter()
            .find(|n| n.attribute("name") == Some(name))
            .ok_or_else(|| err(format!("no joint {name}")))?;
        let [(pb, pt, pr), (cb, ct, cr)] = joint_frames(*j)?;
        let expected_parent = if i == 0 { "spine" } else { body_names[i - 1] };
        if pb != expected_parent || cb != body_names[i] {
            return Err(err(format!("joint {name} connects {pb} to {cb}")));
        }
        if !(pr.abs_diff_eq(DMat3::IDENTITY, 1e-12) && cr.abs_diff_eq(DMat3::IDENTITY, 1e-12)) {
            return Err(err(format!(
                "joint {name}: rotated joint frames are not supported"
            )));
        }
        let (mut lo, mut hi) = ([0.0; 3], [0.0; 3]);
        for axis in j.descendants().filter(|n| n.has_tag_name("TransformAxis")) {
            if !axis
                .attribute("name")
                .unwrap_or_default()
                .starts_with("rotation")
            {
                continue;
            }
            let dir = numbers(text(axis, "axis")?)?;
            let k = dir
                .iter()
                .position(|v| (v - 1.0).abs() < 1e-12)
                .ok_or_else(|| err(format!("joint {name}: rotation axes must be x, y or z")))?;
            let coordinate = text(axis, "coordinates")?;
            let f = axis
                .children()
                .rfind(|n| n.is_element())
                .ok_or_else(|| err("transform axis without function"))?;
            let mut s = slope(f)?;
            let mut independent = coordinate.to_owned();
            if let Some((ind, c)) = couplings.get(coordinate) {
                s *= c;
                independent = ind.clone();
            }
            let r = ranges
                .get(&independent)
                .ok_or_else(|| err(format!("no range for coordinate {independent}")))?;
            let (a, b) = (s * r[0], s * r[1]);
            lo[k] = a.min(b);
            hi[k] = a.max(b);
        }
        let parent_body = if i == 0 { "spine" } else { body_names[i - 1] };
        let bushing = bushings
            .iter()
            .find(|b| {
                text(**b, "socket_frame1").ok() == Some(&format!("/bodyset/{parent_body}"))
                    && text(**b, "socket_frame2").ok()
                        == Some(&format!("/bodyset/{}", body_names[i]))
            })
            .ok_or_else(|| err(format!("no bushing for joint {name}")))?;
        joints.push(JointData {
            name: (*name).to_owned(),
            parent: if i == 0 {
                BASE.to_owned()
            } else {
                parent_body.to_owned()
            },
            child: body_names[i].to_owned(),
            location_in_parent: pt.to_array(),
            location_in_child: ct.to_array(),
            range_min: lo,
            range_max: hi,
            stiffness: vec3(*bushing, "rotational_stiffness")?,
            damping: vec3(*bushing, "rotational_damping")?,
        });
    }

    let mut muscles = Vec::new();
    for m in forces_xml
        .iter()
        .filter(|n| n.has_tag_name("Millard2012EquilibriumMuscle"))
    {
        let mut path = Vec::new();
        let points = m
            .descendants()
            .find(|n| n.has_tag_name("PathPointSet"))
            .ok_or_else(|| err("muscle without path"))?;
        for p in points.descendants().filter(|n| n.is_element()) {
            match p.tag_name().name() {
                "PathPoint" => {}
                "ConditionalPathPoint" | "MovingPathPoint" => {
                    return Err(err(format!(
                        "{}: {} is not supported",
                        m.attribute("name").unwrap_or(""),
                        p.tag_name().name()
                    )));
                }
                _ => continue,
            }
            let body = text(p, "socket_parent_frame")?
                .rsplit('/')
                .next()
                .unwrap_or_default();
            let loc = DVec3::from_array(vec3(p, "location")?);
            let (body, loc) = match base_frames.get(body) {
                Some((r, t)) => (BASE.to_owned(), *r * loc + *t),
                None if body_names.contains(&body) => (body.to_owned(), loc),
                None => return Err(err(format!("muscle point on unknown body {body}"))),
            };
            path.push(PathPointData {
                body,
                location: loc.to_array(),
            });
        }
        muscles.push(MuscleData {
            name: m.attribute("name").unwrap_or_default().to_owned(),
            max_isometric_force: number(*m, "max_isometric_force")?,
            optimal_fiber_length: number(*m, "optimal_fiber_length")?,
            tendon_slack_length: number(*m, "tendon_slack_length")?,
            pennation_angle: number(*m, "pennation_angle_at_optimal")?,
            path,
        });
    }

    let data = NeckData {
        source: "Mortensen2014_rigidTorso.osim (kinematicPassengerModel, MIT; the neck of \
                 Mortensen, Vasavada and Merryweather, PLoS ONE 2018)"
            .to_owned(),
        gravity: vec3(model, "gravity")?,
        bodies,
        joints,
        muscles,
    };
    data.validate()?;
    Ok(data)
}

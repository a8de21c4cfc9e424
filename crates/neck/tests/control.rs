//! Control: the head held upright, step targets reached, an impulse recovered, tone stiffening
//! the neck; the controllers' rates; activations bounded; bad targets refused or clamped.

use glam::DVec3;
use myoface_neck::control::{ControlParams, HeadTarget, head_range};
use myoface_neck::data::NeckData;
use myoface_neck::plant::PlantParams;
use myoface_neck::sim::{Neck, sample_count};

fn neck(control: ControlParams) -> Neck {
    Neck::new(&NeckData::default_model(), PlantParams::default(), control)
}

/// Angle between the head's orientation and a target, degrees (by the Euler components).
fn error_deg(head: [f64; 3], t: HeadTarget) -> f64 {
    let d = [head[0] - t.yaw, head[1] - t.pitch, head[2] - t.roll];
    d.iter().map(|v| v * v).sum::<f64>().sqrt().to_degrees()
}

#[test]
fn upright_posture_is_held_under_gravity() {
    let mut n = neck(ControlParams::default());
    let mut worst = 0f64;
    n.run(10.0, 0.01, |s| {
        worst = worst.max(error_deg(s.head, HeadTarget::NEUTRAL))
    })
    .unwrap();
    println!("largest deviation from upright over 10 s: {worst:.3} deg");
    assert!(worst <= 1.0, "{worst}");
}

#[test]
fn step_targets_are_reached_quickly_without_much_overshoot() {
    for (axis, deg) in [
        (0, 40.0),
        (0, -40.0),
        (1, 30.0),
        (1, -30.0),
        (2, 20.0),
        (2, -20.0),
    ] {
        let mut a = [0.0; 3];
        a[axis] = deg;
        let target = HeadTarget::degrees(a[0], a[1], a[2]);
        let mut n = neck(ControlParams::default());
        n.set_target(target).unwrap();
        let (mut settled, mut overshoot, mut bounded) = (0f64, 0f64, true);
        n.run(1.5, 0.001, |s| {
            if error_deg(s.head, target) > 2.0 {
                settled = s.time;
            }
            overshoot = overshoot.max((s.head[axis].to_degrees() - deg) / deg);
            bounded &= s.activations.iter().all(|a| (0.0..=1.0).contains(a));
        })
        .unwrap();
        println!(
            "{} {deg:+} deg: within 2 deg from {settled:.3} s on, overshoot {:.1}%",
            ["yaw", "pitch", "roll"][axis],
            overshoot * 100.0
        );
        assert!(settled <= 0.6, "settles by 0.6 s: {settled}");
        assert!(overshoot <= 0.15, "overshoot {overshoot}");
        assert!(bounded, "activations stay in [0, 1]");
    }
}

/// Peak deflection (deg) from the posture before a 1 N s forward push on the head, and when
/// the head is back within 0.5 degrees of it for good (s after the push).
fn push(tone: f64) -> (f64, f64) {
    let mut n = neck(ControlParams {
        tone,
        ..Default::default()
    });
    n.run(0.5, 0.01, |_| {}).unwrap();
    let [yaw, pitch, roll] = n.plant.head_orientation();
    let before = HeadTarget { yaw, pitch, roll };
    let t0 = n.plant.time;
    // 200 N for 5 ms at the skull's centre of mass, forward.
    n.plant.head_push = Some((DVec3::new(200.0, 0.0, 0.0), t0 + 0.005));
    let (mut peak, mut back) = (0f64, 0f64);
    n.run(1.5, 0.001, |s| {
        let e = error_deg(s.head, before);
        peak = peak.max(e);
        if e > 0.5 {
            back = s.time - t0;
        }
    })
    .unwrap();
    (peak, back)
}

#[test]
fn an_impulse_is_recovered_and_tone_stiffens_the_neck() {
    let (peak, back) = push(ControlParams::default().tone);
    let (peak_toned, back_toned) = push(0.15);
    println!(
        "1 N s push: peak {peak:.2} deg, back within 0.5 deg after {back:.3} s; with tone 0.15: peak {peak_toned:.2} deg, back after {back_toned:.3} s"
    );
    assert!(peak > 1.0, "the push moves the head: {peak}");
    assert!(back <= 0.5, "recovered within 0.5 s: {back}");
    assert!(peak_toned < peak, "more tone, less deflection");
}

#[test]
fn bad_targets_are_refused_or_clamped() {
    let mut n = neck(ControlParams::default());
    let e = n
        .set_target(HeadTarget {
            yaw: f64::NAN,
            pitch: 0.0,
            roll: 0.0,
        })
        .unwrap_err();
    assert!(e.to_string().contains("not finite"), "{e}");
    let (lo, hi) = head_range(&n.plant);
    let t = n
        .set_target(HeadTarget::degrees(170.0, -170.0, 0.0))
        .unwrap();
    assert_eq!(t.yaw, hi.y);
    assert_eq!(t.pitch, lo.z);
    println!(
        "head range: yaw {:.1}..{:.1}, pitch {:.1}..{:.1}, roll {:.1}..{:.1} deg",
        lo.y.to_degrees(),
        hi.y.to_degrees(),
        lo.z.to_degrees(),
        hi.z.to_degrees(),
        lo.x.to_degrees(),
        hi.x.to_degrees()
    );
    let mut finite = true;
    n.run(1.0, 0.01, |s| {
        finite &= s.head.iter().all(|v| v.is_finite())
    })
    .unwrap();
    assert!(finite);
    // At the edge of the range, every muscle force is finite and a pull.
    let k = n.plant.body.kinematics(n.plant.state());
    let states = n.plant.muscle_states(&k);
    assert!(
        states
            .iter()
            .all(|m| m.force.is_finite() && m.force >= 0.0 && m.length > 0.0)
    );
    let strongest = states.iter().map(|m| m.force).fold(0.0, f64::max);
    println!("strongest muscle force at the range's edge: {strongest:.1} N");
}

/// A trace's samples fall on the physics steps (0.25 ms) nearest each multiple of the period
/// asked for, so they keep to the rate: at 3 Hz, 1333 and 2667 steps in, not every 1333 steps
/// (which ended a 1 s run with samples at 0.99975 s and 1 s).
#[test]
fn samples_fall_at_the_steps_nearest_each_period() {
    let mut n = neck(ControlParams::default());
    let mut times = Vec::new();
    n.run(1.0, 1.0 / 3.0, |s| times.push(s.time)).unwrap();
    let expected = [0.0, 0.33325, 0.66675, 1.0];
    assert_eq!(times.len(), expected.len(), "{times:?}");
    for (t, e) in times.iter().zip(expected) {
        assert!((t - e).abs() < 1e-9, "{times:?}");
    }
    // `sample_count`, by which the CLI counts a trace's rows before it runs, is the run's
    // samples: 1.1 s at 100 per s had been counted as 112 rows (1 + the ceiling
    // of 110.00000000000001), where the run gives 111.
    let dt = PlantParams::default().dt;
    for (duration, rate) in [(1.1, 100.0), (1.0, 3.0), (0.00025, 4000.0), (0.3, 7.0)] {
        let mut samples = 0;
        n.run(duration, 1.0 / rate, |_| samples += 1).unwrap();
        let counted = sample_count(duration, 1.0 / rate, dt);
        assert_eq!(counted, samples, "{duration} s at {rate} per s");
    }
    let mut samples = 0;
    n.run(1.1, 0.01, |_| samples += 1).unwrap();
    assert_eq!(samples, 111);
}

/// The rates of design section 6: physics and reflex every 0.25 ms step (4 kHz), the
/// voluntary controller every 40 ms (25 Hz), during a turn.
#[test]
fn voluntary_at_25_hz_reflex_and_physics_at_4_khz() {
    let mut n = neck(ControlParams::default());
    assert_eq!(n.plant.params.dt, 0.00025);
    n.set_target(HeadTarget::degrees(30.0, 0.0, 0.0)).unwrap();
    let (t0, ticks0) = (n.plant.time, n.controller.voluntary_ticks());
    let mut last = n.controller.excitation.clone();
    let mut changed_steps = 0;
    for _ in 0..4000 {
        n.step();
        if n.controller.excitation != last {
            changed_steps += 1;
        }
        last.clone_from(&n.controller.excitation);
    }
    assert!((n.plant.time - t0 - 1.0).abs() < 1e-9, "4000 steps are 1 s");
    assert_eq!(
        n.controller.voluntary_ticks() - ticks0,
        25,
        "voluntary ticks in 1 s"
    );
    // The reflex answers every step: the excitations change at (nearly) every one of them.
    assert!(
        changed_steps >= 3990,
        "excitations changed at {changed_steps} of 4000 steps"
    );
}

/// A target past what the muscles hold is approached and held short of it, not lost: with an
/// unbounded correction yaw 60 reached 53 degrees, then fell away (4 s later at yaw 3.3,
/// pitch 24.4, roll 9.9). Combined targets that need large corrections are still held.
#[test]
fn a_target_past_the_muscles_reach_is_held_short_of_it_and_combined_ones_are_held() {
    let mut n = neck(ControlParams::default());
    let t = n.set_target(HeadTarget::degrees(60.0, 0.0, 0.0)).unwrap();
    let (mut lowest, mut tilt, mut at_4) = (f64::INFINITY, 0.0f64, 0.0);
    n.run(8.0, 0.05, |s| {
        if s.time >= 1.0 {
            lowest = lowest.min(s.head[0].to_degrees());
            tilt = tilt.max(s.head[1].abs().max(s.head[2].abs()).to_degrees());
        }
        if (s.time - 4.0).abs() < 1e-6 {
            at_4 = s.head[0].to_degrees();
        }
    })
    .unwrap();
    let end = n.sample().head[0].to_degrees();
    println!("yaw 60: at least {lowest:.2} after 1 s, {at_4:.2} at 4 s, {end:.2} at 8 s");
    assert!(lowest >= 45.0, "the head keeps its yaw: {lowest}");
    assert!(tilt <= 2.0, "and does not fall into pitch or roll: {tilt}");
    assert!(
        (end - at_4).abs() <= 1.0,
        "and stays: {at_4} at 4 s, {end} at 8 s"
    );
    assert!(end < t.yaw.to_degrees(), "short of the target");
    for a in [
        [60.0, -55.0, 35.0],
        [30.0, -55.0, -35.0],
        [45.0, -40.0, -35.0],
    ] {
        let mut n = neck(ControlParams::default());
        let t = n.set_target(HeadTarget::degrees(a[0], a[1], a[2])).unwrap();
        n.run(8.0, 1.0, |_| {}).unwrap();
        let e = error_deg(n.sample().head, t);
        println!("{a:?}: {e:.3} deg off at 8 s");
        assert!(e <= 0.5, "{a:?} is held: {e} deg off");
    }
}

/// Settings out of range are refused by `run` before any step, naming the field; they used to
/// run, a NaN tone turning every muscle off while the head sagged to pitch -35 degrees.
#[test]
fn out_of_range_settings_and_runs_are_refused() {
    for (control, field) in [
        (
            ControlParams {
                tone: f64::NAN,
                ..Default::default()
            },
            "tone",
        ),
        (
            ControlParams {
                kp: f64::NAN,
                ..Default::default()
            },
            "kp",
        ),
        (
            ControlParams {
                voluntary_rate: -25.0,
                ..Default::default()
            },
            "voluntary_rate",
        ),
        (
            ControlParams {
                effort: -1.0,
                ..Default::default()
            },
            "effort",
        ),
        (
            ControlParams {
                tone: 5.0,
                ..Default::default()
            },
            "tone",
        ),
    ] {
        let mut n = neck(control);
        let e = n.run(0.1, 0.01, |_| {}).unwrap_err().to_string();
        assert!(e.contains(&format!("controller setting {field} =")), "{e}");
        assert!(e.contains("expected"), "the range is named: {e}");
        assert_eq!(n.plant.time, 0.0, "no step taken");
    }
    // A NaN activation set by hand is found in the first sample, before it is handed on.
    let mut n = neck(ControlParams::default());
    n.plant.activation[0] = f64::NAN;
    let mut handed = 0;
    let e = n.run(0.05, 0.01, |_| handed += 1).unwrap_err().to_string();
    assert!(e.contains("non-finite at t = 0.0000 s"), "{e}");
    assert_eq!(handed, 0);
    // The longest step allowed still holds a target; a longer one is refused.
    let plant = PlantParams {
        dt: PlantParams::MAX_DT,
        ..Default::default()
    };
    let mut n = Neck::new(&NeckData::default_model(), plant, ControlParams::default());
    let target = HeadTarget::degrees(30.0, 0.0, 0.0);
    n.set_target(target).unwrap();
    n.run(2.0, 0.1, |_| {}).unwrap();
    let off = error_deg(n.sample().head, target);
    assert!(
        off < 1.0,
        "at dt {} the head ends {off} degrees off",
        PlantParams::MAX_DT
    );
    for dt in [f64::NAN, -1.0, 0.0, 0.0021, 1.0] {
        let plant = PlantParams {
            dt,
            ..Default::default()
        };
        let mut n = Neck::new(&NeckData::default_model(), plant, ControlParams::default());
        let e = n.run(0.1, 0.01, |_| {}).unwrap_err().to_string();
        assert!(e.contains("plant setting dt ="), "{e}");
    }
    let mut n = neck(ControlParams::default());
    for (duration, every) in [
        (f64::INFINITY, 0.01),
        (-1.0, 0.01),
        (1.0, 0.0),
        (1.0, f64::NAN),
    ] {
        let e = n.run(duration, every, |_| {}).unwrap_err().to_string();
        assert!(e.contains("must be finite"), "{e}");
    }
    let e = n.run(1e300, 0.01, |_| {}).unwrap_err().to_string();
    assert!(e.contains("steps, more than"), "{e}");
}

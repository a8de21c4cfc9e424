//! `myoface neck` as a user runs it: the trace, the plot and bad targets.

mod common;

use common::myoface;

fn scratch(name: &str) -> common::Scratch {
    common::scratch("neck", name)
}

#[test]
fn neck_writes_a_trace_and_a_plot() {
    let dir = scratch("ok");
    let (csv, png) = (dir.join("trace.csv"), dir.join("response.png"));
    let o = myoface(&[
        "neck",
        "--target",
        "yaw=30,pitch=-10",
        "--duration",
        "1.5",
        "-o",
        csv.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        &header[..4],
        ["time_s", "head_yaw_deg", "head_pitch_deg", "head_roll_deg"]
    );
    assert_eq!(header.len(), 4 + 24 + 72);
    assert!(header.contains(&"act_stern_mast_L"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 301, "200 rows per second and the start");
    let last = rows.last().unwrap();
    assert!((last[0] - 1.5).abs() < 1e-9);
    assert!(
        (last[1] - 30.0).abs() < 2.0 && (last[2] + 10.0).abs() < 2.0,
        "{:?}",
        &last[..4]
    );
    assert!(
        rows.iter()
            .all(|r| r[28..].iter().all(|a| (0.0..=1.0).contains(a)))
    );
    let image = image::open(&png).unwrap();
    assert_eq!((image.width(), image.height()), (900, 500));
    let names: Vec<_> = std::fs::read_dir(&*dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        names.len(),
        2,
        "no staging file left beside the outputs: {names:?}"
    );
}

#[test]
fn bad_targets_are_usage_errors_and_far_targets_are_clamped() {
    let dir = scratch("bad");
    let csv = dir.join("t.csv");
    for (target, message) in [
        ("yaw=nan", "not a finite angle"),
        ("tilt=10", "unknown angle `tilt`"),
        ("yaw", "not NAME=DEGREES"),
        ("yaw=abc", "not a number"),
        ("yaw=30,yaw=40", "yaw is given twice"),
    ] {
        let o = myoface(&["neck", "--target", target, "-o", csv.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{target}: {err}");
        assert!(err.contains(message), "{target}: {err}");
    }
    // Numbers out of range, negative ones given without `=` too.
    for (args, message) in [
        (["--tone", "-0.1"], "--tone -0.1: expected 0 to 1"),
        (
            ["--sample-rate", "0"],
            "--sample-rate 0: expected more than 0 and at most 4000",
        ),
        (
            ["--duration", "-1"],
            "--duration -1: expected at least one physics step",
        ),
        // Shorter than a step: the run would be the start alone.
        (
            ["--duration", "0.0001"],
            "--duration 1e-4: expected at least one physics step",
        ),
        (["--duration", "1e308"], "--duration 1e308: expected"),
        // No angle at all (an unset shell variable) had been a run toward neutral.
        (["--target", ""], "--target `` names no angle"),
        (["--target", " , "], "--target ` , ` names no angle"),
    ] {
        let o = myoface(&[&["neck", "-o", csv.to_str().unwrap()], &args[..]].concat());
        let target = args.join(" ");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{target}: {err}");
        assert!(err.contains(message), "{target}: {err}");
    }
    // A trace too long to hold: refused at once, naming the rows, the row at 0 s counted (250 s
    // at 4000 rows a second had been let through with 1,000,001 rows).
    for (duration, rows) in [("600", 2_400_001), ("250", 1_000_001)] {
        let o = myoface(&[
            "neck",
            "-o",
            csv.to_str().unwrap(),
            "--duration",
            duration,
            "--sample-rate",
            "4000",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains(&format!("is {rows} rows, more than the 1000000")),
            "{err}"
        );
    }
    assert!(!csv.exists(), "nothing written on bad input");
    let o = myoface(&[
        "neck",
        "--target",
        "yaw=120",
        "--duration",
        "0.2",
        "-o",
        csv.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("target clamped to the neck's range: yaw 65.1"),
        "{err}"
    );
    // In 0.2 s the head is not there yet, and the run says so.
    assert!(err.contains("deg from its target"), "{err}");
}

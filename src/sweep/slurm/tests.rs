//! Tests of the Slurm plan and script.

use super::*;

fn plan(args: &SlurmArgs) -> Result<Plan, String> {
    Plan::new(
        args,
        "/bin/tumble".into(),
        "/w/s.ron".into(),
        "/w".into(),
        None,
        false,
    )
    .map_err(|e| e.to_string())
}

#[test]
fn slurm_time_limits_are_read_in_every_form_slurm_takes() {
    for (text, seconds) in [
        ("90", 5400),
        ("1:30", 90),
        ("01:00:00", 3600),
        ("2-12", 2 * 86_400 + 12 * 3600),
        ("1-00:30", 86_400 + 1800),
        ("7-00:00:05", 7 * 86_400 + 5),
    ] {
        assert_eq!(time_limit_seconds(text), Ok(seconds), "{text}");
    }
    for bad in [
        "",
        "1:2:3:4",
        "1h",
        "-1",
        "1-",
        "1-2:3:4:5",
        "0",
        "00:00:00",
        "a:00",
    ] {
        let e = time_limit_seconds(bad).unwrap_err().to_string();
        assert!(e.contains("--time"), "{bad}: {e}");
    }
}

#[test]
fn arrays_are_written_as_ranges_with_their_limit() {
    assert_eq!(array_spec(&[0, 1, 2, 3], None), "0-3");
    assert_eq!(array_spec(&[0, 1, 2, 3], Some(2)), "0-3%2");
    assert_eq!(array_spec(&[1, 3, 4, 5, 9], None), "1,3-5,9");
    assert_eq!(array_spec(&[7], Some(1)), "7%1");
}

#[test]
fn shell_words_are_quoted_only_when_they_need_it() {
    assert_eq!(shell_quote("/a/b-c_d.ron"), "/a/b-c_d.ron");
    assert_eq!(shell_quote("a b"), "'a b'");
    assert_eq!(shell_quote("it's"), "'it'\\''s'");
    assert_eq!(shell_quote("$HOME"), "'$HOME'");
    assert_eq!(shell_quote(""), "''");
}

#[test]
fn the_stop_lead_and_checkpoint_cadence_follow_the_time_limit() {
    let p = plan(&SlurmArgs::default()).unwrap();
    assert_eq!((p.stop_before, p.checkpoint_seconds), (300, 600));
    let day = SlurmArgs {
        time: Some("24:00:00".into()),
        ..Default::default()
    };
    let p = plan(&day).unwrap();
    assert_eq!((p.stop_before, p.checkpoint_seconds), (300, 600));
    let ten = SlurmArgs {
        time: Some("10:00".into()),
        ..Default::default()
    };
    let p = plan(&ten).unwrap();
    assert_eq!((p.stop_before, p.checkpoint_seconds), (150, 60));
    // One minute: a quarter is 15 s, still 15 s of running before Slurm may signal.
    let minute = SlurmArgs {
        time: Some("1".into()),
        ..Default::default()
    };
    assert_eq!(plan(&minute).unwrap().stop_before, 15);
    let late = SlurmArgs {
        time: Some("1".into()),
        stop_before: Some(30),
        ..Default::default()
    };
    let e = plan(&late).unwrap_err();
    assert!(e.contains("at most --stop-before 20"), "{e}");
}

#[test]
fn options_that_cannot_stand_on_an_sbatch_line_are_refused() {
    let cases = [
        (
            SlurmArgs {
                partition: Some("a b".into()),
                ..Default::default()
            },
            "--partition",
        ),
        (
            SlurmArgs {
                mem: Some("2GB".into()),
                ..Default::default()
            },
            "--mem",
        ),
        (
            SlurmArgs {
                points_per_task: Some(0),
                ..Default::default()
            },
            "--points-per-task must be at least 1",
        ),
        (
            SlurmArgs {
                max_running: Some(0),
                ..Default::default()
            },
            "--max-running must be at least 1",
        ),
    ];
    for (args, message) in cases {
        let e = plan(&args).unwrap_err();
        assert!(e.contains(message), "{e}");
    }
    let ok = SlurmArgs {
        mem: Some("1500".into()),
        ..Default::default()
    };
    assert!(plan(&ok).is_ok());
}

#[test]
fn the_command_in_messages_carries_the_output_folder() {
    let mut p = plan(&SlurmArgs::default()).unwrap();
    assert_eq!(p.command("--status"), "tumble sweep /w/s.ron --status");
    p.output = Some("my out".into());
    assert_eq!(
        p.command("--slurm"),
        "tumble sweep /w/s.ron --output 'my out' --slurm"
    );
}

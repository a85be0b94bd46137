//! End-to-end tests of `rauv allocate` and `rauv bench`: JSON shape, a closed-form known
//! answer, both spellings of negative numbers, and one-line errors (never a panic).

use std::path::Path;

use nalgebra::{Matrix3, Vector3};
use rauv_geometry::Robot;
use serde_json::Value;

mod common;
use common::{fails, json, numbers, rauv};

#[test]
fn json_shape() {
    let v = json(&["allocate", "--wrench", "10,1,2,0.1,0.2,0.3", "--steps", "5"]);
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    for key in [
        "mode",
        "alpha_deg",
        "thrusters",
        "forces_n",
        "pwm_us",
        "wrench_achieved",
        "residual_norm",
        "energy_n2",
        "power_w",
        "saturated",
        "steps",
        "objective",
        "dead_zone_search",
        "joints",
        "wrench_desired",
        "residual",
        "status",
        "over_steps",
    ] {
        assert!(keys.contains(&key), "missing {key} in {keys:?}");
    }
    assert_eq!(v["mode"], "dynamic");
    assert_eq!(v["steps"], 5);
    assert_eq!(v["joints"], serde_json::json!(["alpha_F", "alpha_B"]));
    let (desired, made) = (
        numbers(&v["wrench_desired"]),
        numbers(&v["wrench_achieved"]),
    );
    assert_eq!(desired, [10.0, 1.0, 2.0, 0.1, 0.2, 0.3]);
    for (k, r) in numbers(&v["residual"]).iter().enumerate() {
        assert!((r - (desired[k] - made[k])).abs() < 1e-12, "row {k}");
    }
    let status = v["status"].as_object().unwrap();
    for flag in [
        "travelling",
        "price_capped",
        "slack_active",
        "iteration_limit_hit",
    ] {
        assert!(status[flag].is_boolean(), "status.{flag}");
    }
    assert_eq!(numbers(&v["alpha_deg"]).len(), 2);
    assert_eq!(numbers(&v["forces_n"]).len(), 7);
    assert_eq!(numbers(&v["pwm_us"]).len(), 7);
    assert_eq!(numbers(&v["wrench_achieved"]).len(), 6);
    assert!(v["residual_norm"].as_f64().unwrap() >= 0.0);
    let saturated = v["saturated"].as_array().unwrap();
    assert_eq!(saturated.len(), 7);
    assert!(saturated.iter().all(Value::is_boolean));
    let energy: f64 = numbers(&v["forces_n"]).iter().map(|f| f * f).sum();
    assert!((v["energy_n2"].as_f64().unwrap() - energy).abs() < 1e-9 * energy);
}

/// `over_steps` sums the run: the joints' travel is at least the distance from the start
/// to where they end (and nothing in `fixed` mode), the supervisor's moves and travelling
/// samples are counted, and the electrical passes' pricing adds up although the last
/// sample prices nothing.
#[test]
fn over_steps_sums_the_run() {
    // An issue-7 demand that takes the joints from 45/45 to about 52.7/90.
    let w = "-4.45,-1.87,-0.76,-0.30,-0.40,0.15";
    let v = json(&["allocate", "--wrench", w, "--steps", "400"]);
    let over = &v["over_steps"];
    let moved: f64 = numbers(&v["alpha_deg"])
        .iter()
        .map(|a| (a - 45.0).abs())
        .sum();
    assert!(moved > 40.0, "the joints stayed near 45/45: {moved} deg");
    let travel = over["joint_travel_deg"].as_f64().unwrap();
    assert!(
        travel >= moved - 1e-9,
        "travel {travel} below the distance {moved}"
    );
    let travelling = over["travelling_samples"].as_u64().unwrap();
    assert!(
        (1..=400).contains(&travelling),
        "{travelling} travelling samples"
    );
    assert!(over["target_moves"].as_u64().unwrap() >= 1);
    // Held for 40 s, the demand is searched from 25 starts of at least two steps each.
    let searched = over["search_steps"].as_u64().unwrap();
    assert!(searched >= 50, "{searched} search steps");
    let unsearched = json(&[
        "allocate",
        "--wrench",
        w,
        "--steps",
        "400",
        "--set",
        "supervisor.search_starts=0",
    ]);
    assert_eq!(unsearched["over_steps"]["search_steps"].as_u64(), Some(0));
    // A robot at rest has nothing to search for (53 steps before it was skipped).
    let at_rest = json(&["allocate", "--wrench=0,0,0,0,0,0", "--steps", "400"]);
    assert_eq!(at_rest["over_steps"]["search_steps"].as_u64(), Some(0));
    let fixed = json(&[
        "allocate", "--wrench", w, "--steps", "50", "--mode", "fixed",
    ]);
    let fixed = &fixed["over_steps"];
    assert_eq!(fixed["joint_travel_deg"].as_f64(), Some(0.0));
    assert_eq!(fixed["travelling_samples"].as_u64(), Some(0));
    assert_eq!(fixed["target_moves"].as_u64(), Some(0));
    assert_eq!(fixed["search_steps"].as_u64(), Some(0));
    // The ellipse's cruise held for a minute: a pass prices the map (100 points on karst).
    let cruise = json(&[
        "allocate",
        "--wrench",
        "4,0,0.3,0,0,0.05",
        "--steps",
        "600",
        "--objective",
        "electrical",
        "--dead-zone-search",
        "exact",
    ]);
    assert_eq!(cruise["status"]["configurations_priced"].as_u64(), Some(0));
    let priced = cruise["over_steps"]["configurations_priced"]
        .as_u64()
        .unwrap();
    assert!(priced >= 100, "{priced} configurations priced");
}

/// Pure surge at 45/45 (all thrusters along +x, A of rank 3): the minimum-norm thrusts
/// solve `sum F_i = Fx`, `sum z_i F_i = 0` (pitch), `sum y_i F_i = 0` (yaw), so they are
/// `F_i = c0 + c1 z_i + c2 y_i` with the 3x3 normal equations. Not Fx/7 each: the
/// thrusters are not placed symmetrically about the x axis (thruster 2 sits below).
#[test]
fn pure_surge_at_45_45_is_the_minimum_norm_answer() {
    let robot =
        Robot::from_file(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/robots/karst.toml"))
            .unwrap();
    let alpha = [45f64.to_radians(); 2];
    let basis: Vec<Vector3<f64>> = (0..7)
        .map(|i| {
            let p = robot.pose(i, &alpha).position_m;
            Vector3::new(1.0, p.z, p.y)
        })
        .collect();
    let gram: Matrix3<f64> = basis.iter().map(|b| b * b.transpose()).sum();
    let fx = 20.0;
    let c = gram.lu().solve(&Vector3::new(fx, 0.0, 0.0)).unwrap();
    let expected: Vec<f64> = basis.iter().map(|b| b.dot(&c)).collect();
    assert!(expected.iter().all(|f| *f > 1.0), "outside the dead zone");
    // (`converged` is left out: it moves the angles within the first sample; `dynamic`
    // leaves the singular corner, whose unreachable directions its supervisor prices.)
    for mode in ["local", "fixed", "pinv"] {
        let v = json(&["allocate", "--wrench", "20,0,0,0,0,0", "--mode", mode]);
        assert_eq!(v["mode"], mode);
        for (got, want) in numbers(&v["forces_n"]).iter().zip(&expected) {
            assert!((got - want).abs() < 1e-6, "{mode}: {got} vs {want}");
        }
        assert!(v["residual_norm"].as_f64().unwrap() < 1e-6);
        for a in numbers(&v["alpha_deg"]) {
            assert!((a - 45.0).abs() < 1e-6);
        }
    }
}

#[test]
fn negative_numbers_in_both_spellings() {
    let joined = rauv(&["allocate", "--wrench=-4,0,0,0,0,-0.5", "--alpha-deg=60,80"]);
    let spaced = rauv(&[
        "allocate",
        "--wrench",
        "-4,0,0,0,0,-0.5",
        "--alpha-deg",
        "60,80",
    ]);
    assert!(joined.status.success() && spaced.status.success());
    assert_eq!(joined.stdout, spaced.stdout);
    let v: Value = serde_json::from_slice(&joined.stdout).unwrap();
    assert!(
        numbers(&v["forces_n"]).iter().sum::<f64>() < 0.0,
        "reverse thrust"
    );
}

#[test]
fn fixed_mode_holds_the_given_angles() {
    let v = json(&[
        "allocate",
        "--wrench",
        "5,2,-3,0,0,0",
        "--alpha-deg",
        "90,90",
        "--mode",
        "fixed",
        "--steps",
        "10",
    ]);
    assert_eq!(numbers(&v["alpha_deg"]), vec![90.0, 90.0]);
    assert!(v["residual_norm"].as_f64().unwrap() < 1e-6);
}

#[test]
fn bad_input_is_a_one_line_error() {
    let w = "1,0,0,0,0,0";
    assert!(fails(&["allocate", "--wrench", "1,0,NaN,0,0,0"]).contains("--wrench"));
    assert!(fails(&["allocate", "--wrench", "1,0,inf,0,0,0"]).contains("--wrench"));
    assert!(fails(&["allocate", "--wrench", "1,0,0,0,0"]).contains("expected 6"));
    assert!(fails(&["allocate", "--wrench", w, "--mode", "fast"]).contains("--mode"));
    let objective = fails(&["allocate", "--wrench", w, "--objective", "watts"]);
    assert!(objective.contains("--objective") && objective.contains("electrical"));
    let search = fails(&["allocate", "--wrench", w, "--dead-zone-search", "all"]);
    assert!(search.contains("--dead-zone-search") && search.contains("exact"));
    assert!(fails(&["allocate", "--wrench", w, "--alpha-deg", "30,60"]).contains("alpha_F"));
    assert!(fails(&["allocate", "--wrench", w, "--alpha-deg", "60"]).contains("--alpha-deg"));
    assert!(fails(&["allocate", "--wrench", w, "--steps", "0"]).contains("--steps"));
    assert!(fails(&["allocate", "--wrench", w, "--steps", "-3"]).contains("--steps"));
    assert!(fails(&["allocate", "--wrench", w, "--robot", "no/such.toml"]).contains("no/such"));
    assert!(fails(&["bench", "--cases", "0"]).contains("--cases"));
    let pinv = fails(&[
        "allocate",
        "--wrench",
        w,
        "--mode",
        "pinv",
        "--objective",
        "electrical",
    ]);
    assert!(
        pinv.contains("objective") && pinv.contains("pinv"),
        "{pinv}"
    );
}

/// The bench's JSON shape (timings themselves are never asserted).
/// Regression: the residual of a huge but finite demand was printed as `null` (its sum of
/// squares overflowed); every mode now reports it as a number, about the demand itself.
#[test]
fn huge_finite_demand_reports_a_finite_residual() {
    let v = json(&[
        "allocate",
        "--mode",
        "fixed",
        "--alpha-deg",
        "60,60",
        "--wrench",
        "1e160,0,0,0,0,0",
    ]);
    let residual = v["residual_norm"].as_f64().expect("a number");
    assert!((residual / 1e160 - 1.0).abs() < 1e-6, "{residual}");
}

#[test]
fn bench_json_shape() {
    let v = json(&["bench", "--cases", "2", "--json"]);
    assert_eq!(v["cases"], 2);
    let names: Vec<&str> = v["methods"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            assert!(m["median_ns"].as_u64().is_some() && m["p99_ns"].as_u64().is_some());
            m["name"].as_str().unwrap()
        })
        .collect();
    assert_eq!(
        names,
        [
            "dynamic",
            "dynamic-exact",
            "dynamic-electrical",
            "local",
            "local-clarabel",
            "corrector",
            "corrector-exact",
            "corrector-electrical",
            "pinv"
        ]
    );
}

/// `bench --scale`'s JSON shape on the small modular robots (every thruster count up to
/// 8 with each joint count that gives a joint at least one thruster); the full run to 256
/// thrusters is the same code, only longer.
#[test]
fn bench_scale_json_shape() {
    // A limit below the smallest robot is an error, not an empty table.
    let none = fails(&["bench", "--scale", "--max-thrusters", "2"]);
    assert!(
        none.contains("--max-thrusters 2") && none.contains("4 thrusters"),
        "{none}"
    );
    let v = json(&[
        "bench",
        "--scale",
        "--max-thrusters",
        "8",
        "--cases",
        "1",
        "--json",
    ]);
    assert_eq!(v["cases"], 1);
    let sizes: Vec<(u64, u64)> = v["scale"]
        .as_array()
        .unwrap()
        .iter()
        .map(|row| {
            for key in [
                "median_ns",
                "p99_ns",
                "corrector_median_ns",
                "corrector_p99_ns",
            ] {
                assert!(row[key].as_u64().is_some_and(|t| t > 0), "{row}");
            }
            (
                row["thrusters"].as_u64().unwrap(),
                row["joints"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        sizes,
        [(4, 0), (4, 2), (4, 4), (8, 0), (8, 2), (8, 4), (8, 8)]
    );
    // clap's own usage message, several lines.
    let output = rauv(&["bench", "--max-thrusters", "8"]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("--scale"));
}

/// A small demand at 70/70 (the example): the candidates leave part of it unmet,
/// the exact search meets it, and the electrical objective meets it with no more power
/// than the exact effort allocation (`power_w` is the table power of `forces_n`).
#[test]
fn exact_and_electrical_meet_a_small_demand() {
    let run = |search: &str, objective: &str| {
        json(&[
            "allocate",
            "--mode",
            "fixed",
            "--alpha-deg",
            "70,70",
            "--wrench",
            "0.6,0.4,-0.5,0,0.05,0",
            "--dead-zone-search",
            search,
            "--objective",
            objective,
        ])
    };
    let residual = |v: &Value| v["residual_norm"].as_f64().unwrap();
    let power = |v: &Value| v["power_w"].as_f64().unwrap();
    let candidates = run("candidates", "effort");
    let exact = run("exact", "effort");
    let electrical = run("exact", "electrical");
    assert!(residual(&candidates) > 1e-3, "{candidates}");
    assert!(residual(&exact) < 1e-4 && residual(&electrical) < 1e-4);
    assert!(exact["status"]["dead_zone_nodes"].as_u64().unwrap() > 0);
    assert!(power(&electrical) <= power(&exact) * (1.0 + 1e-6));
    let robot =
        Robot::from_file(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/robots/karst.toml"))
            .unwrap();
    let table: f64 = numbers(&exact["forces_n"])
        .iter()
        .zip(robot.thruster_models())
        .map(|(&f, model)| model.power_w(f).expect("karst has tables"))
        .sum();
    assert!((power(&exact) - table).abs() <= 1e-9 * table);
}

/// `--failed-thrusters` and `--stuck-joint`: no thrust on the failed thrusters, the stuck
/// joint at its angle (in `dynamic`, which would otherwise move it); with one thruster
/// failed the six left still make the demand (with five, a 6-D demand is generically out
/// of reach); bad names and values are one-line errors naming the option.
#[test]
fn faults_from_the_command_line() {
    let with_faults = |failed| {
        json(&[
            "allocate",
            "--wrench",
            "10,0,2,0,0,0.3",
            "--steps",
            "50",
            "--failed-thrusters",
            failed,
            "--stuck-joint",
            "alpha_B=60",
        ])
    };
    let v = with_faults("2,5");
    let forces = numbers(&v["forces_n"]);
    assert_eq!((forces[1], forces[4]), (0.0, 0.0), "{forces:?}");
    assert!((numbers(&v["alpha_deg"])[1] - 60.0).abs() < 1e-9);
    assert_eq!(v["failed_thrusters"], serde_json::json!(["2", "5"]));
    assert_eq!(v["stuck_joints"], serde_json::json!(["alpha_B=60"]));
    let one = with_faults("2");
    assert_eq!(numbers(&one["forces_n"])[1], 0.0);
    assert!(one["unattainable_norm"].as_f64().unwrap() < 1e-6, "{one}");
    let w = "1,0,0,0,0,0";
    let unknown = fails(&["allocate", "--wrench", w, "--failed-thrusters", "2,9"]);
    assert!(unknown.contains("--failed-thrusters") && unknown.contains("`9`"));
    for (value, needle) in [
        ("alpha_C=60", "no joint `alpha_C`"),
        ("alpha_B:60", "NAME=DEGREES"),
        ("alpha_B=sixty", "NAME=DEGREES"),
        ("alpha_B=120", "alpha_B"),
    ] {
        let message = fails(&["allocate", "--wrench", w, "--stuck-joint", value]);
        assert!(
            message.contains("--stuck-joint") && message.contains(needle),
            "{value}: {message}"
        );
    }
    // The same thruster or joint twice, and a start that contradicts a stuck joint.
    let twice = fails(&["allocate", "--wrench", w, "--failed-thrusters", "2,2"]);
    assert!(twice.contains("thruster `2` is given twice"), "{twice}");
    let twice = fails(&[
        "allocate",
        "--wrench",
        w,
        "--stuck-joint",
        "alpha_B=60,alpha_B=70",
    ]);
    assert!(twice.contains("joint `alpha_B` is given twice"), "{twice}");
    let stuck = ["--stuck-joint", "alpha_B=60", "--steps", "1"];
    let moved = fails(
        &[
            &["allocate", "--wrench", w, "--alpha-deg", "80,80"],
            &stuck[..],
        ]
        .concat(),
    );
    assert!(
        moved.contains("starts that joint at 80 deg") && moved.contains("stays where it is"),
        "{moved}"
    );
    // Without --alpha-deg the stuck joint starts where it is stuck, from the first sample.
    let first = json(&[&["allocate", "--wrench", w], &stuck[..]].concat());
    assert!(
        (numbers(&first["alpha_deg"])[1] - 60.0).abs() < 1e-9,
        "{first}"
    );
    let agreed = json(
        &[
            &["allocate", "--wrench", w, "--alpha-deg", "70,60"],
            &stuck[..],
        ]
        .concat(),
    );
    assert!(
        (numbers(&agreed["alpha_deg"])[1] - 60.0).abs() < 1e-9,
        "{agreed}"
    );
}

/// `--controlled-dofs` on the shipped supply vessel: surge, sway and yaw met exactly,
/// heave, roll and pitch not allocated (they read 0), and a hand check of pure surge (both
/// azimuths forward, half each; the tunnel idle); bad lists are one-line errors.
#[test]
fn controlled_dofs_from_the_command_line() {
    let vessel = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/robots/supply-vessel.toml"
    );
    let reduced = ["--robot", vessel, "--controlled-dofs", "surge,sway,yaw"];
    let allocate = |wrench: &str, extra: &[&str]| {
        json(
            &[
                &["allocate", "--wrench", wrench, "--steps", "200"],
                &reduced[..],
                extra,
            ]
            .concat(),
        )
    };
    let v = allocate("5,3,7,1,1,0.5", &[]);
    assert_eq!(
        v["controlled_dofs"],
        serde_json::json!(["surge", "sway", "yaw"])
    );
    let made = numbers(&v["wrench_achieved"]);
    for (k, want) in [(0, 5.0), (1, 3.0), (5, 0.5)] {
        assert!((made[k] - want).abs() < 1e-6, "row {k}: {made:?}");
    }
    assert_eq!(&made[2..5], &[0.0; 3], "{made:?}");
    let surge = allocate("10,0,0,0,0,0", &["--mode", "fixed", "--alpha-deg", "0,0"]);
    let forces = numbers(&surge["forces_n"]);
    for (f, want) in forces.iter().zip([5.0, 5.0, 0.0]) {
        assert!((f - want).abs() < 1e-6, "{forces:?}");
    }
    for (list, needle) in [
        ("surge,drift", "`drift`"),
        ("yaw,yaw", "`yaw` is listed twice"),
        (" ", "the list is empty"),
    ] {
        let message = fails(&[
            "allocate",
            "--wrench",
            "1,0,0,0,0,0",
            "--controlled-dofs",
            list,
        ]);
        assert!(
            message.contains("--controlled-dofs") && message.contains(needle),
            "{list}: {message}"
        );
    }
}

/// A robot whose thrusters have limits only allocates; `pwm_us` and `power_w` are left out
/// (no table to take them from), and `--objective electrical` is a one-line error naming
/// the thruster.
#[test]
fn a_robot_of_limits_only_has_no_pwm_or_power() {
    let dir = std::env::temp_dir().join(format!("rauv-cli-limits-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("limits.toml");
    std::fs::write(
        &file,
        "name = \"pair\"\n[thruster_model]\nthrust_range_n = [-40.0, 40.0]\n\
         [[thrusters]]\nname = \"port\"\nposition_m = [0.0, -0.2, 0.0]\ndirection = [1.0, 0.0, 0.0]\n\
         [[thrusters]]\nname = \"starboard\"\nposition_m = [0.0, 0.2, 0.0]\ndirection = [1.0, 0.0, 0.0]\n\
         thrust_range_n = [-10.0, 20.0]\n",
    )
    .unwrap();
    let robot = file.to_str().unwrap();
    let args = [
        "allocate",
        "--robot",
        robot,
        "--wrench",
        "10,0,0,0,0,0",
        "--mode",
        "fixed",
    ];
    let v = json(&args);
    let forces = numbers(&v["forces_n"]);
    assert!(forces.iter().all(|f| (f - 5.0).abs() < 1e-3), "{forces:?}");
    assert!(
        v.get("pwm_us").is_none() && v.get("power_w").is_none(),
        "{v}"
    );
    let electrical = [&args[..], &["--objective", "electrical"]].concat();
    let e = fails(&electrical);
    assert!(
        e.contains("thruster `port`") && e.contains("bench table"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--set` overrides an allocator setting as a scenario's `[allocator]` key would: the
/// supply vessel with its tunnel thruster failed must make 10 N of sway with the azimuths
/// alone, which costs more per newton than the default `multiplier_limit` (103 N) pays,
/// so the default leaves it unmet (`slack_active`) and 1000 meets it; bad keys and values
/// are one-line errors naming the key, and a setting with its own flag says so.
#[test]
fn set_overrides_an_allocator_setting() {
    let vessel = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/robots/supply-vessel.toml"
    );
    let base = [
        "allocate",
        "--robot",
        vessel,
        "--controlled-dofs",
        "surge,sway,yaw",
        "--wrench",
        "0,10,0,0,0,0",
        "--failed-thrusters",
        "tunnel",
        "--steps",
        "300",
    ];
    let default = json(&base);
    assert!(
        default["residual_norm"].as_f64().unwrap() > 1.0,
        "{default}"
    );
    assert_eq!(default["status"]["slack_active"], true);
    let raised = json(&[&base[..], &["--set", "multiplier_limit=1000"]].concat());
    assert!(raised["residual_norm"].as_f64().unwrap() < 1e-2, "{raised}");
    for (set, needle) in [
        ("multiplier_limit=-1", "multiplier_limit"),
        ("supervisor.nope=1", "supervisor.nope"),
        ("objective=electrical", "use --objective"),
        (
            "allocator.supervisor.search_starts=3",
            "without `allocator.` (`--set supervisor.search_starts=...`)",
        ),
        ("wrench_weights=[1,2]", "wrench_weights"),
        (
            "horizon_s=3",
            "is a setting of the supervisor: `supervisor.horizon_s`",
        ),
    ] {
        let message = fails(&[&base[..], &["--set", set]].concat());
        assert!(message.contains(needle), "{set}: {message}");
    }
}

//! `rauv oracle` end to end: a short run of the ellipse, the oracle on its dynamic case,
//! and the errors a user meets.

mod common;

use common::{fails, json, rauv, TempDir};

/// Runs 3 s (30 samples) of the ellipse's four cases into `dir`.
fn short_run(dir: &TempDir) -> String {
    let out = dir.path("run");
    let output = rauv(&["sim", "ellipse", "--duration-s", "3", "--out", &out]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    out
}

/// The oracle never costs more than the case whose demands it solved (that case is a
/// feasible schedule of the same problem), prices every case of the run, and writes a
/// schedule whose running objective ends at the reported one.
#[test]
fn oracle_bounds_the_case_it_solved_and_prices_the_run() {
    let dir = TempDir::new("cli-oracle-run");
    let run = short_run(&dir);
    let csv = format!("{run}/dynamic.csv");
    let schedule = dir.path("schedule.csv");
    let report = json(&[
        "oracle",
        &csv,
        "--scenario",
        "ellipse",
        "--json",
        "--out",
        &schedule,
    ]);
    let objective = report["objective_n2_s"].as_f64().expect("objective");
    let energy = report["energy_criterion_n2_s"].as_f64().expect("energy");
    assert!(energy > 0.0 && objective >= energy, "{report}");
    assert_eq!(report["samples"], 30);
    let cases = report["cases"].as_array().expect("cases");
    let names: Vec<&str> = cases.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "fixed-70",
            "fixed-90",
            "dynamic",
            "local",
            "fixed-70-exact",
            "dynamic-exact",
            "fixed-70-electrical",
            "dynamic-electrical"
        ]
    );
    let same: Vec<&serde_json::Value> = cases.iter().filter(|c| c["same_demand"] == true).collect();
    assert_eq!(same.len(), 1, "{report}");
    assert_eq!(same[0]["name"], "dynamic");
    // The case's numbers are read back at nine significant digits.
    let ratio = same[0]["objective_ratio"].as_f64().unwrap();
    assert!(
        ratio >= 1.0 - 1e-6,
        "the oracle costs more than the case: {ratio}"
    );
    // The case's energy is its own log's final `energy_criterion_n2_s`.
    let log = std::fs::read_to_string(&csv).unwrap();
    let header: Vec<&str> = log.lines().next().unwrap().split(',').collect();
    let column = header
        .iter()
        .position(|h| *h == "energy_criterion_n2_s")
        .unwrap();
    let last: f64 = log
        .lines()
        .last()
        .unwrap()
        .split(',')
        .nth(column)
        .unwrap()
        .parse()
        .unwrap();
    let case_energy = same[0]["energy_criterion_n2_s"].as_f64().unwrap();
    assert!(
        (case_energy - last).abs() <= 1e-6 * last,
        "{case_energy} vs {last}"
    );

    // Against the wrench it achieved, the case is a feasible schedule that leaves nothing
    // unmet: the oracle's energy is at most its energy.
    let achieved = json(&[
        "oracle",
        &csv,
        "--scenario",
        "ellipse",
        "--demand",
        "achieved",
        "--json",
        "--out",
        &dir.path("achieved.csv"),
    ]);
    assert_eq!(achieved["demand"], "achieved");
    let case = &achieved["cases"][2];
    assert_eq!(
        (&case["name"], &case["same_demand"]),
        (&"dynamic".into(), &true.into())
    );
    let ratio = case["energy_ratio"].as_f64().unwrap();
    assert!(ratio >= 1.0 - 1e-6, "{achieved}");

    let written = std::fs::read_to_string(&schedule).expect("schedule written");
    let header: Vec<&str> = written.lines().next().unwrap().split(',').collect();
    assert!(header.contains(&"alpha_2_deg") && header.contains(&"thrust_7_n"));
    assert_eq!(written.lines().count(), 31);
    let last: f64 = written
        .lines()
        .last()
        .unwrap()
        .rsplit(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (last - objective).abs() <= 1e-6 * objective,
        "{last} vs {objective}"
    );
}

/// Without --scenario the run's summary.json must say which scenario it ran.
#[test]
fn scenario_from_the_run_metadata_or_a_clear_error() {
    let dir = TempDir::new("cli-oracle-metadata");
    let run = short_run(&dir);
    let csv = format!("{run}/fixed-90.csv");
    let summary_path = format!("{run}/summary.json");
    let mut summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary_path).unwrap()).unwrap();
    summary.as_object_mut().unwrap().remove("run");
    std::fs::write(&summary_path, summary.to_string()).unwrap();
    let message = fails(&["oracle", &csv, "--json"]);
    assert!(
        message.contains("--scenario") && message.contains("run.scenario_file"),
        "{message}"
    );

    // A CSV without its run's summary.json beside it.
    let alone = dir.path("alone.csv");
    std::fs::copy(&csv, &alone).unwrap();
    let message = fails(&["oracle", &alone]);
    assert!(
        message.contains("--scenario") && message.contains("no readable"),
        "{message}"
    );

    summary["run"] = serde_json::json!({ "scenario_file": "scenarios/ellipse.toml" });
    std::fs::write(&summary_path, summary.to_string()).unwrap();
    let report = json(&["oracle", &csv, "--json", "--out", &dir.path("s.csv")]);
    assert!(report["scenario_file"]
        .as_str()
        .unwrap()
        .ends_with("ellipse.toml"));
}

/// A scenario with faults is refused before anything is solved: the oracle's problem has
/// every thruster and joint healthy, so its value would not bound the faulty cases.
#[test]
fn a_scenario_with_faults_is_refused() {
    let dir = TempDir::new("cli-oracle-faults");
    let run = short_run(&dir);
    let csv = format!("{run}/dynamic.csv");
    let message = fails(&["oracle", &csv, "--scenario", "faults"]);
    assert!(
        message.contains("faults.toml")
            && message.contains("2 [[faults]]")
            && message.contains("does not model faults"),
        "{message}"
    );
}

/// A CSV that is not a case log of this scenario is refused with the file, the column
/// and the value.
#[test]
fn bad_case_files_name_the_column_and_value() {
    let dir = TempDir::new("cli-oracle-bad");
    let path = dir.path("case.csv");
    let demand = "fx_d_n,fy_d_n,fz_d_n,tx_d_n_m,ty_d_n_m,tz_d_n_m";
    for (text, expected) in [
        ("t_s,fx_d_n\n0,1\n", "no column `fy_d_n`"),
        (
            &*format!("t_s,{demand}\n0,1,0,0,0,0,0\n0.3,1,0,0,0,0,0\n"),
            "column `t_s`, line 3: 0.3 s",
        ),
        (
            &*format!("t_s,{demand}\n0,1,0,0,inf,0,0\n"),
            "column `tx_d_n_m`, line 2: inf is not finite",
        ),
        (
            &*format!("t_s,{demand}\n0,1,0,0,0,0,0\n"),
            "no column `alpha_cmd_1_deg`",
        ),
        (
            &*format!("t_s,{demand}\n0,1,0,x,0,0,0\n"),
            "column `fz_d_n`: `x` is not a number",
        ),
    ] {
        std::fs::write(&path, text).unwrap();
        let message = fails(&["oracle", &path, "--scenario", "ellipse"]);
        assert!(
            message.contains(expected) && message.contains("case.csv"),
            "{message}"
        );
    }
}

/// Regressions from a user trial: `--out` equal to the case CSV overwrote it, and the
/// default schedule went inside the run's folder, which the next run deletes.
#[test]
fn the_schedule_never_overwrites_the_case_or_lands_in_a_run_folder() {
    let dir = TempDir::new("cli-oracle-out");
    let run = short_run(&dir);
    let csv = format!("{run}/dynamic.csv");
    let before = std::fs::read_to_string(&csv).unwrap();
    let e = fails(&["oracle", &csv, "--scenario", "ellipse", "--out", &csv]);
    assert!(e.contains("the case CSV being read"), "{e}");
    let inside = format!("{run}/schedule.csv");
    let e = fails(&["oracle", &csv, "--scenario", "ellipse", "--out", &inside]);
    assert!(e.contains("inside an output folder of rauv"), "{e}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), before);
    let report = json(&["oracle", &csv, "--scenario", "ellipse", "--json"]);
    let written = report["schedule_csv"].as_str().expect("path");
    assert!(written.ends_with("-oracle-dynamic.csv"), "{written}");
    assert!(!written.contains(&format!("{run}/")), "{written}");
}

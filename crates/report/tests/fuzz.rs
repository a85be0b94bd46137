//! Mutation fuzzing of the shipped scenario and robot files: whatever a file says (a key
//! removed or unknown, a value of the wrong type, an extreme number), loading and running it
//! gives a clean one-line error or finite results and well-formed figures, never a panic.
//!
//! `cargo test -p rauv-report --test fuzz` runs 300 mutated files; the ignored test runs 5 000
//! (`cargo test -p rauv-report --test fuzz -- --ignored`).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicUsize;

use rauv_report::write_outputs;
use rauv_sim::{run_cases, split_failures, Scenario};

/// SplitMix64: a small deterministic generator, so a failing case is reproducible by seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

fn shipped() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

/// Every node of a TOML tree, as a path of table keys and array indices.
#[derive(Clone, Debug)]
enum Step {
    Key(String),
    Index(usize),
}

fn paths(value: &toml::Value, here: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    out.push(here.clone());
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                here.push(Step::Key(k.clone()));
                paths(v, here, out);
                here.pop();
            }
        }
        toml::Value::Array(a) => {
            for (k, v) in a.iter().enumerate() {
                here.push(Step::Index(k));
                paths(v, here, out);
                here.pop();
            }
        }
        _ => {}
    }
}

fn node<'a>(root: &'a mut toml::Value, path: &[Step]) -> &'a mut toml::Value {
    path.iter().fold(root, |v, step| match step {
        Step::Key(k) => &mut v[k.as_str()],
        Step::Index(i) => &mut v[*i],
    })
}

/// Values a careless or hostile file may hold.
fn extreme(rng: &mut Rng) -> toml::Value {
    use toml::Value::{Array, Boolean, Float, Integer, String, Table};
    let floats = [
        0.0,
        -0.0,
        -1.0,
        1e308,
        -1e308,
        1e-320,
        1e155,
        -1e-9,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        0.5,
        3.0,
        1e6,
    ];
    match rng.below(6) {
        0..=2 => Float(floats[rng.below(floats.len())]),
        3 => Integer([0, -1, i64::MAX, i64::MIN, 7][rng.below(5)]),
        4 => [
            String("x".into()),
            Boolean(true),
            Array(vec![]),
            Table(Default::default()),
        ][rng.below(4)]
        .clone(),
        _ => Array(vec![Float(1.0); rng.below(5)]),
    }
}

/// One to three random mutations of `root`.
fn mutate(root: &mut toml::Value, rng: &mut Rng) -> Vec<String> {
    let mut done = Vec::new();
    for _ in 0..1 + rng.below(3) {
        let mut all = Vec::new();
        paths(root, &mut Vec::new(), &mut all);
        let path = all[1 + rng.below(all.len() - 1)].clone();
        let (parent_path, last) = path.split_at(path.len() - 1);
        let kind = rng.below(12);
        let parent = node(root, parent_path);
        match (kind, &last[0], parent) {
            (0, Step::Key(k), toml::Value::Table(t)) => {
                t.remove(k);
            }
            (0, Step::Index(i), toml::Value::Array(a)) => {
                a.remove(*i);
            }
            (1, _, toml::Value::Table(t)) => {
                t.insert("unknown_key".into(), toml::Value::Integer(1));
            }
            (2, Step::Index(i), toml::Value::Array(a)) => {
                let copy = a[*i].clone();
                a.push(copy);
            }
            // A plausible edit: a number scaled, which often keeps the file valid.
            (3..=5, _, _) => {
                let factor = [0.5, 2.0, 10.0, -1.0, 0.0][rng.below(5)];
                let target = node(root, &path);
                match target {
                    toml::Value::Float(x) => *x *= factor,
                    toml::Value::Integer(i) => *i = (*i as f64 * factor) as i64,
                    other => *other = extreme(rng),
                }
            }
            _ => *node(root, &path) = extreme(rng),
        }
        done.push(format!("{kind} at {path:?}"));
    }
    done
}

/// What a mutated file led to (both must occur often, or the fuzzing tests little).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Seen {
    /// The file was refused with an error.
    Refused,
    /// The file loaded and its cases ran (to the end or to a clean error).
    Ran,
}

/// Loads and runs one mutated file; `Err` describes a failure of the property.
fn check(seed: u64, dir: &Path) -> Result<Seen, String> {
    let mut rng = Rng(seed);
    let name = ["ellipse", "station-keep", "pool"][rng.below(3)];
    let scenario_text = std::fs::read_to_string(shipped().join(format!("{name}.toml"))).unwrap();
    let robot_text = std::fs::read_to_string(shipped().join("robots/karst.toml")).unwrap();
    let mut scenario: toml::Value = scenario_text.parse::<toml::Table>().unwrap().into();
    let mut robot: toml::Value = robot_text.parse::<toml::Table>().unwrap().into();
    scenario["robot"] = toml::Value::String("robot.toml".into());
    robot["thruster_model"]["table"] = toml::Value::String(
        shipped()
            .join("thrusters/t200-16v.csv")
            .display()
            .to_string(),
    );
    let mutations = if rng.below(10) < 7 {
        mutate(&mut scenario, &mut rng)
    } else {
        mutate(&mut robot, &mut rng)
    };
    let what = format!("seed {seed} ({name}): {mutations:?}");
    std::fs::write(dir.join("robot.toml"), toml::to_string(&robot).unwrap()).unwrap();
    let path = dir.join("scenario.toml");
    std::fs::write(&path, toml::to_string(&scenario).unwrap()).unwrap();
    let one_line = |e: &dyn std::fmt::Display| {
        let text = e.to_string();
        if text.is_empty() || text.contains('\n') {
            Err(format!("{what}: error not on one line: {text:?}"))
        } else {
            Ok(())
        }
    };
    let outcome = catch_unwind(AssertUnwindSafe(|| -> Result<Seen, String> {
        let mut s = match Scenario::load(&path) {
            Ok(s) => s,
            Err(e) => return one_line(&e).map(|()| Seen::Refused),
        };
        // Long runs are not what is tested here: 30 samples show every code path.
        let dt = s.timing.dt_s;
        if s.steps() > 30 {
            s.set_duration_s(30.0 * dt)
                .map_err(|e| format!("{what}: {e}"))?;
        }
        let progress: Vec<AtomicUsize> = s.cases.iter().map(|_| AtomicUsize::new(0)).collect();
        let (finished, failed) = split_failures(&s, run_cases(&s, 1, &progress));
        for f in &failed {
            one_line(&f.error)?;
        }
        for r in &finished {
            if let Some((key, v)) = r.summary.non_finite() {
                return Err(format!("{what}: case {}: {key} = {v}", r.name));
            }
        }
        let out = dir.join("out");
        let _ = std::fs::remove_dir_all(&out);
        std::fs::create_dir_all(&out).unwrap();
        match write_outputs(&out, &s, &finished, &failed) {
            Ok(files) => {
                for file in files
                    .iter()
                    .filter(|f| f.extension().is_some_and(|e| e == "svg"))
                {
                    let svg = std::fs::read_to_string(file).unwrap();
                    if !(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>")) {
                        return Err(format!("{what}: {} is not a whole SVG", file.display()));
                    }
                }
                Ok(Seen::Ran)
            }
            Err(e) => one_line(&e).map(|()| Seen::Ran),
        }
    }));
    outcome.unwrap_or_else(|_| Err(format!("{what}: panicked")))
}

fn fuzz(cases: u64) {
    let dir = std::env::temp_dir().join(format!("rauv-fuzz-{}-{cases}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let outcomes: Vec<Result<Seen, String>> = (0..cases).map(|seed| check(seed, &dir)).collect();
    std::fs::remove_dir_all(&dir).unwrap();
    let failures: Vec<&String> = outcomes.iter().filter_map(|o| o.as_ref().err()).collect();
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures
            .iter()
            .map(|f| f.as_str())
            .collect::<Vec<_>>()
            .join("\n")
    );
    // Both kinds of outcome occur often (measured: about a tenth of the files still load
    // and run): the mutations reach both the checks and the runs.
    for seen in [Seen::Refused, Seen::Ran] {
        let count = outcomes.iter().filter(|o| o.as_ref() == Ok(&seen)).count();
        assert!(
            count as u64 * 20 >= cases,
            "{seen:?} in only {count} of {cases} cases"
        );
    }
}

#[test]
fn mutated_files_give_an_error_or_finite_results() {
    fuzz(300);
}

#[test]
#[ignore = "5 000 mutated files, about 15 s in release: run with --ignored"]
fn many_mutated_files_give_an_error_or_finite_results() {
    fuzz(5_000);
}

//! The T200 thruster model (scenarios/thrusters/t200-16v.csv through karst.toml): inverse
//! round trips, saturation, monotonicity, power, dead-zone compensation, malformed tables.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use proptest::prelude::*;
use rauv_geometry::thruster::{parse_table, TableRow};
use rauv_geometry::{DeadZone, GeometryError, Robot, ThrusterError, ThrusterModel};

/// PWM of a tabled model (`ThrusterModel::pwm_us` is `None` only without a table).
fn pwm_of(m: &ThrusterModel, thrust_n: f64) -> f64 {
    m.pwm_us(thrust_n).expect("a tabled model")
}

/// Thrust of a tabled model at a PWM.
fn thrust_of(m: &ThrusterModel, pwm_us: f64) -> f64 {
    m.thrust_n(pwm_us).expect("a tabled model")
}

/// Power of a tabled model at a thrust.
fn power_of(m: &ThrusterModel, thrust_n: f64) -> f64 {
    m.power_w(thrust_n).expect("a tabled model")
}

fn scenario(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(rel)
}

fn table_text() -> String {
    std::fs::read_to_string(scenario("thrusters/t200-16v.csv")).unwrap()
}

/// The karst robot's thruster model (round-to-min, dead band 1475..1525 us, neutral 1500).
fn karst_model() -> ThrusterModel {
    Robot::from_file(scenario("robots/karst.toml"))
        .expect("karst.toml loads")
        .thruster_model(0)
        .clone()
}

/// The same table with the other dead-zone setting.
fn round_to_zero_model() -> ThrusterModel {
    let rows = parse_table(&table_text()).unwrap();
    ThrusterModel::new(rows, [1475.0, 1525.0], 1500.0, DeadZone::RoundToZero).unwrap()
}

/// (pwm_us, thrust_n, power_w) read straight from the CSV, independently of `parse_table`.
fn csv_rows() -> Vec<(f64, f64, f64)> {
    let text = table_text();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (p, f, w) = (col("pwm_us"), col("force_kgf"), col("power_w"));
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let c: Vec<f64> = l.split(',').map(|x| x.trim().parse().unwrap()).collect();
            (c[p], c[f] * 9.80665, c[w])
        })
        .collect()
}

/// PWM ranges (us) on which the model is invertible without dead-zone compensation: from the
/// table's ends to its last reverse and first forward rows with non-zero thrust.
fn invertible_pwm() -> [(f64, f64); 2] {
    let rows = csv_rows();
    let last_reverse = rows.iter().rev().find(|r| r.1 < 0.0).unwrap().0;
    let first_forward = rows.iter().find(|r| r.1 > 0.0).unwrap().0;
    [
        (rows[0].0, last_reverse),
        (first_forward, rows[rows.len() - 1].0),
    ]
}

#[test]
fn limits_come_from_the_table() {
    let m = karst_model();
    let rows = csv_rows();
    assert_eq!(m.max_thrust_n(), rows[rows.len() - 1].1);
    assert_eq!(m.min_thrust_n(), rows[0].1);
    // robot-geometry.md: 51.5 N forward at 1900 us, -39.9 N reverse at 1100 us.
    assert!(
        (m.max_thrust_n() - 51.5).abs() < 0.1,
        "{}",
        m.max_thrust_n()
    );
    assert!(
        (m.min_thrust_n() + 39.9).abs() < 0.1,
        "{}",
        m.min_thrust_n()
    );
    assert_eq!(m.pwm_range_us().unwrap(), [1100.0, 1900.0]);
    let [reverse, forward] = m.smallest_thrust_n();
    assert!(reverse < 0.0 && forward > 0.0);
}

#[test]
fn saturation_maps_to_the_pwm_limits() {
    let m = karst_model();
    let (min, max) = (m.min_thrust_n(), m.max_thrust_n());
    for t in [max, max + 1e-9, max + 10.0, 1e6, f64::INFINITY] {
        assert_eq!(pwm_of(&m, t), 1900.0, "thrust {t}");
        assert_eq!(m.compensate(t), max);
    }
    for t in [min, min - 1e-9, min - 10.0, -1e6, f64::NEG_INFINITY] {
        assert_eq!(pwm_of(&m, t), 1100.0, "thrust {t}");
        assert_eq!(m.compensate(t), min);
    }
    for pwm in [1900.0, 1950.0, 2500.0] {
        assert_eq!(thrust_of(&m, pwm), max);
    }
    for pwm in [1100.0, 1050.0, 0.0] {
        assert_eq!(thrust_of(&m, pwm), min);
    }
}

#[test]
fn thrust_at_table_rows_and_zero_in_dead_band() {
    let m = karst_model();
    for (pwm, thrust, _) in csv_rows() {
        if !(1475.0..=1525.0).contains(&pwm) {
            assert!((thrust_of(&m, pwm) - thrust).abs() < 1e-12, "at {pwm} us");
        }
    }
    for pwm in [1475.0, 1490.0, 1500.0, 1510.0, 1525.0] {
        assert_eq!(thrust_of(&m, pwm), 0.0);
    }
    assert_eq!(pwm_of(&m, 0.0), 1500.0);
}

#[test]
fn monotone_thrust_and_pwm() {
    for m in [karst_model(), round_to_zero_model()] {
        // 0.25 us steps over and beyond the table.
        let mut previous = f64::NEG_INFINITY;
        for k in 0..=4800 {
            let pwm = 1000.0 + 0.25 * f64::from(k);
            let t = thrust_of(&m, pwm);
            assert!(t >= previous, "thrust({pwm}) = {t} < {previous}");
            previous = t;
        }
        // 0.01 N steps over and beyond the thrust range.
        let mut previous = f64::NEG_INFINITY;
        for k in 0..=12000 {
            let t = -60.0 + 0.01 * f64::from(k);
            let pwm = pwm_of(&m, t);
            assert!(pwm >= previous, "pwm({t}) = {pwm} < {previous}");
            previous = pwm;
        }
    }
}

#[test]
fn power_is_tabulated_positive_and_zero_only_at_zero() {
    let m = karst_model();
    assert_eq!(power_of(&m, 0.0), 0.0);
    for (pwm, thrust, power) in csv_rows() {
        if thrust != 0.0 {
            assert!((power_of(&m, thrust) - power).abs() < 1e-9, "at {pwm} us");
        }
    }
    for k in 1..=6000 {
        let t = 0.01 * f64::from(k);
        assert!(power_of(&m, t) > 0.0, "power({t})");
        assert!(power_of(&m, -t) > 0.0, "power({})", -t);
    }
    for t in [1e-12, -1e-12, 1e6, -1e6] {
        assert!(
            power_of(&m, t) > 0.0 && power_of(&m, t).is_finite(),
            "power({t})"
        );
    }
}

#[test]
fn dead_zone_round_to_min() {
    let m = karst_model();
    assert_eq!(m.dead_zone(), DeadZone::RoundToMin);
    let [reverse, forward] = m.smallest_thrust_n();
    let [(_, last_reverse_pwm), (first_forward_pwm, _)] = invertible_pwm();
    for t in [1e-9, 0.5 * forward, forward * (1.0 - 1e-12)] {
        assert_eq!(m.compensate(t), forward, "thrust {t}");
        assert_eq!(pwm_of(&m, t), first_forward_pwm, "thrust {t}");
    }
    for t in [-1e-9, 0.5 * reverse, reverse * (1.0 - 1e-12)] {
        assert_eq!(m.compensate(t), reverse, "thrust {t}");
        assert_eq!(pwm_of(&m, t), last_reverse_pwm, "thrust {t}");
    }
    assert_eq!(m.compensate(0.0), 0.0);
    assert_eq!(m.compensate(forward), forward);
    assert_eq!(m.compensate(reverse), reverse);
}

#[test]
fn dead_zone_round_to_zero() {
    let m = round_to_zero_model();
    let [reverse, forward] = m.smallest_thrust_n();
    for t in [1e-9, 0.5 * forward, -1e-9, 0.5 * reverse] {
        assert_eq!(m.compensate(t), 0.0, "thrust {t}");
        assert_eq!(pwm_of(&m, t), 1500.0, "thrust {t}");
    }
    assert_eq!(m.compensate(forward), forward);
    assert_eq!(m.compensate(reverse), reverse);
    assert_eq!(pwm_of(&m, forward), invertible_pwm()[1].0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn pwm_thrust_pwm_round_trip(side in 0usize..2, s in 0.0..=1.0f64) {
        let m = karst_model();
        let (lo, hi) = invertible_pwm()[side];
        let pwm = lo + s * (hi - lo);
        let t = thrust_of(&m, pwm);
        prop_assert!(t != 0.0);
        prop_assert!((pwm_of(&m, t) - pwm).abs() < 1e-9, "{pwm} -> {t} -> {}", pwm_of(&m, t));
    }

    #[test]
    fn thrust_pwm_thrust_round_trip(side in 0usize..2, s in 0.0..=1.0f64) {
        let m = karst_model();
        let [reverse, forward] = m.smallest_thrust_n();
        let (lo, hi) = [(m.min_thrust_n(), reverse), (forward, m.max_thrust_n())][side];
        let t = lo + s * (hi - lo);
        prop_assert!((thrust_of(&m, pwm_of(&m, t)) - t).abs() < 1e-9);
    }

    #[test]
    fn monotone_on_random_pairs(a in -60.0..60.0f64, b in -60.0..60.0f64) {
        let m = karst_model();
        let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
        prop_assert!(pwm_of(&m, lo) <= pwm_of(&m, hi));
        let (p, q) = (1500.0 + 8.0 * lo, 1500.0 + 8.0 * hi);
        prop_assert!(thrust_of(&m, p) <= thrust_of(&m, q));
    }
}

// ---------------------------------------------------------------------------------------
// Malformed tables.

fn rows() -> Vec<TableRow> {
    parse_table(&table_text()).unwrap()
}

fn build(rows: Vec<TableRow>) -> Result<ThrusterModel, ThrusterError> {
    ThrusterModel::new(rows, [1475.0, 1525.0], 1500.0, DeadZone::RoundToMin)
}

#[test]
fn unsorted_pwm_is_an_error() {
    let mut r = rows();
    r.swap(10, 11);
    let e = build(r).unwrap_err();
    assert!(e.to_string().contains("pwm_us"), "{e}");
}

#[test]
fn non_monotone_thrust_is_an_error() {
    for k in [5, 190] {
        let mut r = rows();
        r[k].thrust_n = r[k + 1].thrust_n + 1.0;
        let e = build(r).unwrap_err();
        assert!(e.to_string().contains("strictly increase"), "row {k}: {e}");
    }
    let mut r = rows();
    r[0].thrust_n = 1.0;
    assert!(build(r).is_err());
}

#[test]
fn missing_column_and_bad_cell_are_errors() {
    let text = table_text();
    for name in ["pwm_us", "force_kgf", "power_w"] {
        let broken = text.replacen(name, "renamed", 1);
        let e = parse_table(&broken).unwrap_err();
        assert!(e.to_string().contains(name), "{e}");
    }
    let e = parse_table(&text.replacen("388.8", "x", 1)).unwrap_err();
    assert!(
        e.to_string().contains("line 2") && e.to_string().contains("`x`"),
        "{e}"
    );
    let e = parse_table(&text.replacen("388.8", "NaN", 1)).unwrap_err();
    assert!(e.to_string().contains("line 2"), "{e}");
    assert!(parse_table("").is_err());
    assert!(build(rows()[..1].to_vec()).is_err());
    // Regression: 1e308 kgf was accepted and became an infinite thrust in newtons.
    let e = parse_table(&text.replacen("-4.07", "-1e308", 1)).unwrap_err();
    assert!(
        e.to_string().contains("line 2") && e.to_string().contains("overflows"),
        "{e}"
    );
}

#[test]
fn malformed_table_through_a_robot_file_names_it() {
    static COUNT: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "rauv-thruster-test-{}-{}",
        std::process::id(),
        COUNT.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let table = dir.join("bad.csv");
    std::fs::write(&table, table_text().replacen("force_kgf", "thrust", 1)).unwrap();
    let robot = "name = \"r\"\n[thruster_model]\ntable = \"bad.csv\"\n\
        dead_band_us = [1475.0, 1525.0]\nneutral_us = 1500.0\ndead_zone = \"round-to-zero\"\n\
        [[thrusters]]\nname = \"t\"\nposition_m = [0.0, 0.0, 0.0]\ndirection = [1.0, 0.0, 0.0]\n";
    let path = dir.join("robot.toml");
    std::fs::write(&path, robot).unwrap();
    let e = Robot::from_file(&path).unwrap_err();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(
        matches!(&e, GeometryError::Table { path: p, .. } if *p == table),
        "{e:?}"
    );
    let message = e.to_string();
    assert!(
        message.contains("bad.csv") && message.contains("force_kgf"),
        "{message}"
    );
}

/// Regression: a NaN fell through every comparison, so thrust_n(NaN) gave full forward thrust,
/// power_w(NaN) full reverse power and pwm_us(NaN) a reverse PWM; NaN now propagates.
#[test]
fn regression_nan_input_gives_nan_not_full_thrust() {
    for m in [karst_model(), round_to_zero_model()] {
        assert!(thrust_of(&m, f64::NAN).is_nan());
        assert!(m.compensate(f64::NAN).is_nan());
        assert!(pwm_of(&m, f64::NAN).is_nan());
        assert!(power_of(&m, f64::NAN).is_nan());
    }
}

#[test]
fn neutral_outside_dead_band_is_an_error() {
    let e = ThrusterModel::new(rows(), [1475.0, 1525.0], 1600.0, DeadZone::RoundToMin).unwrap_err();
    assert!(e.to_string().contains("neutral_us"), "{e}");
}

/// A table saved with a UTF-8 byte-order mark (as spreadsheets do) reads as without one.
#[test]
fn byte_order_mark_is_ignored() {
    let text = table_text();
    assert_eq!(
        parse_table(&format!("\u{feff}{text}")).unwrap(),
        parse_table(&text).unwrap()
    );
}

/// An ESC without a dead band (`low == high`) is a valid model; an inverted band is not.
#[test]
fn zero_width_dead_band_loads_and_inverted_does_not() {
    let rows = || parse_table(&table_text()).unwrap();
    let model = ThrusterModel::new(rows(), [1500.0, 1500.0], 1500.0, DeadZone::RoundToZero)
        .expect("zero-width band");
    assert_eq!(pwm_of(&model, 0.0), 1500.0);
    assert!(pwm_of(&model, 5.0) > 1500.0 && pwm_of(&model, -5.0) < 1500.0);
    let e =
        ThrusterModel::new(rows(), [1525.0, 1475.0], 1500.0, DeadZone::RoundToZero).unwrap_err();
    assert!(e.to_string().contains("dead_band_us [1525, 1475]"), "{e}");
}

fn row(pwm_us: f64, thrust_n: f64, power_w: f64) -> TableRow {
    TableRow {
        pwm_us,
        thrust_n,
        power_w,
    }
}

/// A table of limits only: full reverse at 1100 us, full forward at 1900 us.
fn limits_only() -> Vec<TableRow> {
    vec![row(1100.0, -40.0, 400.0), row(1900.0, 40.0, 400.0)]
}

/// Regression: a table of limits only (-40 N at 1100 us, +40 N at 1900 us) took its smallest
/// tabulated thrust, 40 N, as the dead zone, so every thrust rounded to zero. Without a
/// dead band and without a zero-thrust row the table's thrust is linear through zero.
#[test]
fn regression_a_table_of_limits_only_has_no_dead_zone() {
    for dead_zone in [DeadZone::RoundToZero, DeadZone::RoundToMin] {
        let m = ThrusterModel::new(limits_only(), [1500.0, 1500.0], 1500.0, dead_zone).unwrap();
        assert_eq!(m.smallest_thrust_n(), [0.0, 0.0]);
        for t in [-39.0, -10.0, -0.01, 0.01, 10.0, 39.0] {
            assert_eq!(m.compensate(t), t);
            // Linear: thrust = -40 + 80 (pwm - 1100) / 800.
            let pwm = 1100.0 + (t + 40.0) * 10.0;
            assert!(
                (pwm_of(&m, t) - pwm).abs() < 1e-9,
                "{t} N: {}",
                pwm_of(&m, t)
            );
            assert!((thrust_of(&m, pwm) - t).abs() < 1e-9);
        }
    }
}

/// With a dead band and no tabulated stall the smallest producible thrust is the table's at
/// the dead-band edge: here +-5 N at 1450 / 1550 us, where `thrust_n` jumps from zero.
#[test]
fn without_a_stall_row_the_dead_zone_ends_at_the_dead_band_edge() {
    let m = ThrusterModel::new(
        limits_only(),
        [1450.0, 1550.0],
        1500.0,
        DeadZone::RoundToMin,
    )
    .unwrap();
    let [reverse, forward] = m.smallest_thrust_n();
    assert!((reverse + 5.0).abs() < 1e-12 && (forward - 5.0).abs() < 1e-12);
    assert!((thrust_of(&m, 1550.0 + 1e-9) - forward).abs() < 1e-6);
    assert_eq!(m.compensate(2.0), forward);
    assert!((pwm_of(&m, 2.0) - 1550.0).abs() < 1e-9);
    assert!((pwm_of(&m, -20.0) - 1300.0).abs() < 1e-9);
}

/// The T200 table's zero rows beyond the dead band (1472 and 1528 us) are a measured stall:
/// its dead zone stays the smallest tabulated thrust, 0.04 kgf each way.
#[test]
fn a_tabulated_stall_keeps_the_smallest_tabulated_thrust() {
    let [reverse, forward] = karst_model().smallest_thrust_n();
    assert_eq!([reverse, forward], [-0.04 * 9.80665, 0.04 * 9.80665]);
}

/// A forward-only thruster: no reverse thrust, so its reverse limit is zero and a reverse
/// demand is commanded at neutral.
#[test]
fn a_forward_only_thruster_is_accepted() {
    let rows = vec![
        row(1000.0, 0.0, 0.0),
        row(1100.0, 0.0, 0.0),
        row(1500.0, 10.0, 50.0),
        row(2000.0, 40.0, 300.0),
    ];
    let m = ThrusterModel::new(rows, [1000.0, 1100.0], 1000.0, DeadZone::RoundToZero).unwrap();
    assert_eq!((m.min_thrust_n(), m.max_thrust_n()), (0.0, 40.0));
    assert_eq!(m.smallest_thrust_n(), [0.0, 0.0]);
    assert_eq!(m.compensate(-5.0), 0.0);
    assert_eq!(pwm_of(&m, -5.0), 1000.0);
    assert_eq!(power_of(&m, -5.0), 0.0);
    assert!((pwm_of(&m, 5.0) - 1300.0).abs() < 1e-9);
    assert!((power_of(&m, 5.0) - 25.0).abs() < 1e-9);
    assert!((pwm_of(&m, 25.0) - 1750.0).abs() < 1e-9);
}

/// A table without any thrust is refused, with a typed error.
#[test]
fn a_table_without_thrust_is_refused() {
    let rows = vec![row(1100.0, 0.0, 0.0), row(1900.0, 0.0, 0.0)];
    let e = ThrusterModel::new(rows, [1500.0, 1500.0], 1500.0, DeadZone::RoundToZero);
    assert_eq!(
        e,
        Err(ThrusterError::NoThrust {
            low: 1500.0,
            high: 1500.0
        })
    );
}

/// `ThrusterModel::new`'s error is typed: it names the row, and `?` turns it into a
/// `GeometryError`.
#[test]
fn thruster_model_errors_are_typed() {
    let mut r = rows();
    r.swap(10, 11);
    assert_eq!(
        build(r.clone()).unwrap_err(),
        ThrusterError::PwmNotIncreasing { row: 11 }
    );
    let through = || -> Result<ThrusterModel, GeometryError> { Ok(build(r.clone())?) };
    assert!(matches!(
        through(),
        Err(GeometryError::Thruster(ThrusterError::PwmNotIncreasing {
            row: 11
        }))
    ));
}

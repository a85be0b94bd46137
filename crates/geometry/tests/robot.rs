//! The karst robot against robot-geometry.md (golden values, Table A1 closed forms, rank), its
//! analytic derivatives against finite differences, the BlueROV2-style layout against a hand
//! computation, and the errors of malformed robot files.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::{DMatrix, Vector3, Vector6};
use proptest::prelude::*;
use rauv_geometry::{DeadZone, GeometryError, Robot, ThrusterModel};

fn scenario(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(rel)
}

fn karst() -> Robot {
    Robot::from_file(scenario("robots/karst.toml")).expect("karst.toml loads")
}

fn rad(alpha_deg: [f64; 2]) -> [f64; 2] {
    alpha_deg.map(f64::to_radians)
}

/// robot-geometry.md, "Golden values": A(60 deg, 80 deg), rows fx fy fz tx ty tz.
const GOLDEN_A: [[f64; 7]; 6] = [
    [
        0.9659258263,
        0.9659258263,
        0.9659258263,
        0.8191520443,
        0.8191520443,
        0.8191520443,
        0.8191520443,
    ],
    [
        0.2241438680,
        0.0,
        -0.2241438680,
        0.5735764364,
        0.0,
        -0.5735764364,
        0.0,
    ],
    [
        0.1294095226,
        -0.2588190451,
        0.1294095226,
        0.0,
        -0.5735764364,
        0.0,
        0.5735764364,
    ],
    [
        -0.0129409523,
        -0.0129409523,
        0.0129409523,
        0.0286788218,
        -0.0286788218,
        0.0286788218,
        -0.0286788218,
    ],
    [
        -0.0871191481,
        0.2578899265,
        -0.0871191481,
        -0.0409576022,
        -0.0306515747,
        0.0409576022,
        0.0306515747,
    ],
    [
        0.2474873734,
        -0.0482962913,
        -0.2474873734,
        -0.0306515747,
        -0.0409576022,
        0.0306515747,
        0.0409576022,
    ],
];

/// robot-geometry.md, "Golden values": positions r_i at (60 deg, 80 deg), rows x y z.
const GOLDEN_R: [[f64; 7]; 3] = [
    [
        0.35,
        0.35,
        0.35,
        -0.3347296355,
        -0.3347296355,
        -0.3347296355,
        -0.3347296355,
    ],
    [
        -0.175,
        0.05,
        0.175,
        -0.1969615506,
        0.05,
        0.1969615506,
        -0.05,
    ],
    [
        -0.0433012702,
        0.1732050808,
        -0.0433012702,
        -0.05,
        0.1969615506,
        0.05,
        -0.1969615506,
    ],
];

#[test]
fn golden_matrix_and_positions_at_60_80() {
    let robot = karst();
    let alpha = rad([60.0, 80.0]);
    let a = robot.configuration_matrix(&alpha);
    assert_eq!(a.shape(), (6, 7));
    // The doc prints 10 decimals: rounding error <= 5e-11, so 1e-9 is a real check.
    for (row, golden) in GOLDEN_A.iter().enumerate() {
        for (col, &g) in golden.iter().enumerate() {
            assert!(
                (a[(row, col)] - g).abs() < 1e-9,
                "A[{row}][{col}] = {} vs {g}",
                a[(row, col)]
            );
        }
    }
    for (k, golden) in GOLDEN_R.iter().enumerate() {
        for (i, &g) in golden.iter().enumerate() {
            let r = robot.pose(i, &alpha).position_m[k];
            assert!((r - g).abs() < 1e-9, "r_{}[{k}] = {r} vs {g}", i + 1);
        }
    }
}

/// Table A1 written out independently of the hinge model: u_i and r_i as robot-geometry.md
/// states them, with x_F = 0.45, x_B = -0.30, rho = 0.2, d_t = 0.05, beta = 0.
fn table_a1(i: usize, alpha_f: f64, alpha_b: f64) -> (Vector3<f64>, Vector3<f64>) {
    let h = 3f64.sqrt() / 2.0;
    let (n, s) = match i {
        0 => (Vector3::new(0.0, h, 0.5), 1.0),
        1 => (Vector3::new(0.0, 0.0, -1.0), 1.0),
        2 => (Vector3::new(0.0, -h, 0.5), -1.0),
        3 => (Vector3::new(0.0, 1.0, 0.0), -1.0),
        4 => (Vector3::new(0.0, 0.0, -1.0), 1.0),
        5 => (Vector3::new(0.0, -1.0, 0.0), -1.0),
        6 => (Vector3::new(0.0, 0.0, 1.0), 1.0),
        _ => unreachable!(),
    };
    let (x_hinge, a) = if i < 3 {
        (0.45, alpha_f)
    } else {
        (-0.30, alpha_b)
    };
    let (rho, d_t) = (0.2, 0.05);
    let e_x = Vector3::x();
    let t = e_x.cross(&n);
    let q = std::f64::consts::FRAC_PI_4;
    let u = (a - q).cos() * e_x + (a - q).sin() * n;
    let r = (x_hinge - rho * a.cos()) * e_x - rho * a.sin() * n + s * d_t * t;
    (u, r)
}

fn to6(f: Vector3<f64>, t: Vector3<f64>) -> Vector6<f64> {
    Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z)
}

fn angle_deg() -> impl Strategy<Value = f64> {
    45.0..=90.0f64
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn matches_table_a1_closed_forms(af in angle_deg(), ab in angle_deg()) {
        let robot = karst();
        let alpha = rad([af, ab]);
        for i in 0..7 {
            let (u, r) = table_a1(i, alpha[0], alpha[1]);
            let pose = robot.pose(i, &alpha);
            prop_assert!((pose.direction - u).amax() < 1e-12, "u_{}", i + 1);
            prop_assert!((pose.position_m - r).amax() < 1e-12, "r_{}", i + 1);
            let column = robot.column(i, &alpha).column;
            prop_assert!((column - to6(u, r.cross(&u))).amax() < 1e-12, "A_{}", i + 1);
        }
    }

    // Central differences of a function whose derivatives of every order are bounded by
    // about |r| + 1 < 2 (sinusoids in the angle; |r| < 0.5 m, |u| = 1):
    // first:  error <= h^2/6 |f'''| + eps |f| / h; h = 1e-5 gives ~3e-11 + ~2e-11;
    // second: error <= h^2/12 |f''''| + 4 eps |f| / h^2; h = 1e-4 gives ~2e-9 + ~9e-8.
    // Tolerances 1e-8 and 1e-6 sit well above those bounds and far below the derivatives'
    // size (~0.1..1), so a wrong sign or factor fails.
    #[test]
    fn derivatives_match_central_differences(af in angle_deg(), ab in angle_deg()) {
        let robot = karst();
        let alpha = rad([af, ab]);
        for i in 0..7 {
            let j = robot.mounts()[i].joint().expect("karst thrusters are on joints");
            let at = |h: f64| {
                let mut shifted = alpha;
                shifted[j] += h;
                robot.column(i, &shifted).column
            };
            let d = robot.column(i, &alpha);
            let (h1, h2) = (1e-5, 1e-4);
            let first = (at(h1) - at(-h1)) / (2.0 * h1);
            let second = (at(h2) - 2.0 * at(0.0) + at(-h2)) / (h2 * h2);
            prop_assert!((d.first - first).amax() < 1e-8, "first, thruster {}: {:?} vs {:?}",
                i + 1, d.first, first);
            prop_assert!((d.second - second).amax() < 1e-6, "second, thruster {}: {:?} vs {:?}",
                i + 1, d.second, second);
            // The other joint does not move this column.
            let other = 1 - j;
            let mut moved = alpha;
            moved[other] = (moved[other] + 0.1).min(90f64.to_radians());
            prop_assert!((robot.column(i, &moved).column - d.column).amax() < 1e-15);
        }
    }
}

/// Singular values of A, sorted decreasing.
fn singular_values(a: &DMatrix<f64>) -> Vec<f64> {
    let mut s: Vec<f64> = a
        .clone()
        .svd(false, false)
        .singular_values
        .iter()
        .copied()
        .collect();
    s.sort_by(|x, y| y.total_cmp(x));
    s
}

// Rank threshold: a singular value that is exactly zero comes out of the SVD at about
// eps * ||A|| ~ 1e-15 (||A|| ~ 2); the smallest true one on the grid below is 3.7e-4 (measured,
// at a 1 deg neighbour of the 45/45 corner, where it goes to zero linearly). 1e-9 sits more
// than five orders of magnitude from both.
const RANK_THRESHOLD: f64 = 1e-9;

fn rank(a: &DMatrix<f64>) -> usize {
    singular_values(a)
        .iter()
        .filter(|&&s| s > RANK_THRESHOLD)
        .count()
}

#[test]
fn rank_three_in_torpedo_pose() {
    let robot = karst();
    let a = robot.configuration_matrix(&rad([45.0, 45.0]));
    assert_eq!(rank(&a), 3, "singular values {:?}", singular_values(&a));
    // Surge, pitch and yaw remain: the sway, heave and roll rows are zero.
    for row in [1, 2, 3] {
        assert!(a.row(row).amax() < 1e-15, "row {row} is {}", a.row(row));
    }
}

#[test]
fn rank_six_on_the_rest_of_the_square() {
    let robot = karst();
    // Every degree on the edges next to the corner, every 5 deg elsewhere.
    let mut angles: Vec<f64> = (45..=50).map(f64::from).collect();
    angles.extend((55..=90).step_by(5).map(f64::from));
    let mut smallest = f64::INFINITY;
    for &af in &angles {
        for &ab in &angles {
            if af == 45.0 && ab == 45.0 {
                continue;
            }
            let a = robot.configuration_matrix(&rad([af, ab]));
            let s = singular_values(&a);
            assert_eq!(rank(&a), 6, "at ({af}, {ab}) deg: {s:?}");
            smallest = smallest.min(s[5]);
        }
    }
    assert!(smallest > 1e3 * RANK_THRESHOLD, "smallest {smallest}");
}

#[test]
fn smallest_singular_value_at_open_open() {
    let robot = karst();
    let s = singular_values(&robot.configuration_matrix(&rad([90.0, 90.0])));
    // robot-geometry.md: "about 0.07".
    assert!((0.065..0.075).contains(&s[5]), "{s:?}");
}

#[test]
fn check_angles_rejects_bad_input() {
    let robot = karst();
    assert!(robot.check_angles(&rad([45.0, 90.0])).is_ok());
    assert!(matches!(
        robot.check_angles(&[1.0]),
        Err(GeometryError::AngleCount {
            expected: 2,
            got: 1
        })
    ));
    for bad in [
        [30f64.to_radians(), 1.0],
        [f64::NAN, 1.0],
        [1.0, f64::INFINITY],
    ] {
        assert!(matches!(
            robot.check_angles(&bad),
            Err(GeometryError::AngleOutOfRange { .. })
        ));
    }
}

// ---------------------------------------------------------------------------------------
// The BlueROV2-Heavy-style fixed layout.

#[test]
fn bluerov2_heavy_matches_hand_computation() {
    let robot = Robot::from_file(scenario("robots/bluerov2-heavy.toml")).expect("loads");
    assert_eq!(robot.joint_count(), 0);
    assert_eq!(robot.thruster_count(), 8);
    assert!(robot.mounts().iter().all(|m| m.joint().is_none()));
    let c = std::f64::consts::FRAC_1_SQRT_2;
    // Horizontal (x, y, z) m and (ux, uy): column (ux, uy, 0, -z uy, z ux, x uy - y ux).
    let horizontal = [
        ([0.156, 0.111, 0.085], [c, -c]),
        ([0.156, -0.111, 0.085], [c, c]),
        ([-0.156, 0.111, 0.085], [c, c]),
        ([-0.156, -0.111, 0.085], [c, -c]),
    ];
    // Vertical (x, y, z) m, u = (0, 0, -1): column (0, 0, -1, -y, x, 0).
    let vertical = [
        [0.120, 0.218, 0.0],
        [0.120, -0.218, 0.0],
        [-0.120, 0.218, 0.0],
        [-0.120, -0.218, 0.0],
    ];
    let mut expected = DMatrix::zeros(6, 8);
    for (i, ([x, y, z], [ux, uy])) in horizontal.into_iter().enumerate() {
        let col = [ux, uy, 0.0, -z * uy, z * ux, x * uy - y * ux];
        expected.set_column(i, &Vector6::from(col));
    }
    for (i, [x, y, _z]) in vertical.into_iter().enumerate() {
        expected.set_column(4 + i, &Vector6::new(0.0, 0.0, -1.0, -y, x, 0.0));
    }
    let a = robot.configuration_matrix(&[]);
    assert!(
        (&a - &expected).amax() < 1e-12,
        "A = {a}expected {expected}"
    );
    assert_eq!(rank(&a), 6);
    // Fixed thrusters have zero derivatives.
    for i in 0..8 {
        let d = robot.column(i, &[]);
        assert_eq!(d.first, Vector6::zeros());
        assert_eq!(d.second, Vector6::zeros());
    }
    assert!(robot.check_angles(&[]).is_ok());
}

// ---------------------------------------------------------------------------------------
// tilt3: three joints, four thrusters, the wrench space reached only by tilting.

fn tilt3() -> Robot {
    Robot::from_file(scenario("robots/tilt3.toml")).expect("tilt3.toml loads")
}

/// Angle triples (deg) spread over tilt3's box: a fixed lattice offset from the grid lines,
/// so no component is a special angle.
fn tilt3_angles() -> Vec<[f64; 3]> {
    let values = [-83.0, -41.0, -7.0, 23.0, 58.0, 89.0];
    let mut out = Vec::new();
    for (i, &a) in values.iter().enumerate() {
        for (j, &b) in values.iter().enumerate() {
            out.push([a, b, values[(i + 2 * j) % values.len()]]);
        }
    }
    out
}

/// The file against a hand computation: each pod pivots about its own centre, so its
/// position is fixed and its direction is `cos(theta) e_x + sin(theta) (h x e_x)` for its
/// hinge axis `h` (perpendicular to e_x): the front pods about e_y, the rear pods about
/// axes leaning 20 deg outboard from e_z.
#[test]
fn tilt3_matches_hand_computation() {
    let robot = tilt3();
    assert_eq!((robot.joint_count(), robot.thruster_count()), (3, 4));
    for j in robot.joints() {
        assert_eq!(
            (j.min_rad, j.max_rad),
            (-90f64.to_radians(), 90f64.to_radians())
        );
        assert_eq!(
            (j.rate_max_rad_s, j.reference_rad),
            (30f64.to_radians(), 0.0)
        );
    }
    let (s20, c20) = 20f64.to_radians().sin_cos();
    // (joint, position, hinge axis)
    let pods = [
        (0, [0.30, -0.20, -0.05], [0.0, 1.0, 0.0]),
        (1, [0.30, 0.20, -0.05], [0.0, 1.0, 0.0]),
        (2, [-0.30, -0.15, 0.08], [0.0, -s20, c20]),
        (2, [-0.30, 0.15, 0.08], [0.0, s20, c20]),
    ];
    let mut checked = 0;
    for alpha_deg in tilt3_angles() {
        let alpha = alpha_deg.map(f64::to_radians);
        let a = robot.configuration_matrix(&alpha);
        for (i, (joint, r, h)) in pods.iter().enumerate() {
            let (r, h) = (Vector3::from(*r), Vector3::from(*h));
            let (s, c) = alpha[*joint].sin_cos();
            let u = Vector3::x() * c + h.cross(&Vector3::x()) * s;
            let expected = to6(u, r.cross(&u));
            assert!(
                (a.column(i) - expected).amax() < 1e-12,
                "pod {i} at {alpha_deg:?}"
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 4 * 36);
}

/// At 0/0/0 every thrust is along x: rank 3 (surge, pitch, yaw; no sway, heave or roll).
/// Elsewhere A has rank 4 (four thrusters), so a 6-D demand is never attainable at fixed
/// angles in general, but the map `(alpha, F) -> A(alpha) F` has a Jacobian
/// `[sum_i a_i' F_i per joint, A]` of rank 6: near such a point every wrench is
/// attainable, with the joints moving.
#[test]
fn tilt3_reaches_the_wrench_space_only_by_tilting() {
    let robot = tilt3();
    let a = robot.configuration_matrix(&[0.0; 3]);
    assert_eq!(rank(&a), 3, "{:?}", singular_values(&a));
    for row in [1, 2, 3] {
        assert!(a.row(row).amax() < 1e-15, "row {row} is {}", a.row(row));
    }
    let forces = [7.0, -5.0, 11.0, 3.0];
    let mut checked = 0;
    for alpha_deg in tilt3_angles() {
        let alpha = alpha_deg.map(f64::to_radians);
        let a = robot.configuration_matrix(&alpha);
        assert_eq!(rank(&a), 4, "at {alpha_deg:?}: {:?}", singular_values(&a));
        let mut jacobian = DMatrix::zeros(6, 7);
        for (i, f) in forces.iter().enumerate() {
            let joint = robot.mounts()[i].joint().expect("every pod is on a joint");
            let first = robot.column(i, &alpha).first * *f;
            let mut col = jacobian.column_mut(joint);
            col += first;
        }
        jacobian.view_mut((0, 3), (6, 4)).copy_from(&a);
        assert_eq!(
            rank(&jacobian),
            6,
            "at {alpha_deg:?}: {:?}",
            singular_values(&jacobian)
        );
        checked += 1;
    }
    assert_eq!(checked, 36);
}

// ---------------------------------------------------------------------------------------
// Errors of malformed robot files.

/// Writes `text` as a robot file in a fresh temp dir (with the T200 table beside it) and
/// returns its path.
fn write_robot(text: &str) -> PathBuf {
    static COUNT: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "rauv-geometry-test-{}-{}",
        std::process::id(),
        COUNT.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(scenario("thrusters/t200-16v.csv"), dir.join("t200.csv")).unwrap();
    let path = dir.join("robot.toml");
    std::fs::write(&path, text).unwrap();
    path
}

const MODEL: &str = r#"
[thruster_model]
table = "t200.csv"
dead_band_us = [1475.0, 1525.0]
neutral_us = 1500.0
dead_zone = "round-to-zero"

[[joints]]
name = "j"
min_deg = 0.0
max_deg = 90.0
rate_max_deg_s = 30.0
reference_deg = 0.0
"#;

fn robot_with_thruster(thruster: &str) -> String {
    format!("name = \"bad\"\n{MODEL}\n[[thrusters]]\nname = \"t1\"\n{thruster}\n")
}

const GOOD_THRUSTER: &str = r#"joint = "j"
hinge_point_m = [0.0, 0.0, 0.0]
hinge_axis = [0.0, 0.0, 1.0]
position_m = [1.0, 0.0, 0.0]
direction = [1.0, 0.0, 0.0]"#;

/// Parses `text` both ways: from a string (the structured error) and from a file (the
/// error that names the file).
fn both_errors(text: &str) -> (GeometryError, GeometryError, PathBuf) {
    let path = write_robot(text);
    let from_str = Robot::from_toml_str(text, path.parent().unwrap()).unwrap_err();
    let from_file = Robot::from_file(&path).unwrap_err();
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    (from_str, from_file, path)
}

fn assert_names_file(e: &GeometryError, path: &Path, words: &[&str]) {
    let message = e.to_string();
    assert!(message.contains(&path.display().to_string()), "{message}");
    for w in words {
        assert!(message.contains(w), "`{w}` not in: {message}");
    }
    assert!(!message.contains('\n'), "not one line: {message}");
}

#[test]
fn good_jointed_thruster_loads() {
    let path = write_robot(&robot_with_thruster(GOOD_THRUSTER));
    let robot = Robot::from_file(&path).unwrap();
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    // Turning 90 deg about +z moves (1, 0, 0) to (0, 1, 0), pointing along +y.
    let pose = robot.pose(0, &[90f64.to_radians()]);
    assert!((pose.position_m - Vector3::y()).amax() < 1e-15);
    assert!((pose.direction - Vector3::y()).amax() < 1e-15);
}

#[test]
fn malformed_toml_is_a_parse_error() {
    let (s, f, path) = both_errors("name = \"bad\nthrusters = [");
    assert!(matches!(s, GeometryError::Parse { .. }), "{s:?}");
    assert!(
        matches!(&f, GeometryError::Parse { path: p, .. } if *p == path),
        "{f:?}"
    );
    assert_names_file(&f, &path, &["line 1"]);
}

/// Regression: toml's `Display` is a multi-line source snippet, so a bad robot file gave a
/// multi-line error (and a multi-line CLI message); the parse error is now one line with its
/// line and column.
#[test]
fn regression_toml_parse_error_is_one_line() {
    let text = "name = \"x\"\nthrusters = []\n[thruster_model]\ntable = 3\n";
    let e = Robot::from_toml_str(text, Path::new(".")).unwrap_err();
    let message = e.to_string();
    assert!(!message.contains('\n'), "{message}");
    assert!(message.contains("line 4, column 9"), "{message}");
}

#[test]
fn unknown_key_is_a_parse_error_naming_it() {
    let text = robot_with_thruster(&format!("{GOOD_THRUSTER}\nthrust_scale = 2.0"));
    let (s, f, path) = both_errors(&text);
    assert!(matches!(s, GeometryError::Parse { .. }), "{s:?}");
    assert!(matches!(f, GeometryError::Parse { .. }), "{f:?}");
    assert_names_file(&f, &path, &["thrust_scale"]);
}

#[test]
fn unknown_joint_is_named() {
    let text = robot_with_thruster(&GOOD_THRUSTER.replace("joint = \"j\"", "joint = \"k\""));
    let (s, f, path) = both_errors(&text);
    assert_eq!(
        s,
        GeometryError::UnknownJoint {
            thruster: "t1".into(),
            joint: "k".into()
        }
    );
    assert_names_file(&f, &path, &["t1", "`k`"]);
}

#[test]
fn jointed_thruster_without_hinge_keys() {
    for key in ["hinge_point_m", "hinge_axis"] {
        let thruster: String = GOOD_THRUSTER
            .lines()
            .filter(|l| !l.starts_with(key))
            .collect::<Vec<_>>()
            .join("\n");
        let (s, f, path) = both_errors(&robot_with_thruster(&thruster));
        assert_eq!(
            s,
            GeometryError::MissingKey {
                thruster: "t1".into(),
                key: key.into()
            }
        );
        assert_names_file(&f, &path, &[key]);
    }
}

#[test]
fn zero_or_non_finite_vectors() {
    let cases = [
        (
            "direction = [1.0, 0.0, 0.0]",
            "direction = [0.0, 0.0, 0.0]",
            "direction",
        ),
        (
            "hinge_axis = [0.0, 0.0, 1.0]",
            "hinge_axis = [0.0, 0.0, 0.0]",
            "hinge_axis",
        ),
        (
            "position_m = [1.0, 0.0, 0.0]",
            "position_m = [nan, 0.0, 0.0]",
            "position_m",
        ),
        (
            "hinge_point_m = [0.0, 0.0, 0.0]",
            "hinge_point_m = [inf, 0.0, 0.0]",
            "hinge_point_m",
        ),
    ];
    for (good, bad, key) in cases {
        let (s, f, path) = both_errors(&robot_with_thruster(&GOOD_THRUSTER.replace(good, bad)));
        assert_eq!(
            s,
            GeometryError::BadVector {
                thruster: "t1".into(),
                key: key.into()
            }
        );
        assert_names_file(&f, &path, &[key]);
    }
}

#[test]
fn missing_file_and_missing_table_are_io_errors() {
    let missing = std::env::temp_dir().join("rauv-geometry-test-no-such-robot.toml");
    let e = Robot::from_file(&missing).unwrap_err();
    assert!(
        matches!(&e, GeometryError::Io { path, .. } if *path == missing),
        "{e:?}"
    );
    let text = robot_with_thruster(GOOD_THRUSTER).replace("t200.csv", "none.csv");
    let (_, f, _) = both_errors(&text);
    assert!(
        matches!(&f, GeometryError::Io { path, .. } if path.ends_with("none.csv")),
        "{f:?}"
    );
}

#[test]
fn bad_joint_limits() {
    let text = robot_with_thruster(GOOD_THRUSTER).replace("max_deg = 90.0", "max_deg = -1.0");
    let (s, _, _) = both_errors(&text);
    assert!(
        matches!(s, GeometryError::InvalidJoint { ref joint, .. } if joint == "j"),
        "{s:?}"
    );
}

#[test]
fn extra_array_values_are_a_parse_error_naming_the_key() {
    let text = robot_with_thruster(&GOOD_THRUSTER.replace(
        "direction = [1.0, 0.0, 0.0]",
        "direction = [1.0, 0.0, 0.0, 5.0]",
    ));
    let (s, f, path) = both_errors(&text);
    assert!(matches!(s, GeometryError::Parse { .. }), "{s:?}");
    assert_names_file(&f, &path, &["thrusters[0].direction", "4 values where 3"]);
}

#[test]
fn duplicate_names_and_idle_joints_are_errors() {
    let second = format!("[[thrusters]]\nname = \"t1\"\n{GOOD_THRUSTER}\n");
    let (s, _, _) = both_errors(&format!("{}{second}", robot_with_thruster(GOOD_THRUSTER)));
    assert_eq!(
        s,
        GeometryError::DuplicateName {
            kind: "thruster",
            name: "t1".into()
        }
    );
    let joint = "[[joints]]\nname = \"j\"\nmin_deg = 0.0\nmax_deg = 9.0\nrate_max_deg_s = 1.0\nreference_deg = 0.0\n";
    let (s, _, _) = both_errors(&format!("{}{joint}", robot_with_thruster(GOOD_THRUSTER)));
    assert_eq!(
        s,
        GeometryError::DuplicateName {
            kind: "joint",
            name: "j".into()
        }
    );
    let idle = joint.replace("\"j\"", "\"k\"");
    let (s, _, _) = both_errors(&format!("{}{idle}", robot_with_thruster(GOOD_THRUSTER)));
    assert!(
        matches!(&s, GeometryError::InvalidJoint { joint, reason } if joint == "k" && reason.contains("no thruster")),
        "{s:?}"
    );
}

/// Regression: an inverted dead band was reported against the thruster table, not the
/// robot file that holds the key.
#[test]
fn bad_dead_band_names_the_robot_file_and_key() {
    let text = robot_with_thruster(GOOD_THRUSTER).replace(
        "dead_band_us = [1475.0, 1525.0]",
        "dead_band_us = [1525.0, 1475.0]",
    );
    let (_, f, path) = both_errors(&text);
    assert_names_file(&f, &path, &["thruster_model: `dead_band_us`", "1525"]);
}

/// Regression: a component above about 1e154 overflowed the norm, and the direction
/// normalised to a zero vector (a dead thruster) without an error.
#[test]
fn huge_direction_components_normalise_exactly() {
    let huge = GOOD_THRUSTER
        .replace(
            "direction = [1.0, 0.0, 0.0]",
            "direction = [1e300, 1e300, 0.0]",
        )
        .replace(
            "hinge_axis = [0.0, 0.0, 1.0]",
            "hinge_axis = [0.0, 0.0, 1e200]",
        );
    let path = write_robot(&robot_with_thruster(&huge));
    let robot = Robot::from_file(&path).unwrap();
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    let pose = robot.pose(0, &[0.0]);
    let half = std::f64::consts::FRAC_1_SQRT_2;
    assert!((pose.direction - Vector3::new(half, half, 0.0)).amax() < 1e-15);
    assert!((robot.mounts()[0].hinge().unwrap().axis().into_inner() - Vector3::z()).amax() < 1e-15);
}

/// Regression: hinge keys on a thruster without `joint` were silently ignored.
#[test]
fn hinge_keys_on_a_fixed_thruster_are_refused() {
    for key in ["hinge_point_m", "hinge_axis"] {
        let thruster: String = GOOD_THRUSTER
            .lines()
            .filter(|l| l.starts_with(key) || !l.starts_with("hinge"))
            .filter(|l| !l.starts_with("joint"))
            .collect::<Vec<_>>()
            .join("\n");
        let (s, f, path) = both_errors(&robot_with_thruster(&thruster));
        assert_eq!(
            s,
            GeometryError::HingeWithoutJoint {
                thruster: "t1".into(),
                key: key.into()
            }
        );
        assert_names_file(&f, &path, &[key, "no `joint`"]);
    }
}

/// Regression: `rate_max_deg_s = 1e-320` (subnormal) was accepted as a rate limit.
#[test]
fn a_subnormal_rate_limit_is_refused() {
    let text = robot_with_thruster(GOOD_THRUSTER)
        .replace("rate_max_deg_s = 30.0", "rate_max_deg_s = 1e-320");
    let (s, f, path) = both_errors(&text);
    assert!(matches!(s, GeometryError::InvalidJoint { .. }), "{s}");
    assert_names_file(&f, &path, &["joint `j`", "subnormal"]);
}

/// Regression: a joint name used twice was reported as an unknown joint of a thruster.
#[test]
fn a_joint_name_used_twice_is_named() {
    let text = std::fs::read_to_string(scenario("robots/karst.toml"))
        .unwrap()
        .replacen("name = \"alpha_B\"", "name = \"alpha_F\"", 1)
        .replace(
            "\"../thrusters/t200-16v.csv\"",
            &format!(
                "{:?}",
                scenario("thrusters/t200-16v.csv").display().to_string()
            ),
        );
    let e = Robot::from_toml_str(&text, Path::new(".")).unwrap_err();
    assert_eq!(
        e,
        GeometryError::DuplicateName {
            kind: "joint",
            name: "alpha_F".into()
        }
    );
}

// Thruster models without a bench table: limits in the file, per thruster.

/// Two fixed thrusters; `model` is the `[thruster_model]` section (or nothing) and `own` the
/// second thruster's own keys.
fn two_thrusters(model: &str, own: &str) -> String {
    format!(
        "name = \"limits\"\n{model}\n\
         [[thrusters]]\nname = \"t1\"\nposition_m = [0.0, 0.0, 0.0]\ndirection = [1.0, 0.0, 0.0]\n\
         [[thrusters]]\nname = \"t2\"\nposition_m = [0.0, 1.0, 0.0]\ndirection = [1.0, 0.0, 0.0]\n{own}\n"
    )
}

const LIMITS: &str = "[thruster_model]\nthrust_range_n = [-40.0, 40.0]\n";

const TABLE: &str = "[thruster_model]\ntable = \"t200.csv\"\ndead_band_us = [1475.0, 1525.0]\n\
                     neutral_us = 1500.0\ndead_zone = \"round-to-zero\"\n";

fn load(text: &str) -> Robot {
    let path = write_robot(text);
    let robot = Robot::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    robot
}

/// The limits form reads into the model `ThrusterModel::limits` builds in code, with no
/// table: no PWM and no power, but the limits and a compensation that changes nothing.
#[test]
fn a_limits_only_model_round_trips() {
    let robot = load(&two_thrusters(LIMITS, ""));
    let expected = ThrusterModel::limits(-40.0, 40.0).unwrap();
    assert_eq!(robot.thruster_models(), &[expected.clone(), expected][..]);
    let model = robot.thruster_model(1);
    assert!(!model.has_table());
    assert_eq!((model.min_thrust_n(), model.max_thrust_n()), (-40.0, 40.0));
    assert_eq!(model.smallest_thrust_n(), [0.0, 0.0]);
    for t in [-40.0, -1e-9, 0.0, 1e-9, 0.3, 40.0] {
        assert_eq!(model.compensate(t), t);
    }
    assert_eq!(model.compensate(50.0), 40.0);
    assert_eq!((model.pwm_us(1.0), model.power_w(1.0)), (None, None));
    assert_eq!(robot.thruster_without_table(), Some(0));
    assert_eq!(robot.power_sum_w(&[1.0, 2.0]), None);
}

/// A thruster's own `thrust_range_n` and dead zone override the table default for it alone;
/// the other keeps the table (the T200's, with PWM and power).
#[test]
fn a_thruster_overrides_the_default_with_its_own_limits() {
    let own =
        "thrust_range_n = [-10.0, 20.0]\ndead_zone_n = [-0.5, 1.0]\ndead_zone = \"round-to-min\"";
    let robot = load(&two_thrusters(TABLE, own));
    assert_eq!(
        robot.thruster_model(0),
        &ThrusterModel::t200_16v(DeadZone::RoundToZero)
    );
    let expected =
        ThrusterModel::limits_with_dead_zone(-10.0, 20.0, [-0.5, 1.0], DeadZone::RoundToMin)
            .unwrap();
    assert_eq!(robot.thruster_model(1), &expected);
    let own_model = robot.thruster_model(1);
    assert_eq!(own_model.compensate(0.2), 1.0);
    assert_eq!(own_model.compensate(-0.2), -0.5);
    assert_eq!(own_model.compensate(25.0), 20.0);
    assert_eq!(robot.thruster_without_table(), Some(1));
    assert!(robot.thruster_model(0).pwm_us(1.0).is_some());
    // Round to zero with the same dead zone.
    let robot = load(&two_thrusters(
        TABLE,
        &own.replace("round-to-min", "round-to-zero"),
    ));
    assert_eq!(robot.thruster_model(1).compensate(0.2), 0.0);
    // A file whose every thruster has its own range needs no [thruster_model].
    let both = two_thrusters("", "thrust_range_n = [-1.0, 2.0]").replace(
        "direction = [1.0, 0.0, 0.0]\n[[",
        "direction = [1.0, 0.0, 0.0]\nthrust_range_n = [-3.0, 4.0]\n[[",
    );
    let robot = load(&both);
    assert_eq!(robot.thruster_model(0).min_thrust_n(), -3.0);
    assert_eq!(robot.thruster_model(1).max_thrust_n(), 2.0);
}

/// Every bad limits key is an error naming the file, the section (the thruster) and the key.
#[test]
fn bad_limits_keys_name_the_file_thruster_and_key() {
    let cases = [
        // (section, own keys of t2, words)
        ("[thruster_model]\nthrust_range_n = [40.0, -40.0]\n", "", &["thruster_model", "`thrust_range_n`", "40"][..]),
        ("[thruster_model]\nthrust_range_n = [nan, 40.0]\n", "", &["thruster_model", "`thrust_range_n`", "NaN"]),
        ("[thruster_model]\nthrust_range_n = [5.0, 40.0]\n", "", &["thruster_model", "`thrust_range_n`"]),
        ("[thruster_model]\nthrust_range_n = [0.0, 0.0]\n", "", &["thruster_model", "`thrust_range_n`"]),
        (LIMITS, "thrust_range_n = [-10.0, inf]", &["thruster `t2`", "`thrust_range_n`"]),
        (LIMITS, "thrust_range_n = [-10.0, 10.0]\ndead_zone_n = [-0.5, 12.0]\ndead_zone = \"round-to-min\"", &["thruster `t2`", "`dead_zone_n`", "12"]),
        (LIMITS, "thrust_range_n = [-10.0, 10.0]\ndead_zone_n = [0.5, 1.0]\ndead_zone = \"round-to-min\"", &["thruster `t2`", "`dead_zone_n`"]),
        (LIMITS, "thrust_range_n = [-10.0, 10.0]\ndead_zone_n = [-10.0, 1.0]\ndead_zone = \"round-to-min\"", &["thruster `t2`", "`dead_zone_n`"]),
        (LIMITS, "thrust_range_n = [-10.0, 10.0]\ndead_zone_n = [-0.5, 1.0]", &["thruster `t2`", "`dead_zone`", "missing"]),
        (LIMITS, "thrust_range_n = [-10.0, 10.0]\ndead_zone = \"round-to-min\"", &["thruster `t2`", "`dead_zone_n`", "missing"]),
        (TABLE, "dead_zone_n = [-0.5, 1.0]\ndead_zone = \"round-to-min\"", &["thruster `t2`", "`thrust_range_n`", "missing"]),
        (TABLE, "dead_zone = \"round-to-min\"", &["thruster `t2`", "`thrust_range_n`", "missing"]),
        ("", "thrust_range_n = [-1.0, 1.0]", &["thruster `t1`", "`thrust_range_n`", "[thruster_model]"]),
        (LIMITS, "thrust_range = [-1.0, 1.0]", &["thrust_range"]),
        ("[thruster_model]\nthrust_range_n = [-40.0, 40.0]\nneutral_us = 1500.0\n", "", &["thruster_model", "`neutral_us`"]),
        ("[thruster_model]\nthrust_range_n = [-40.0, 40.0]\ndead_zone_n = [-1.0, 1.0]\n", "", &["thruster_model", "`dead_zone`", "missing"]),
        ("[thruster_model]\nthrust_range_n = [-40.0, 40.0, 1.0]\n", "", &["thruster_model.thrust_range_n", "3 values"]),
        (&format!("{TABLE}thrust_range_n = [-40.0, 40.0]\n"), "", &["thruster_model", "`thrust_range_n`", "not both"]),
        (&TABLE.replace("dead_zone = \"round-to-zero\"\n", ""), "", &["thruster_model", "`dead_zone`", "missing"]),
        (&format!("{TABLE}dead_zone_n = [-1.0, 1.0]\n"), "", &["thruster_model", "`dead_zone_n`"]),
        ("[thruster_model]\ndead_zone = \"round-to-zero\"\n", "", &["thruster_model", "`thrust_range_n`", "missing"]),
    ];
    for (model, own, words) in cases {
        let (from_str, from_file, path) = both_errors(&two_thrusters(model, own));
        assert_names_file(&from_file, &path, words);
        let _ = from_str;
    }
    // From a string, the structured error.
    let text = two_thrusters(LIMITS, "thrust_range_n = [3.0, 1.0]");
    let e = Robot::from_toml_str(&text, Path::new(".")).unwrap_err();
    assert!(
        matches!(&e, GeometryError::ModelKey { section, key, .. }
            if section == "thruster `t2`" && key == "thrust_range_n"),
        "{e:?}"
    );
}

/// The constructors in code refuse what the file refuses, with typed errors.
#[test]
fn limits_constructors_refuse_bad_ranges() {
    use rauv_geometry::ThrusterError;
    assert!(matches!(
        ThrusterModel::limits(1.0, 2.0),
        Err(ThrusterError::ThrustRange { .. })
    ));
    assert!(matches!(
        ThrusterModel::limits(f64::NAN, 2.0),
        Err(ThrusterError::ThrustRange { .. })
    ));
    let dz = |smallest| {
        ThrusterModel::limits_with_dead_zone(-10.0, 10.0, smallest, DeadZone::RoundToZero)
    };
    for bad in [
        [0.5, 1.0],
        [-1.0, -0.5],
        [-10.0, 1.0],
        [-1.0, 10.0],
        [f64::NAN, 1.0],
    ] {
        assert!(
            matches!(dz(bad), Err(ThrusterError::DeadZoneRange { .. })),
            "{bad:?}"
        );
    }
    assert!(dz([-1.0, 1.0]).is_ok());
    // A forward-only thruster has no reverse dead zone.
    let forward_only =
        ThrusterModel::limits_with_dead_zone(0.0, 10.0, [0.0, 1.0], DeadZone::RoundToMin);
    assert_eq!(forward_only.unwrap().compensate(-3.0), 0.0);
    assert!(matches!(
        ThrusterModel::limits_with_dead_zone(0.0, 10.0, [-1.0, 1.0], DeadZone::RoundToMin),
        Err(ThrusterError::DeadZoneRange { .. })
    ));
    // Robot::new wants one model per thruster.
    let mount = rauv_geometry::Mount::fixed("m", Vector3::zeros(), Vector3::x()).unwrap();
    let e = Robot::new("r", vec![], vec![mount], vec![]).unwrap_err();
    assert!(
        matches!(
            e,
            GeometryError::ModelCount {
                thrusters: 1,
                models: 0
            }
        ),
        "{e:?}"
    );
}

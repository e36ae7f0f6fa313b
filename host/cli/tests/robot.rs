//! `inhand robot list|fk|ik` at the command line (`docs/teleop/core.md` section 3.5): the JSON
//! shapes, the uHand index finger's pose at zero, refused joint counts, the coupling, an IK
//! round trip and an unreachable target, and the myCobot 280 with its Table 3 limits.

mod common;

use common::{fails, ok};
use serde_json::Value;

fn json(args: &[&str]) -> Value {
    serde_json::from_str(&ok(args)).expect("JSON output")
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

fn norm(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Comma-separated numbers, as `--joints` and `--position` take them.
fn csv(values: &[f64]) -> String {
    values
        .iter()
        .map(|x| format!("{x}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// `inhand robot fk` of `robot` at `joints`: the tip position.
fn fk_position(robot: &str, joints: &[f64]) -> Vec<f64> {
    let fk = json(&[
        "robot",
        "fk",
        "--robot",
        robot,
        "--joints",
        &csv(joints),
        "--json",
    ]);
    numbers(&fk["position"])
}

/// FK of the joints an IK answered reaches `position` within a micrometre.
fn assert_fk_reaches(robot: &str, joints: &[f64], position: &[f64]) {
    let err = norm(&fk_position(robot, joints), position);
    assert!(err < 1e-6, "{robot}: round trip off by {err} m");
}

#[test]
fn list_shows_both_index_fingers_with_their_limits() {
    let v = json(&["robot", "list", "--json"]);
    let robots = v["robots"].as_array().expect("robots");
    for name in ["uhand-index", "human-index"] {
        let r = robots
            .iter()
            .find(|r| r["name"] == name)
            .unwrap_or_else(|| panic!("{name} missing"));
        assert_eq!(r["joints"], 4, "{name}");
        let limits = r["limits"].as_array().unwrap();
        assert_eq!(limits.len(), 4);
        for l in limits {
            let [lo, hi] = numbers(l)[..] else {
                panic!("{l}")
            };
            assert!(lo < hi && lo.abs() < 2.0 && hi.abs() < 2.0, "radians: {l}");
        }
        assert_eq!(r["dh"].as_array().unwrap().len(), 4);
        assert_eq!(r["velocity_limits"].as_array().unwrap().len(), 4);
    }
    let uhand = robots.iter().find(|r| r["name"] == "uhand-index").unwrap();
    assert!(uhand["coupling"].is_object());
    let human = robots.iter().find(|r| r["name"] == "human-index").unwrap();
    assert!(human["coupling"].is_null());
}

#[test]
fn fk_at_zero_is_the_straight_finger() {
    let v = json(&[
        "robot",
        "fk",
        "--robot",
        "uhand-index",
        "--joints",
        "0,0,0,0",
        "--json",
    ]);
    assert_eq!(v["robot"], "uhand-index");
    assert_eq!(v["convention"], "standard");
    assert_eq!(v["dh"].as_array().unwrap().len(), 4);
    let p = numbers(&v["position"]);
    assert!(norm(&p, &[0.08, 0.0, 0.0]) < 1e-12, "{p:?}");
    // The rotation: row-major 3x3, orthonormal, x along the finger; row 1's alpha of 90 deg
    // turns z into -y.
    let r: Vec<Vec<f64>> = v["rotation"]
        .as_array()
        .unwrap()
        .iter()
        .map(numbers)
        .collect();
    assert_eq!(r.len(), 3);
    let expected = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]];
    for (row, e) in r.iter().zip(expected) {
        assert!(norm(row, &e) < 1e-12, "{r:?}");
    }
}

#[test]
fn fk_refuses_a_wrong_joint_count_naming_expected_and_got() {
    let err = fails(&[
        "robot",
        "fk",
        "--robot",
        "uhand-index",
        "--joints",
        "0,0,0",
        "--json",
    ]);
    assert!(err.contains("uhand-index"), "{err}");
    assert!(err.contains('4') && err.contains('3'), "{err}");
    let err = fails(&["robot", "fk", "--robot", "no-such", "--joints", "0"]);
    assert!(
        err.contains("no-such") && err.contains("uhand-index"),
        "{err}"
    );
}

#[test]
fn fk_coupled_follows_the_single_servo() {
    let open = json(&[
        "robot",
        "fk",
        "--robot",
        "uhand-index",
        "--joints",
        "0",
        "--coupled",
        "--json",
    ]);
    assert!(norm(&numbers(&open["position"]), &[0.08, 0.0, 0.0]) < 1e-12);
    let v = json(&[
        "robot",
        "fk",
        "--robot",
        "uhand-index",
        "--joints",
        "0.5",
        "--coupled",
        "--json",
    ]);
    assert_eq!(v["u"], 0.5);
    let q = numbers(&v["joints"]);
    let expected: Vec<f64> = [0.0f64, 15.0, 45.0, 50.0]
        .iter()
        .map(|d| d.to_radians())
        .collect();
    assert!(norm(&q, &expected) < 1e-12, "{q:?}");
    // The same pose through the four-joint chain.
    let joints = csv(&q);
    let direct = json(&[
        "robot",
        "fk",
        "--robot",
        "uhand-index",
        "--joints",
        &joints,
        "--json",
    ]);
    assert!(norm(&numbers(&direct["position"]), &numbers(&v["position"])) < 1e-12);
    let err = fails(&[
        "robot",
        "fk",
        "--robot",
        "human-index",
        "--joints",
        "0.5",
        "--coupled",
    ]);
    assert!(err.contains("human-index"), "{err}");
}

#[test]
fn ik_round_trip_and_an_unreachable_target() {
    // A target made by FK of a pose inside the limits.
    let p = fk_position("human-index", &[0.1, 0.6, 0.8, 0.5]);
    let position = csv(&p);
    let ik = json(&[
        "robot",
        "ik",
        "--robot",
        "human-index",
        "--position",
        &position,
        "--json",
    ]);
    assert_eq!(ik["converged"], true, "{ik}");
    assert_fk_reaches("human-index", &numbers(&ik["joints"]), &p);
    assert!(ik["position_error_m"].as_f64().unwrap() < 1e-6);

    // 0.2 m is beyond the 80 mm finger: not converged, the answer inside the limits.
    let far = json(&[
        "robot",
        "ik",
        "--robot",
        "uhand-index",
        "--position",
        "0.2,0,0.05",
        "--json",
    ]);
    assert_eq!(far["converged"], false, "{far}");
    assert!(far["position_error_m"].as_f64().unwrap() > 0.1);
    let list = json(&["robot", "list", "--json"]);
    let uhand = list["robots"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == "uhand-index")
        .unwrap()
        .clone();
    for (q, l) in numbers(&far["joints"])
        .iter()
        .zip(uhand["limits"].as_array().unwrap())
    {
        let [lo, hi] = numbers(l)[..] else { panic!() };
        assert!((lo..=hi).contains(q), "{q} outside [{lo}, {hi}]");
    }
}

#[test]
fn mycobot280_is_listed_with_table_3_and_its_ik_round_trips() {
    let list = json(&["robot", "list", "--json"]);
    let r = list["robots"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == "mycobot280")
        .expect("mycobot280 listed")
        .clone();
    assert_eq!(r["joints"], 6);
    assert_eq!(r["convention"], "modified");
    assert!(r["coupling"].is_null());
    // The quadruped-with-arm paper's Table 3, radians (three decimals; it prints 3.14, not pi).
    #[allow(clippy::approx_constant)]
    let table3 = [2.932, 2.356, 2.618, 2.531, 2.880, 3.14];
    let limits = r["limits"].as_array().unwrap();
    for (l, t) in limits.iter().zip(table3) {
        let [lo, hi] = numbers(l)[..] else {
            panic!("{l}")
        };
        assert!(lo == -hi && (hi - t).abs() < 2e-3, "{l} vs {t}");
    }

    let p = fk_position("mycobot280", &[0.3, -0.6, -0.9, -0.8, 0.2, 0.0]);
    let position = csv(&p);
    let ik = json(&[
        "robot",
        "ik",
        "--robot",
        "mycobot280",
        "--position",
        &position,
        "--from",
        "0.2,-0.5,-0.8,-0.7,0.1,0",
        "--json",
    ]);
    assert_eq!(ik["converged"], true, "{ik}");
    let q = numbers(&ik["joints"]);
    for (v, l) in q.iter().zip(limits) {
        let [lo, hi] = numbers(l)[..] else { panic!() };
        assert!((lo..=hi).contains(v), "{v} outside [{lo}, {hi}]");
    }
    assert_fk_reaches("mycobot280", &q, &p);

    // Half a metre up is beyond the 280 mm arm: not converged, still inside the limits.
    let far = json(&[
        "robot",
        "ik",
        "--robot",
        "mycobot280",
        "--position",
        "0,0,0.7",
        "--json",
    ]);
    assert_eq!(far["converged"], false, "{far}");
    for (v, l) in numbers(&far["joints"]).iter().zip(limits) {
        let [lo, hi] = numbers(l)[..] else { panic!() };
        assert!((lo..=hi).contains(v));
    }
}

#[test]
fn kuka_lwr4_and_the_dlr_hit_finger_join_the_list() {
    let v = json(&["robot", "list", "--json"]);
    let robots = v["robots"].as_array().expect("robots");
    let lwr = robots.iter().find(|r| r["name"] == "kuka-lwr4").unwrap();
    assert_eq!(lwr["joints"], 7);
    assert!(lwr["coupling"].is_null());
    let hi: Vec<f64> = lwr["limits"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| numbers(l)[1].to_degrees())
        .collect();
    for (got, want) in hi
        .iter()
        .zip([170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 170.0])
    {
        assert!((got - want).abs() < 1e-9, "{hi:?}");
    }
    let finger = robots
        .iter()
        .find(|r| r["name"] == "dlr-hit-finger")
        .unwrap();
    assert_eq!(finger["joints"], 4);
    let span = numbers(&finger["coupling"]["span"]);
    assert_eq!(span[2], span[3], "the distal joint follows the PIP 1:1");
}

#[test]
fn lwr_fk_at_zero_is_the_stretched_arm() {
    let v = json(&[
        "robot",
        "fk",
        "--robot",
        "kuka-lwr4",
        "--joints",
        "0,0,0,0,0,0,0",
        "--json",
    ]);
    assert!(norm(&numbers(&v["position"]), &[0.0, 0.0, 1.1785]) < 1e-12);
    let v = json(&[
        "robot",
        "fk",
        "--robot",
        "dlr-hit-finger",
        "--joints",
        "1",
        "--coupled",
        "--json",
    ]);
    let q = numbers(&v["joints"]);
    assert_eq!(q[2], q[3]);
    assert!((q[1] - 90f64.to_radians()).abs() < 1e-12);
}

fn fk_pose(joints: &str) -> (Vec<f64>, Vec<f64>) {
    let v = json(&[
        "robot",
        "fk",
        "--robot",
        "kuka-lwr4",
        "--joints",
        joints,
        "--json",
    ]);
    let rotation: Vec<f64> = v["rotation"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(numbers)
        .collect();
    (numbers(&v["position"]), rotation)
}

#[test]
fn lwr_ik_with_a_rotation_is_the_geometric_solution_with_q3_zero() {
    let (p, r) = fk_pose("0.4,-0.6,0,1.1,0.3,-0.8,0.5");
    let v = json(&[
        "robot",
        "ik",
        "--robot",
        "kuka-lwr4",
        "--position",
        &csv(&p),
        "--rotation",
        &csv(&r),
        "--from",
        "0.4,-0.6,0,1.1,0.3,-0.8,0.5",
        "--json",
    ]);
    let q = numbers(&v["joints"]);
    assert_eq!(q[2], 0.0);
    assert_eq!(v["iterations"], 0);
    assert!(v["position_error_m"].as_f64().unwrap() < 1e-9, "{v}");
    assert!(v["rotation_error_rad"].as_f64().unwrap() < 1e-9, "{v}");
    assert!(
        norm(&q, &[0.4, -0.6, 0.0, 1.1, 0.3, -0.8, 0.5]) < 1e-9,
        "{q:?}"
    );
    // Position only: damped least squares from --from (q3 free).
    let v = json(&[
        "robot",
        "ik",
        "--robot",
        "kuka-lwr4",
        "--position",
        &csv(&p),
        "--from",
        "0.3,-0.5,0.1,1.0,0.2,-0.7,0.4",
        "--json",
    ]);
    assert!(v["iterations"].as_u64().unwrap() > 0);
    assert!(v["position_error_m"].as_f64().unwrap() < 1e-9, "{v}");
    // Out of reach with a rotation: refused, naming the shell.
    let err = fails(&[
        "robot",
        "ik",
        "--robot",
        "kuka-lwr4",
        "--position",
        "1.4,0,0.5",
        "--rotation",
        "1,0,0,0,-1,0,0,0,-1",
    ]);
    assert!(err.contains("reachable shell"), "{err}");
}

#[test]
fn lwr_ik_with_an_arm_angle_turns_the_elbow_and_keeps_the_pose() {
    let (p, r) = fk_pose("0.4,-0.6,0,1.1,0.3,-0.8,0.5");
    let v = json(&[
        "robot",
        "ik",
        "--robot",
        "kuka-lwr4",
        "--position",
        &csv(&p),
        "--rotation",
        &csv(&r),
        "--arm-angle",
        "0.4",
        "--json",
    ]);
    let q = numbers(&v["joints"]);
    assert!(q[2].abs() > 0.05, "q3 moved with the arm angle: {q:?}");
    assert!(v["position_error_m"].as_f64().unwrap() < 1e-9, "{v}");
    assert!(v["rotation_error_rad"].as_f64().unwrap() < 1e-9, "{v}");
    // Not an LWR-like arm, or no rotation: refused.
    let e = fails(&[
        "robot",
        "ik",
        "--robot",
        "kuka-lwr4",
        "--position",
        &csv(&p),
        "--arm-angle",
        "0.4",
    ]);
    assert!(e.contains("rotation"), "{e}");
}

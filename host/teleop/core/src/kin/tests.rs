use nalgebra::{Matrix3, Rotation3, Vector3};
use proptest::prelude::*;

use super::ik::{self, DlsConfig, Target};
use super::report::{IkRequest, fk_report, ik_report, robot_list};
use super::robots::{self, TABLE};
use super::workspace;
use super::*;

fn uhand() -> Robot {
    Robot::by_name("uhand-index").unwrap()
}

fn human() -> Robot {
    Robot::by_name("human-index").unwrap()
}

fn deg(v: f64) -> f64 {
    v.to_radians()
}

/// The spec's closed-form FK of the finger: p = (c1 rho, s1 rho, zeta).
fn finger_fk_closed(l: [f64; 3], q: &[f64]) -> Vector3<f64> {
    let (q1, q2, q3, q4) = (q[0], q[1], q[2], q[3]);
    let rho = l[0] * q2.cos() + l[1] * (q2 + q3).cos() + l[2] * (q2 + q3 + q4).cos();
    let zeta = l[0] * q2.sin() + l[1] * (q2 + q3).sin() + l[2] * (q2 + q3 + q4).sin();
    Vector3::new(q1.cos() * rho, q1.sin() * rho, zeta)
}

/// The spec's closed-form 3x4 linear Jacobian of the finger.
fn finger_jacobian_closed(l: [f64; 3], q: &[f64]) -> [[f64; 4]; 3] {
    let [l2, l3, l4] = l;
    let (s1, c1) = q[0].sin_cos();
    let (q2, q23, q234) = (q[1], q[1] + q[2], q[1] + q[2] + q[3]);
    let rho = l2 * q2.cos() + l3 * q23.cos() + l4 * q234.cos();
    let zeta = l2 * q2.sin() + l3 * q23.sin() + l4 * q234.sin();
    let rho3 = l3 * q23.cos() + l4 * q234.cos();
    let zeta3 = l3 * q23.sin() + l4 * q234.sin();
    [
        [-s1 * rho, -c1 * zeta, -c1 * zeta3, -c1 * l4 * q234.sin()],
        [c1 * rho, -s1 * zeta, -s1 * zeta3, -s1 * l4 * q234.sin()],
        [0.0, rho, rho3, l4 * q234.cos()],
    ]
}

/// Joint values inside the limits of `robot`, drawn from fractions in [0, 1].
fn inside(robot: &Robot, f: &[f64]) -> Vec<f64> {
    robot
        .limits()
        .iter()
        .zip(f)
        .map(|(&[lo, hi], t)| lo + (hi - lo) * t)
        .collect()
}

/// A random robot: 1-7 rows, either convention.
fn any_robot() -> impl Strategy<Value = Robot> {
    (
        prop::collection::vec(
            (-0.2f64..0.2, -3.2f64..3.2, -0.2f64..0.2, -3.2f64..3.2),
            1..8,
        ),
        any::<bool>(),
    )
        .prop_map(|(rows, modified)| {
            let n = rows.len();
            Robot::new(RobotSpec {
                name: "random".into(),
                convention: if modified {
                    Convention::Modified
                } else {
                    Convention::Standard
                },
                rows: rows
                    .into_iter()
                    .map(|(a, alpha, d, offset)| DhRow {
                        a,
                        alpha,
                        d,
                        offset,
                    })
                    .collect(),
                limits: vec![[-3.0, 3.0]; n],
                velocity_limits: vec![1.0; n],
                coupling: None,
            })
            .unwrap()
        })
}

#[test]
fn every_builtin_entry_validates() {
    for e in TABLE {
        Robot::new(e.spec()).unwrap();
    }
    let names: Vec<_> = robots::builtin()
        .iter()
        .map(|r| r.name().to_owned())
        .collect();
    assert_eq!(
        names,
        [
            "uhand-index",
            "human-index",
            "mycobot280",
            "kuka-lwr4",
            "dlr-hit-finger"
        ]
    );
}

#[test]
fn mycobot280_is_the_280_pi_modified_table_with_table_3_limits() {
    let r = Robot::by_name("mycobot280").unwrap();
    assert_eq!(r.convention(), Convention::Modified);
    assert_eq!(r.joints(), 6);
    let d: Vec<f64> = r.rows().iter().map(|row| row.d).collect();
    let a: Vec<f64> = r.rows().iter().map(|row| row.a).collect();
    for (got, want) in d.iter().zip([0.13122, 0.0, 0.0, 0.0634, 0.07505, 0.0456]) {
        assert!((got - want).abs() < 1e-15, "d {got} vs {want}");
    }
    for (got, want) in a.iter().zip([0.0, 0.0, -0.1104, -0.096, 0.0, 0.0]) {
        assert!((got - want).abs() < 1e-15, "a {got} vs {want}");
    }
    // Table 3 in radians, to the paper's three decimals (it prints 3.14, not pi).
    #[allow(clippy::approx_constant)]
    let table3 = [2.932, 2.356, 2.618, 2.531, 2.880, 3.14];
    for (j, (&[lo, hi], t)) in r.limits().iter().zip(table3).enumerate() {
        assert_eq!(lo, -hi, "joint {j}");
        assert!((hi - t).abs() < 2e-3, "joint {j}: {hi} vs {t}");
    }
    // At zero the arm stands up: the flange at the height d1 + |a2| + |a3| + d5 (the links
    // point up through the -90 deg offset of joint 2), d6 forward and d4 to the side.
    let p = r.fk(&[0.0; 6]).unwrap().position;
    let up = nalgebra::Vector3::new(0.0456, -0.0634, 0.13122 + 0.1104 + 0.096 + 0.07505);
    assert!((p - up).norm() < 1e-12, "{p:?}");
    // The modified table's FK equals the product of its rows done by hand.
    let q = [0.3, -0.4, 0.7, 0.2, -0.5, 1.1];
    let mut t = nalgebra::Matrix4::identity();
    for (row, qi) in r.rows().iter().zip(q) {
        let (sa, ca) = row.alpha.sin_cos();
        let (st, ct) = (qi + row.offset).sin_cos();
        let rx = nalgebra::Matrix4::new(
            1.0, 0.0, 0.0, row.a, 0.0, ca, -sa, 0.0, 0.0, sa, ca, 0.0, 0.0, 0.0, 0.0, 1.0,
        );
        let rz = nalgebra::Matrix4::new(
            ct, -st, 0.0, 0.0, st, ct, 0.0, 0.0, 0.0, 0.0, 1.0, row.d, 0.0, 0.0, 0.0, 1.0,
        );
        t *= rx * rz;
    }
    let fk = r.fk(&q).unwrap().position;
    assert!((fk - t.fixed_view::<3, 1>(0, 3)).norm() < 1e-12);
}

#[test]
fn kuka_lwr4_is_stretched_upright_at_zero_with_the_urdf_axes() {
    let r = Robot::by_name("kuka-lwr4").unwrap();
    assert_eq!(r.joints(), 7);
    let p = r.fk(&[0.0; 7]).unwrap();
    assert!((p.position - Vector3::new(0.0, 0.0, 1.1785)).norm() < 1e-12);
    assert!((p.rotation - Matrix3::identity()).amax() < 1e-12);
    // The joint axes at zero, in the base frame: z, -y, z, y, z, -y, z (the URDF's).
    let j = r.jacobian(&[0.0; 7]).unwrap();
    let axes = [
        [0.0, 0.0, 1.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    for (i, a) in axes.iter().enumerate() {
        let got = Vector3::new(j[(3, i)], j[(4, i)], j[(5, i)]);
        assert!(
            (got - Vector3::from(*a)).norm() < 1e-12,
            "joint {}: {got}",
            i + 1
        );
    }
    let lim: Vec<f64> = r.limits().iter().map(|l| l[1].to_degrees()).collect();
    for (got, want) in lim
        .iter()
        .zip([170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 170.0])
    {
        assert!((got - want).abs() < 1e-9, "{lim:?}");
    }
    assert!((r.velocity_limits()[4].to_degrees() - 204.0).abs() < 1e-9);
}

#[test]
fn dlr_hit_finger_couples_the_distal_joint_to_the_pip_one_to_one() {
    let r = Robot::by_name("dlr-hit-finger").unwrap();
    let p = r.fk(&[0.0; 4]).unwrap().position;
    assert!((p - Vector3::new(0.105, 0.0, 0.0)).norm() < 1e-12);
    for k in 0..=10 {
        let q = r.coupled_joints(f64::from(k) / 10.0).unwrap();
        assert_eq!(q[0], 0.0);
        assert_eq!(q[2], q[3]);
    }
    let q = r.coupled_joints(1.0).unwrap();
    assert!((q[1] - deg(90.0)).abs() < 1e-12 && (q[3] - deg(90.0)).abs() < 1e-12);
    assert_eq!(r.limits()[0], [deg(-15.0), deg(15.0)]);
}

#[test]
fn builtin_tables_are_the_papers() {
    let r = uhand();
    assert_eq!(r.convention(), Convention::Standard);
    let a: Vec<f64> = r.rows().iter().map(|row| row.a).collect();
    assert_eq!(a, [0.0, 0.030, 0.030, 0.020]);
    assert_eq!(r.rows()[0].alpha, deg(90.0));
    assert!(
        r.rows()[1..]
            .iter()
            .all(|row| row.alpha == 0.0 && row.d == 0.0)
    );
    assert_eq!(r.limits()[1], [0.0, deg(30.0)]);
    assert_eq!(r.limits()[2], [0.0, deg(90.0)]);
    assert_eq!(r.limits()[3], [0.0, deg(100.0)]);
    let c = r.coupling().unwrap();
    assert_eq!(c.span, [0.0, deg(30.0), deg(90.0), deg(100.0)]);
    assert_eq!(c.base, [0.0; 4]);

    let h = human();
    let a: Vec<f64> = h.rows().iter().map(|row| row.a).collect();
    assert_eq!(a, [0.0, 0.043, 0.026, 0.023]);
    assert_eq!(h.limits()[1][1], deg(78.0));
    assert_eq!(h.limits()[2][1], deg(105.0));
    assert_eq!(h.limits()[3][1], deg(98.0));
    assert!(h.coupling().is_none());
}

#[test]
fn unknown_robot_names_the_known_ones() {
    let err = Robot::by_name("lwr").unwrap_err().to_string();
    assert!(err.contains("\"lwr\""), "{err}");
    assert!(err.contains("uhand-index, human-index"), "{err}");
}

fn spec() -> RobotSpec {
    uhand().spec().clone()
}

#[test]
fn validation_refuses_bad_specs_naming_the_value() {
    let mut s = spec();
    s.name = " ".into();
    assert_eq!(Robot::new(s).unwrap_err(), KinError::EmptyName);

    let mut s = spec();
    s.rows.clear();
    assert!(matches!(Robot::new(s), Err(KinError::NoRows { .. })));

    let mut s = spec();
    s.rows[2].alpha = f64::NAN;
    let err = Robot::new(s).unwrap_err().to_string();
    assert!(err.contains("rows[2].alpha = NaN"), "{err}");

    let mut s = spec();
    s.limits.pop();
    let err = Robot::new(s).unwrap_err();
    assert_eq!(
        err,
        KinError::CountMismatch {
            robot: "uhand-index".into(),
            field: "limits",
            expected: 4,
            got: 3
        }
    );

    let mut s = spec();
    s.limits[1] = [0.5, 0.5];
    let err = Robot::new(s).unwrap_err().to_string();
    assert!(err.contains("joint 1 limits [0.5, 0.5]"), "{err}");

    let mut s = spec();
    s.limits[3][1] = f64::INFINITY;
    let err = Robot::new(s).unwrap_err().to_string();
    assert!(err.contains("limits[3][1] = inf"), "{err}");

    let mut s = spec();
    s.velocity_limits[0] = 0.0;
    assert!(matches!(
        Robot::new(s),
        Err(KinError::BadVelocity { joint: 0, .. })
    ));

    let mut s = spec();
    s.velocity_limits.push(1.0);
    assert!(matches!(
        Robot::new(s),
        Err(KinError::CountMismatch {
            field: "velocity_limits",
            got: 5,
            ..
        })
    ));

    let mut s = spec();
    s.coupling.as_mut().unwrap().span[3] = deg(120.0);
    let err = Robot::new(s).unwrap_err().to_string();
    assert!(err.contains("joint 3") && err.contains("u = 1"), "{err}");

    let mut s = spec();
    s.coupling.as_mut().unwrap().base.pop();
    assert!(matches!(
        Robot::new(s),
        Err(KinError::CountMismatch {
            field: "coupling.base",
            ..
        })
    ));
}

#[test]
fn fk_of_the_extended_finger_is_its_length_along_x() {
    let p = uhand().fk(&[0.0; 4]).unwrap();
    assert!((p.position - Vector3::new(0.080, 0.0, 0.0)).norm() < 1e-15);
    // Link 1's alpha = 90 deg: the finger plane is x-z, joint axes along -y.
    let expected = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0);
    assert!((p.rotation - expected).amax() < 1e-15);
    // q2 = 90 deg points the finger along +z.
    let p = uhand().fk(&[0.0, deg(90.0), 0.0, 0.0]).unwrap();
    assert!((p.position - Vector3::new(0.0, 0.0, 0.080)).norm() < 1e-15);
}

#[test]
fn fk_refuses_wrong_counts_and_non_finite_values_but_not_out_of_limit_ones() {
    let r = uhand();
    for n in [0, 3, 5] {
        let err = r.fk(&vec![0.0; n]).unwrap_err();
        assert_eq!(
            err,
            KinError::JointCount {
                robot: "uhand-index".into(),
                expected: 4,
                got: n
            }
        );
        assert!(err.to_string().contains(&format!(
            "expected 4 joint values (one per DH row), got {n}"
        )));
    }
    let err = r.fk(&[0.0, f64::NAN, 0.0, 0.0]).unwrap_err();
    assert!(matches!(err, KinError::JointNotFinite { joint: 1, .. }));
    // Far outside the limits: computed.
    let p = r.fk(&[3.0, -2.0, 7.0, -9.0]).unwrap();
    let closed = finger_fk_closed([0.03, 0.03, 0.02], &[3.0, -2.0, 7.0, -9.0]);
    assert!((p.position - closed).norm() < 1e-15);
}

#[test]
fn fk_report_json_has_the_contracts_keys() {
    let r = uhand();
    let rep = fk_report(&r, &[0.1, 0.2, 0.3, 0.4], false).unwrap();
    let v = serde_json::to_value(&rep).unwrap();
    let keys: Vec<&String> = v.as_object().unwrap().keys().collect();
    let mut keys: Vec<&str> = keys.iter().map(|k| k.as_str()).collect();
    keys.sort();
    assert_eq!(
        keys,
        [
            "convention",
            "dh",
            "joints",
            "position",
            "robot",
            "rotation"
        ]
    );
    assert_eq!(v["convention"], "standard");
    assert_eq!(v["dh"][1]["a"], 0.03);
    assert_eq!(v["dh"][0]["alpha"], std::f64::consts::FRAC_PI_2);
    assert_eq!(v["rotation"].as_array().unwrap().len(), 3);
    let p = r.fk(&[0.1, 0.2, 0.3, 0.4]).unwrap();
    // Row-major: rotation[0][1] is R(0, 1).
    assert_eq!(v["rotation"][0][1], p.rotation[(0, 1)]);
    assert_eq!(v["rotation"][1][0], p.rotation[(1, 0)]);
    assert_eq!(v["position"][2], p.position.z);

    let err = fk_report(&r, &[0.0; 3], false).unwrap_err();
    assert!(matches!(
        err,
        KinError::JointCount {
            expected: 4,
            got: 3,
            ..
        }
    ));
}

#[test]
fn fk_report_coupled_takes_one_u() {
    let r = uhand();
    let rep = fk_report(&r, &[0.5], true).unwrap();
    assert_eq!(rep.u, Some(0.5));
    assert_eq!(rep.joints, [0.0, deg(15.0), deg(45.0), deg(50.0)]);
    let direct = r.fk(&rep.joints).unwrap();
    assert_eq!(
        rep.position,
        [direct.position.x, direct.position.y, direct.position.z]
    );
    let v = serde_json::to_value(&rep).unwrap();
    assert_eq!(v["u"], 0.5);
    assert!(matches!(
        fk_report(&r, &[0.5, 0.5], true),
        Err(KinError::CoupledCount { got: 2, .. })
    ));
    assert!(matches!(
        fk_report(&r, &[1.5], true),
        Err(KinError::CouplingDomain { u: 1.5, .. })
    ));
    assert!(matches!(
        fk_report(&human(), &[0.5], true),
        Err(KinError::NoCoupling { .. })
    ));
}

#[test]
fn robot_list_json() {
    let v = serde_json::to_value(robot_list(&robots::builtin())).unwrap();
    let list = v["robots"].as_array().unwrap();
    assert_eq!(list.len(), 5);
    assert_eq!(list[0]["name"], "uhand-index");
    assert_eq!(list[2]["name"], "mycobot280");
    assert_eq!(list[2]["convention"], "modified");
    assert_eq!(list[2]["joints"], 6);
    assert_eq!(list[0]["joints"], 4);
    assert_eq!(list[0]["limits"][2][1], deg(90.0));
    assert_eq!(list[0]["convention"], "standard");
    assert_eq!(list[0]["velocity_limits"].as_array().unwrap().len(), 4);
    assert_eq!(list[0]["coupling"]["span"][3], deg(100.0));
    assert!(list[1]["coupling"].is_null());
}

#[test]
fn modified_equals_standard_with_shifted_rows_and_the_last_link_as_tool() {
    // Standard rows (a_i, alpha_i, d_i) = modified rows (a_{i-1}, alpha_{i-1}, d_i) followed
    // by Tx(a_n) Rx(alpha_n).
    let std_rows = [(0.01, 0.4, 0.02), (0.03, -1.1, 0.0), (0.02, 0.7, -0.01)];
    let std_robot = Robot::new(RobotSpec {
        name: "s".into(),
        convention: Convention::Standard,
        rows: std_rows
            .iter()
            .map(|&(a, alpha, d)| DhRow {
                a,
                alpha,
                d,
                offset: 0.1,
            })
            .collect(),
        limits: vec![[-1.0, 1.0]; 3],
        velocity_limits: vec![1.0; 3],
        coupling: None,
    })
    .unwrap();
    let mut mod_rows = Vec::new();
    let mut prev = (0.0, 0.0);
    for &(a, alpha, d) in &std_rows {
        mod_rows.push(DhRow {
            a: prev.0,
            alpha: prev.1,
            d,
            offset: 0.1,
        });
        prev = (a, alpha);
    }
    let mod_robot = Robot::new(RobotSpec {
        name: "m".into(),
        convention: Convention::Modified,
        rows: mod_rows,
        limits: vec![[-1.0, 1.0]; 3],
        velocity_limits: vec![1.0; 3],
        coupling: None,
    })
    .unwrap();
    let q = [0.3, -0.8, 1.9];
    let tool = tx(prev.0) * rx(prev.1);
    let s = std_robot.fk_matrix(&q);
    let m = mod_robot.fk_matrix(&q) * tool;
    assert!((s - m).amax() < 1e-15, "{s} {m}");
    // The Jacobians agree too: the tool adds no joint.
    let js = std_robot.jacobian(&q).unwrap();
    let jm_tool = {
        // The modified chain's Jacobian is about its own last origin; move it to the tool's.
        let jm = mod_robot.jacobian(&q).unwrap();
        let pm = pose_of(&mod_robot.fk_matrix(&q)).position;
        let pt = pose_of(&m).position;
        let mut out = jm.clone();
        for c in 0..3 {
            let w = Vector3::new(jm[(3, c)], jm[(4, c)], jm[(5, c)]);
            let v = Vector3::new(jm[(0, c)], jm[(1, c)], jm[(2, c)]) + w.cross(&(pt - pm));
            out.fixed_view_mut::<3, 1>(0, c).copy_from(&v);
        }
        out
    };
    assert!((js - jm_tool).amax() < 1e-14);
}

#[test]
fn workspace_reach_of_the_paper() {
    let w = workspace::grid(&uhand(), 7).unwrap();
    assert_eq!(w.points.len(), 7usize.pow(4));
    assert!((w.reach_m - 0.080).abs() < 1e-15, "{}", w.reach_m);
    let w = workspace::grid(&human(), 5).unwrap();
    assert!((w.reach_m - 0.092).abs() < 1e-15, "{}", w.reach_m);
    let c = workspace::coupled(&uhand(), 11).unwrap();
    assert_eq!(c.points.len(), 11);
    assert!((c.points[0] - Vector3::new(0.08, 0.0, 0.0)).norm() < 1e-15);
    // The coupled curve stays in the finger's plane (q1 = 0).
    assert!(c.points.iter().all(|p| p.y.abs() < 1e-15));
    assert!(matches!(
        workspace::grid(&uhand(), 1),
        Err(KinError::TooFewSteps { steps: 1 })
    ));
    assert!(matches!(
        workspace::grid(&uhand(), 100),
        Err(KinError::TooManyPoints { .. })
    ));
}

#[test]
fn finger_ik_unreachable_is_projected_and_flagged() {
    let r = uhand();
    // 0.2 m away: beyond the 80 mm reach. Stretched towards it.
    let s = ik::finger(&r, Vector3::new(0.2, 0.0, 0.0), 0.0).unwrap();
    assert!(!s.reachable);
    assert!(s.joints.iter().all(|q| q.abs() < 1e-12), "{:?}", s.joints);
    assert!((s.position_error_m - 0.12).abs() < 1e-12);
    // Reachable, but beyond the joint limits: clamped and flagged.
    let s = ik::finger(&r, Vector3::new(-0.01, 0.0, 0.03), deg(250.0)).unwrap();
    assert!(s.clamped);
    for (q, [lo, hi]) in s.joints.iter().zip(r.limits()) {
        assert!((*lo..=*hi).contains(q));
    }
    let err = ik::finger(&r, Vector3::new(f64::NAN, 0.0, 0.0), 0.0).unwrap_err();
    assert!(err.to_string().contains("position[0] = NaN"), "{err}");
    let modified = Robot::new(RobotSpec {
        convention: Convention::Modified,
        ..spec()
    })
    .unwrap();
    assert!(matches!(
        ik::finger(&modified, Vector3::zeros(), 0.0),
        Err(KinError::NotAFinger { .. })
    ));
}

#[test]
fn dls_reaches_a_reachable_target_inside_the_limits() {
    let r = uhand();
    let q = [deg(5.0), deg(20.0), deg(40.0), deg(60.0)];
    let p = r.fk(&q).unwrap();
    let dls = DlsConfig::default().validate().unwrap();
    let t = Target {
        position: p.position,
        rotation: None,
    };
    let s = ik::dls(&r, &t, None, &dls).unwrap();
    assert!(s.converged, "{s:?}");
    assert!(s.position_error_m <= 1e-9);
    assert!(s.iterations > 0 && s.iterations < 200);
    // Full pose: the pose of q is reachable.
    let t = Target {
        position: p.position,
        rotation: Some(p.rotation),
    };
    let s = ik::dls(&r, &t, None, &dls).unwrap();
    assert!(s.converged, "{s:?}");
    assert!(s.rotation_error_rad.unwrap() <= 1e-9);
}

#[test]
fn dls_clamps_an_unreachable_target_inside_the_limits() {
    let r = uhand();
    let dls = DlsConfig::default().validate().unwrap();
    // Behind the finger: out of reach within the limits.
    let t = Target {
        position: Vector3::new(-0.05, 0.02, -0.03),
        rotation: None,
    };
    let s = ik::dls(&r, &t, Some(&[0.0; 4]), &dls).unwrap();
    assert!(!s.converged);
    assert_eq!(s.iterations, 200);
    for (q, [lo, hi]) in s.joints.iter().zip(r.limits()) {
        assert!((*lo..=*hi).contains(q), "{q} outside [{lo}, {hi}]");
    }
    assert!(s.position_error_m > 0.01);
}

#[test]
fn ik_report_json_and_refusals() {
    let r = uhand();
    let p = r.fk(&[0.1, 0.3, 0.5, 0.7]).unwrap().position;
    let rep = ik_report(
        &r,
        &IkRequest {
            position: [p.x, p.y, p.z],
            rotation: None,
            from: None,
            coupled: false,
        },
    )
    .unwrap();
    let v = serde_json::to_value(&rep).unwrap();
    let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    keys.sort();
    assert_eq!(
        keys,
        ["converged", "iterations", "joints", "position_error_m"]
    );
    assert_eq!(v["converged"], true);

    let not_rotation = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.0];
    let err = ik_report(
        &r,
        &IkRequest {
            position: [0.05, 0.0, 0.0],
            rotation: Some(not_rotation),
            from: None,
            coupled: false,
        },
    )
    .unwrap_err();
    assert!(matches!(err, KinError::BadRotation { .. }), "{err}");
    let mirror = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0];
    let err = Target::new([0.0; 3], Some(mirror)).unwrap_err().to_string();
    assert!(err.contains("det R = -1"), "{err}");

    let err = ik_report(
        &r,
        &IkRequest {
            position: [0.05, 0.0, 0.0],
            rotation: None,
            from: Some(&[0.0; 3]),
            coupled: false,
        },
    )
    .unwrap_err();
    assert!(matches!(err, KinError::JointCount { got: 3, .. }));

    let err = ik_report(
        &r,
        &IkRequest {
            position: [0.05, 0.0, 0.0],
            rotation: Some([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
            from: None,
            coupled: true,
        },
    )
    .unwrap_err();
    assert!(matches!(err, KinError::CoupledRotation { .. }));

    let err = ik_report(
        &r,
        &IkRequest {
            position: [0.05, 0.0, 0.0],
            rotation: None,
            from: Some(&[0.0; 4]),
            coupled: true,
        },
    )
    .unwrap_err();
    assert!(matches!(err, KinError::CoupledStart { .. }));
}

#[test]
fn coupled_ik_finds_the_u_of_a_point_on_the_curve() {
    let r = uhand();
    let p = r.fk_coupled(0.37).unwrap().position;
    let rep = ik_report(
        &r,
        &IkRequest {
            position: [p.x, p.y, p.z],
            rotation: None,
            from: None,
            coupled: true,
        },
    )
    .unwrap();
    assert!((rep.u.unwrap() - 0.37).abs() < 1e-9, "{rep:?}");
    assert!(rep.converged);
    // Off the curve: the nearest point, not converged.
    let off = p + Vector3::new(0.0, 0.01, 0.0);
    let (u, s) = ik::coupled(&r, off, 1e-9).unwrap();
    assert!((u - 0.37).abs() < 1e-6, "{u}");
    assert!(!s.converged);
    assert!((s.position_error_m - 0.01).abs() < 1e-9);
}

#[test]
fn dls_config_is_checked() {
    let bad = DlsConfig {
        damping: -1.0,
        ..DlsConfig::default()
    };
    let err = bad.validate().unwrap_err().to_string();
    assert!(err.contains("damping = -1"), "{err}");
    let bad = DlsConfig {
        max_iterations: 0,
        ..DlsConfig::default()
    };
    assert!(bad.validate().is_err());
}

fn fractions(n: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(0.0f64..=1.0, n)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, rng_seed: proptest::test_runner::RngSeed::Fixed(11), ..ProptestConfig::default() })]

    /// The generic DH product against the paper's closed form, over and beyond the limits.
    #[test]
    fn fk_matches_the_closed_form(q in prop::collection::vec(-4.0f64..4.0, 4)) {
        for (robot, l) in [(uhand(), [0.03, 0.03, 0.02]), (human(), [0.043, 0.026, 0.023])] {
            let p = robot.fk(&q).unwrap().position;
            prop_assert!((p - finger_fk_closed(l, &q)).norm() < 1e-15);
            let j = robot.jacobian(&q).unwrap();
            let jc = finger_jacobian_closed(l, &q);
            for (r, row) in jc.iter().enumerate() {
                for (c, v) in row.iter().enumerate() {
                    prop_assert!((j[(r, c)] - v).abs() < 1e-15, "J[{r}][{c}] {} vs {v}", j[(r, c)]);
                }
            }
        }
    }

    /// The geometric Jacobian against central finite differences of FK (position) and of the
    /// rotation (angular velocity), for random chains of both conventions.
    #[test]
    fn jacobian_matches_finite_differences(robot in any_robot(), f in fractions(7)) {
        let q: Vec<f64> = f[..robot.joints()].iter().map(|t| -3.0 + 6.0 * t).collect();
        let j = robot.jacobian(&q).unwrap();
        let h = 1e-6;
        for c in 0..robot.joints() {
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[c] += h;
            qm[c] -= h;
            let tp = robot.fk(&qp).unwrap();
            let tm = robot.fk(&qm).unwrap();
            let v = (tp.position - tm.position) / (2.0 * h);
            let r0 = robot.fk(&q).unwrap().rotation;
            let skew = (tp.rotation - tm.rotation) / (2.0 * h) * r0.transpose();
            let w = Vector3::new(skew[(2, 1)], skew[(0, 2)], skew[(1, 0)]);
            for r in 0..3 {
                prop_assert!((j[(r, c)] - v[r]).abs() < 1e-6, "v[{r}] col {c}: {} vs {}", j[(r, c)], v[r]);
                prop_assert!((j[(r + 3, c)] - w[r]).abs() < 1e-6, "w[{r}] col {c}: {} vs {}", j[(r + 3, c)], w[r]);
            }
        }
    }

    /// FK then closed-form IK gives the joints back (1e-9 rad) inside the limits, away from
    /// the two places where joints are not determined by the pose: theta3 = 0 (the two first
    /// links aligned, cos theta3 = 1 has a double root) and zero reach in the finger plane
    /// (q1 undefined).
    #[test]
    fn finger_ik_round_trip(f in fractions(4)) {
        for robot in [uhand(), human()] {
            let mut q = inside(&robot, &f);
            let [lo3, hi3] = robot.limits()[2];
            q[2] = q[2].max(lo3 + 1e-3 * (hi3 - lo3));
            let p = robot.fk(&q).unwrap().position;
            prop_assume!(p.x.hypot(p.y) > 1e-3);
            let phi = q[1] + q[2] + q[3];
            let s = ik::finger(&robot, p, phi).unwrap();
            prop_assert!(s.reachable && !s.clamped, "{s:?}");
            for (a, b) in s.joints.iter().zip(&q) {
                prop_assert!((a - b).abs() < 1e-9, "{:?} vs {q:?}", s.joints);
            }
            prop_assert!(s.position_error_m < 1e-12);
        }
    }

    /// Any target: the answer is inside the limits, and a reachable unclamped one hits it.
    #[test]
    fn finger_ik_stays_in_limits(x in -0.1f64..0.1, y in -0.1f64..0.1, z in -0.1f64..0.1, phi in -4.0f64..4.0) {
        let robot = uhand();
        let s = ik::finger(&robot, Vector3::new(x, y, z), phi).unwrap();
        for (q, [lo, hi]) in s.joints.iter().zip(robot.limits()) {
            prop_assert!((*lo..=*hi).contains(q));
        }
        if s.reachable && !s.clamped {
            prop_assert!(s.position_error_m < 1e-12, "{s:?}");
        }
    }

    /// The small-angle-safe rotation log against nalgebra's axis-angle (the plain reference)
    /// and against exp: `Rotation3::new(log(R)) = R`, angles up to pi.
    #[test]
    fn rotation_log_matches_nalgebra(ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0, angle in 0.0f64..std::f64::consts::PI) {
        let axis = Vector3::new(ax, ay, az);
        prop_assume!(axis.norm() > 1e-3);
        let v = axis.normalize() * angle;
        let r = Rotation3::new(v);
        let log = ik::rotation_log(r.matrix());
        prop_assert!((Rotation3::new(log).matrix() - r.matrix()).amax() < 1e-12);
        if angle > 1e-3 && angle < 3.0 {
            prop_assert!((log - r.scaled_axis()).amax() < 1e-9);
        }
        let tiny = Rotation3::new(axis.normalize() * 1e-10);
        prop_assert!((ik::rotation_log(tiny.matrix()) - axis.normalize() * 1e-10).amax() < 1e-20);
    }

    /// DLS from the middle of the ranges reaches targets made by FK inside the limits.
    #[test]
    fn dls_converges_on_reachable_targets(f in fractions(4)) {
        let dls = DlsConfig::default().validate().unwrap();
        for robot in [uhand(), human()] {
            let q = inside(&robot, &f);
            let p = robot.fk(&q).unwrap().position;
            let t = Target { position: p, rotation: None };
            let s = ik::dls(&robot, &t, None, &dls).unwrap();
            prop_assert!(s.converged, "{} {q:?}: {s:?}", robot.name());
            for (v, [lo, hi]) in s.joints.iter().zip(robot.limits()) {
                prop_assert!((*lo..=*hi).contains(v));
            }
        }
    }

    /// Full-pose DLS from the middle of the ranges reaches poses made by FK inside the limits.
    #[test]
    fn dls_converges_on_reachable_poses(f in fractions(4)) {
        let dls = DlsConfig::default().validate().unwrap();
        for robot in [uhand(), human()] {
            let q = inside(&robot, &f);
            let pose = robot.fk(&q).unwrap();
            let t = Target { position: pose.position, rotation: Some(pose.rotation) };
            let s = ik::dls(&robot, &t, None, &dls).unwrap();
            prop_assert!(s.converged, "{} {q:?}: {s:?}", robot.name());
        }
    }

    /// Any target, any start (even outside the limits): every answer is inside the limits.
    #[test]
    fn dls_stays_in_limits(
        p in prop::collection::vec(-0.12f64..0.12, 3),
        start in prop::collection::vec(-4.0f64..4.0, 4),
    ) {
        let dls = DlsConfig { max_iterations: 40, ..DlsConfig::default() }.validate().unwrap();
        for robot in [uhand(), human()] {
            let t = Target { position: Vector3::new(p[0], p[1], p[2]), rotation: None };
            let s = ik::dls(&robot, &t, Some(&start), &dls).unwrap();
            for (v, [lo, hi]) in s.joints.iter().zip(robot.limits()) {
                prop_assert!((*lo..=*hi).contains(v), "{v} outside [{lo}, {hi}]");
            }
            let fk = robot.fk(&s.joints).unwrap().position;
            prop_assert!(((fk - t.position).norm() - s.position_error_m).abs() < 1e-15);
        }
    }

    /// The coupled IK against a dense scan of u (the plain reference).
    #[test]
    fn coupled_ik_matches_a_dense_scan(x in -0.02f64..0.09, z in -0.02f64..0.09) {
        let robot = uhand();
        let target = Vector3::new(x, 0.0, z);
        let (_, s) = ik::coupled(&robot, target, 1e-9).unwrap();
        let scan = (0..=20_000)
            .map(|k| (robot.fk_coupled(k as f64 / 20_000.0).unwrap().position - target).norm())
            .fold(f64::INFINITY, f64::min);
        prop_assert!(s.position_error_m <= scan + 1e-12, "{} vs {scan}", s.position_error_m);
        prop_assert!(s.position_error_m >= scan - 1e-5);
    }
}

use proptest::prelude::*;
use smartcore::linalg::basic::matrix::DenseMatrix;
use smartcore::tree::decision_tree_classifier::{
    DecisionTreeClassifier, DecisionTreeClassifierParameters, SplitCriterion,
};

use super::dataset::{self, PAPER_COUNTS};
use super::*;

fn label(n: u8) -> GraspLabel {
    GraspLabel::from_number(n % 3).unwrap()
}

/// Random small sets with few distinct values (many ties).
fn small_set() -> impl Strategy<Value = TrainingSet> {
    prop::collection::vec((prop::array::uniform10(0u8..6), 0u8..3), 2..40).prop_map(|rows| {
        let x = rows
            .iter()
            .map(|(r, _)| r.map(|v| f32::from(v) * 0.5 - 1.0))
            .collect();
        let y = rows.iter().map(|(_, l)| label(*l)).collect();
        TrainingSet::new(x, y).unwrap()
    })
}

proptest! {
    #[test]
    fn sweep_split_equals_the_brute_force_reference(data in small_set()) {
        let idx: Vec<usize> = (0..data.len()).collect();
        let fast = best_split(data.features(), data.labels(), &idx);
        let slow = best_split_reference(data.features(), data.labels(), &idx);
        match (fast, slow) {
            (None, None) => {}
            (Some(a), Some(b)) => {
                prop_assert_eq!((a.0, a.1), (b.0, b.1));
                prop_assert!((a.2 - b.2).abs() < 1e-12);
            }
            other => prop_assert!(false, "{:?}", other),
        }
    }

    #[test]
    fn flat_predict_equals_the_recursive_reference(
        data in small_set(), depth in 1u8..6, probe in prop::array::uniform10(-2.0f32..2.0),
    ) {
        let tree = Cart::fit(&data, depth).unwrap();
        prop_assert_eq!(tree.predict(&probe), tree.predict_reference(&probe));
        for x in data.features() {
            prop_assert_eq!(tree.predict(x), tree.predict_reference(x));
        }
        prop_assert!(tree.depth() <= depth);
        let back = Cart::from_json(&tree.to_json()).unwrap();
        prop_assert_eq!(back, tree);
    }
}

#[test]
fn paper_sized_set_meets_the_paper_curve() {
    let data = dataset::paper_set().unwrap();
    assert_eq!(data.class_counts(), PAPER_COUNTS);
    let curve = depth_curve(&data).unwrap();
    let at = |d: u8| curve[usize::from(d - 1)].loo_accuracy;
    // A stump has two leaves: at most the two largest classes, (63 + 52) / 164.
    assert!(at(1) <= 115.0 / 164.0, "{curve:?}");
    assert!((0.85..=1.0).contains(&at(3)), "{curve:?}");
    assert_eq!(choose_depth(&curve, DEPTH_TOLERANCE), Some(3), "{curve:?}");
    // Plateau after depth 3 (the paper's "sufficient").
    for d in 4..=10 {
        assert!((at(d) - at(3)).abs() <= 0.05, "{curve:?}");
    }
}

#[test]
fn a_stump_cannot_beat_the_two_largest_classes() {
    // Perfectly separable classes on one feature: a stump still misses one whole class.
    let mut x = Vec::new();
    let mut y = Vec::new();
    for (i, n) in PAPER_COUNTS.iter().enumerate() {
        for k in 0..*n {
            let mut f = [0.0f32; 10];
            f[0] = i as f32 * 10.0 + k as f32 * 0.01;
            x.push(f);
            y.push(GraspLabel::ALL[i]);
        }
    }
    let data = TrainingSet::new(x, y).unwrap();
    let one = loo_accuracy(&data, 1).unwrap();
    assert!((one - 115.0 / 164.0).abs() < 1e-12, "{one}");
    assert_eq!(loo_accuracy(&data, 2).unwrap(), 1.0);
}

/// smartcore's tree grows a level per `max_depth` step counting the root as level 1: its
/// `max_depth = d + 1` is our depth d.
fn smartcore_fit(data: &TrainingSet, depth: u8) -> Vec<u32> {
    let rows: Vec<Vec<f64>> = data
        .features()
        .iter()
        .map(|r| r.iter().map(|v| f64::from(*v)).collect())
        .collect();
    let x = DenseMatrix::from_2d_vec(&rows).unwrap();
    let y: Vec<u32> = data
        .labels()
        .iter()
        .map(|l| u32::from(l.number()))
        .collect();
    let params = DecisionTreeClassifierParameters {
        criterion: SplitCriterion::Gini,
        max_depth: Some(u16::from(depth) + 1),
        min_samples_leaf: 1,
        min_samples_split: 2,
        seed: Some(0),
    };
    let tree = DecisionTreeClassifier::fit(&x, &y, params).unwrap();
    tree.predict(&x).unwrap()
}

#[test]
fn fit_agrees_with_smartcore_on_the_paper_set() {
    let data = dataset::paper_set().unwrap();
    for depth in DEPTHS {
        let ours = Cart::fit(&data, depth).unwrap();
        let theirs = smartcore_fit(&data, depth);
        let ours: Vec<u32> = data
            .features()
            .iter()
            .map(|x| u32::from(ours.predict(x).number()))
            .collect();
        assert_eq!(ours, theirs, "depth {depth}");
    }
}

#[test]
fn shipped_tree_is_the_fit_of_the_shipped_seed() {
    let text = include_str!("../../../../../weights/highspeed_tree.json");
    let shipped = Cart::from_json(text).unwrap();
    let data = dataset::paper_set().unwrap();
    let curve = depth_curve(&data).unwrap();
    let depth = choose_depth(&curve, DEPTH_TOLERANCE).unwrap();
    assert_eq!(shipped, Cart::fit(&data, depth).unwrap());
    assert_eq!(
        include_str!("../../../../../weights/highspeed_tree.dot"),
        shipped.to_dot()
    );
}

#[test]
fn bad_training_sets_and_tree_files_are_named_errors() {
    let mut row = [0.0f32; 10];
    assert!(matches!(
        TrainingSet::new(vec![row], vec![]),
        Err(TreeError::Length {
            features: 1,
            labels: 0
        })
    ));
    assert!(matches!(
        TrainingSet::new(vec![], vec![]),
        Err(TreeError::Empty)
    ));
    row[7] = f32::NAN;
    assert!(matches!(
        TrainingSet::new(vec![row], vec![GraspLabel::Power]),
        Err(TreeError::NotFinite {
            sample: 0,
            feature: 7,
            name: "theta_ring",
            ..
        })
    ));
    let data = dataset::paper_set().unwrap();
    assert!(matches!(
        Cart::fit(&data, 0),
        Err(TreeError::Depth { depth: 0 })
    ));
    let good = Cart::fit(&data, 3).unwrap().to_json();
    let cases = [
        good.replace("inhand-highspeed-tree", "other"),
        good.replacen("\"left\": 1", "\"left\": 0", 1),
        good.replacen("\"feature\": ", "\"feature\": 1", 1),
        good.replace("r_index", "r_x"),
        "{".to_string(),
    ];
    for bad in cases {
        assert!(Cart::from_json(&bad).is_err(), "{bad}");
    }
}

#[test]
fn csv_has_a_header_ten_features_and_the_label_last() {
    let data = dataset::generate([2, 3, 4], 5).unwrap();
    let csv = data.to_csv();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "r_index,r_middle,r_ring,r_pinky,r_thumb,theta_index,theta_middle,theta_ring,theta_pinky,theta_thumb,label"
    );
    for (line, (x, y)) in lines.zip(data.features().iter().zip(data.labels())) {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), 11);
        for (c, v) in cells.iter().zip(x) {
            assert_eq!(c.parse::<f32>().unwrap(), *v);
        }
        assert_eq!(cells[10].parse::<u8>().unwrap(), y.number());
    }
    assert_eq!(data.class_counts(), [2, 3, 4]);
    assert_eq!(dataset::generate([2, 3, 4], 5).unwrap(), data);
}

//! The paper's published numbers that our results are set beside (nothing here feeds the
//! strategy, the perception or the synthetic world).

/// One cell group of the paper's Table 2: MAE of a model set on a 3D-printed test object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Table2Row {
    /// Our name of the test object (family-size in mm).
    pub object: &'static str,
    /// Model set, "M1", "M2" or "M3".
    pub model_set: &'static str,
    /// MAE X, mm (None where the shape has no X).
    pub x_mm: Option<f64>,
    /// MAE Y, mm.
    pub y_mm: Option<f64>,
    /// MAE yaw, degrees.
    pub yaw_deg: Option<f64>,
}

const fn row(
    object: &'static str,
    model_set: &'static str,
    x_mm: Option<f64>,
    y_mm: Option<f64>,
    yaw_deg: Option<f64>,
) -> Table2Row {
    Table2Row {
        object,
        model_set,
        x_mm,
        y_mm,
        yaw_deg,
    }
}

/// Table 2 of the paper (real TacTip palm, 750 contacts per test object). For the curved
/// edges the paper gives one row for M1 and M2 together; it is listed under both.
pub const TABLE2: &[Table2Row] = &[
    row("hemisphere-45", "M1", Some(0.64), Some(0.6), None),
    row("hemisphere-45", "M2", Some(0.52), Some(0.25), None),
    row("hemisphere-45", "M3", Some(0.51), Some(0.23), None),
    row("hemisphere-55", "M1", Some(0.8), Some(0.98), None),
    row("hemisphere-55", "M2", Some(0.56), Some(0.9), None),
    row("hemisphere-55", "M3", Some(0.54), Some(0.88), None),
    row("lateral-cylinder-35", "M1", None, Some(0.87), Some(9.84)),
    row("lateral-cylinder-35", "M2", None, Some(0.80), Some(11.9)),
    row("lateral-cylinder-35", "M3", None, Some(0.23), Some(1.66)),
    row("lateral-cylinder-45", "M1", None, Some(0.73), Some(9.10)),
    row("lateral-cylinder-45", "M2", None, Some(0.97), Some(14.4)),
    row("lateral-cylinder-45", "M3", None, Some(0.29), Some(1.45)),
    row("ellipsoid-70", "M1", Some(1.00), Some(0.62), Some(7.36)),
    row("ellipsoid-70", "M2", Some(1.79), Some(0.98), Some(14.6)),
    row("ellipsoid-70", "M3", Some(0.64), Some(0.26), Some(1.73)),
    row("ellipsoid-90", "M1", Some(1.52), Some(0.97), Some(15.2)),
    row("ellipsoid-90", "M2", Some(0.92), Some(1.89), Some(37.9)),
    row("ellipsoid-90", "M3", Some(0.82), Some(0.27), Some(2.35)),
    row("curved-edge-60", "M1", Some(0.5), None, Some(14.0)),
    row("curved-edge-60", "M2", Some(0.5), None, Some(14.0)),
    row("curved-edge-60", "M3", Some(0.46), None, Some(1.68)),
    row("curved-edge-80", "M1", Some(0.32), None, Some(16.6)),
    row("curved-edge-80", "M2", Some(0.32), None, Some(16.6)),
    row("curved-edge-80", "M3", Some(0.29), None, Some(1.59)),
];

/// The paper's Table 2 row for `object` and `model_set` ("M1"…), if it has one.
pub fn table2(object: &str, model_set: &str) -> Option<&'static Table2Row> {
    TABLE2
        .iter()
        .find(|r| r.object == object && r.model_set == model_set)
}

/// Grasp success of the ablation's groups on the real robot (paper Fig. 13), %.
pub const GRASP_SUCCESS_PCT: [(&str, f64); 4] = [
    ("random", 45.0),
    ("contact", 59.0),
    ("adjust", 90.0),
    ("full", 97.0),
];

/// Placement success (of the grasps that held) on the real robot (paper Fig. 14), %.
pub const PLACEMENT_PCT: [(&str, f64); 2] = [("random", 11.0), ("full", 86.0)];

#[cfg(test)]
mod tests {
    #[test]
    fn every_test_object_has_a_row_per_model_set() {
        use tacpalm_sim::objects::{ObjectSet, Split};
        for object in ObjectSet::paper().split(Split::Test) {
            for set in ["M1", "M2", "M3"] {
                let name = object.name();
                assert!(super::table2(&name, set).is_some(), "{name} {set}");
            }
        }
    }
}

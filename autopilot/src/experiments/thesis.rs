//! The thesis's own figures, for comparison beside ours.

use tether_plant::Dof;

use crate::controller::ControllerKind;

/// One Table 6.3 cell: settling time (s) and overshoot (%), `None` where the thesis prints "--".
pub type ThesisEntry = (f64, Option<f64>);

/// Thesis Table 6.3: (DoF, linear PID, model-based PID).
pub const THESIS_TABLE_6_3: [(Dof, ThesisEntry, ThesisEntry); 6] = [
    (Dof::Surge, (36.0, Some(28.69)), (21.0, Some(5.49))),
    (Dof::Sway, (41.0, Some(30.68)), (22.0, Some(5.33))),
    (Dof::Heave, (49.0, None), (23.0, Some(6.68))),
    (Dof::Roll, (52.0, None), (5.2, Some(1.32))),
    (Dof::Pitch, (52.0, None), (5.2, Some(1.32))),
    (Dof::Yaw, (16.0, Some(6.6)), (5.2, Some(2.51))),
];

/// Table 6.3 entry of a controller and DoF (None for controllers the thesis did not run).
pub fn thesis_entry(kind: ControllerKind, dof: Dof) -> Option<ThesisEntry> {
    let row = &THESIS_TABLE_6_3[dof.index()];
    match kind {
        ControllerKind::Linear => Some(row.1),
        ControllerKind::ModelBased => Some(row.2),
        ControllerKind::SlidingMode | ControllerKind::ModelBasedDob => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_6_3_rows_are_in_dof_order() {
        for d in Dof::ALL {
            assert_eq!(THESIS_TABLE_6_3[d.index()].0, d);
        }
        assert_eq!(
            thesis_entry(ControllerKind::ModelBased, Dof::Yaw),
            Some((5.2, Some(2.51)))
        );
        assert_eq!(
            thesis_entry(ControllerKind::Linear, Dof::Heave),
            Some((49.0, None))
        );
        assert_eq!(thesis_entry(ControllerKind::SlidingMode, Dof::Surge), None);
    }
}

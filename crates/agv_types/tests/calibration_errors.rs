//! Rejection of malformed characterisation tables, with the place named.

use agv_types::calibration::{
    CalibrationError, CalibrationProblem, SonarCharacterisation, TableFile,
};

const MEAN: &str = "\
true_distance_cm/incidence_deg,0,10,20
20,24.0,24.2,24.9
30,34.6,34.7,35.8
40,44.8,45.1,-
";
const STD: &str = "\
true_distance_cm/incidence_deg,0,10,20
20,0.023,0.035,0.07
30,0.05,0.06,0.07
40,0.06,0.061,-
";

fn load(mean: &str, std: &str) -> Result<SonarCharacterisation, CalibrationError> {
    SonarCharacterisation::from_csv_str(mean, std, "test-set")
}

fn err(mean: &str, std: &str) -> CalibrationError {
    load(mean, std).unwrap_err()
}

#[test]
fn small_table_loads() {
    let t = load(MEAN, STD).unwrap();
    assert_eq!(t.distances_m().len(), 3);
    assert_eq!(t.set_name(), "test-set");
    // Blank lines, CRLF and spaces are tolerated.
    let loose = MEAN.replace('\n', "\r\n\r\n").replace(",", " , ");
    assert_eq!(load(&loose, STD).unwrap(), t);
}

#[test]
fn ragged_row_names_line() {
    let e = err(&MEAN.replace("30,34.6,34.7,35.8", "30,34.6,34.7"), STD);
    assert_eq!(e.file, TableFile::Mean);
    assert_eq!(e.line, Some(3));
    assert_eq!(e.problem, CalibrationProblem::RaggedRow { expected: 4, found: 3 });
    let s = e.to_string();
    assert!(
        s.contains("test-set") && s.contains("mean_range_cm.csv") && s.contains("line 3"),
        "{s}"
    );
}

#[test]
fn nan_and_text_name_line_and_column() {
    let e = err(MEAN, &STD.replace("0.06,0.061", "0.06,NaN"));
    assert_eq!((e.file, e.line, e.column), (TableFile::Std, Some(4), Some(3)));
    assert!(matches!(e.problem, CalibrationProblem::NotFinite { .. }));
    assert!(e.to_string().contains("std_range_cm.csv, line 4, column 3"), "{e}");
    let e = err(&MEAN.replace("24.2", "24,2x"), STD);
    assert!(matches!(e.problem, CalibrationProblem::RaggedRow { .. }), "{e}");
    let e = err(&MEAN.replace("24.2", "2x4"), STD);
    assert_eq!((e.line, e.column), (Some(2), Some(3)));
    assert!(matches!(e.problem, CalibrationProblem::NotANumber { .. }));
    let e = err(&MEAN.replace("24.2", "inf"), STD);
    assert!(matches!(e.problem, CalibrationProblem::NotFinite { .. }));
    let e = err(MEAN, &STD.replace("0.035", "-0.035"));
    assert!(matches!(e.problem, CalibrationProblem::Negative { .. }));
}

#[test]
fn non_monotone_axes_are_rejected() {
    let swapped =
        MEAN.replace("30,34.6,34.7,35.8\n40,44.8,45.1,-", "40,44.8,45.1,-\n30,34.6,34.7,35.8");
    let e = err(&swapped, STD);
    assert_eq!((e.line, e.column), (Some(4), Some(1)));
    assert!(matches!(e.problem, CalibrationProblem::AxisNotIncreasing { axis: "distance", .. }));
    let e = err(&MEAN.replace(",0,10,20", ",0,20,10"), STD);
    assert_eq!((e.line, e.column), (Some(1), Some(4)));
    assert!(matches!(e.problem, CalibrationProblem::AxisNotIncreasing { axis: "angle", .. }));
    let e = err(&MEAN.replace(",0,10,20", ",0,10,10"), STD);
    assert!(matches!(e.problem, CalibrationProblem::AxisNotIncreasing { .. }));
}

#[test]
fn unit_mistakes_are_rejected() {
    // Means in metres in a cm table.
    let metres = MEAN.replace("24.0,24.2,24.9", "0.240,0.242,0.249");
    let e = err(&metres, STD);
    assert_eq!((e.line, e.column), (Some(2), Some(2)));
    assert!(matches!(e.problem, CalibrationProblem::MeanFarFromTrue { .. }), "{e}");
    assert!(e.to_string().contains("unit"), "{e}");
    // Means in mm.
    let mm = MEAN.replace("34.6", "346");
    assert!(matches!(err(&mm, STD).problem, CalibrationProblem::MeanFarFromTrue { .. }));
    // Distance axis in metres (with means to match) or mm.
    let all_m = "true_distance_cm/incidence_deg,0\n0.2,0.24\n0.3,0.346\n";
    let std_m = "true_distance_cm/incidence_deg,0\n0.2,0.0002\n0.3,0.0005\n";
    let e = err(all_m, std_m);
    assert!(matches!(e.problem, CalibrationProblem::DistanceUnit { .. }), "{e}");
    let all_mm = "true_distance_cm/incidence_deg,0\n200,240\n1000,1085\n";
    assert!(matches!(err(all_mm, std_m).problem, CalibrationProblem::DistanceUnit { .. }));
    // Angles in radians.
    let rad = MEAN.replace(",0,10,20", ",0,0.1745,0.349");
    let e = err(&rad, &STD.replace(",0,10,20", ",0,0.1745,0.349"));
    assert!(matches!(e.problem, CalibrationProblem::AnglesLookLikeRadians { .. }), "{e}");
    let e = err(&MEAN.replace(",20\n", ",95\n"), STD);
    assert!(matches!(e.problem, CalibrationProblem::AngleOutOfRange { .. }), "{e}");
    // σ in the wrong unit (a σ of 23 cm at 20 cm).
    let e = err(MEAN, &STD.replace("0.023", "23"));
    assert!(matches!(e.problem, CalibrationProblem::StdImplausible { .. }), "{e}");
    // A header that does not name cm/deg.
    let e =
        err(&MEAN.replace("true_distance_cm/incidence_deg", "true_distance_m/incidence_rad"), STD);
    assert_eq!((e.line, e.column), (Some(1), Some(1)));
    assert!(matches!(e.problem, CalibrationProblem::BadHeader { .. }));
}

#[test]
fn tables_must_agree() {
    let e = err(MEAN, &STD.replace(",0,10,20", ",0,10,25"));
    assert_eq!(e.problem, CalibrationProblem::AxisMismatch);
    let e = err(MEAN, &STD.replace("0.06,0.061,-", "0.06,0.061,0.07"));
    assert_eq!((e.file, e.line, e.column), (TableFile::Std, Some(4), Some(4)));
    assert_eq!(
        e.problem,
        CalibrationProblem::MissingMismatch { mean_present: false, std_present: true }
    );
}

#[test]
fn mean_not_increasing_in_distance_is_rejected() {
    // 30 cm at 10°: 24.1 < 24.2 at 20 cm (still within a factor two of 30).
    let e = err(&MEAN.replace("34.7", "24.1"), STD);
    assert_eq!((e.file, e.line, e.column), (TableFile::Mean, Some(3), Some(3)));
    assert_eq!(
        e.problem,
        CalibrationProblem::NotMonotoneInDistance {
            angle_deg: 10.0,
            lower_cm: 20.0,
            upper_cm: 30.0
        }
    );
    // Also between axis angles through a bridged gap: only the
    // interpolated rows at the axis angles can disagree.
    let gap = "true_distance_cm/incidence_deg,0,10,20\n20,24,-,30\n30,34,26,-\n";
    let gap_std = "true_distance_cm/incidence_deg,0,10,20\n20,0.1,-,0.1\n30,0.1,0.1,-\n";
    let e = err(gap, gap_std);
    assert!(matches!(e.problem, CalibrationProblem::NotMonotoneInDistance { .. }), "{e}");
}

#[test]
fn empty_tables_are_rejected() {
    assert_eq!(err("", STD).problem, CalibrationProblem::Empty);
    assert_eq!(err("true_distance_cm/incidence_deg,0\n", STD).problem, CalibrationProblem::Empty);
    assert_eq!(err("true_distance_cm/incidence_deg\n20\n", STD).problem, CalibrationProblem::Empty);
}

//! The Vortex metric list: internal key (the long layout's `Metric Name`)
//! and the human-readable name (the wide layout's column header), as
//! Vortex exports them with its sessions.

/// `(internal key, human-readable name)` of every Vortex metric.
pub const VORTEX_METRICS: &[(&str, &str)] = &[
    (
        "Application Extension Handler.Score.Inputs.Current Score",
        "Current trainee score at that time",
    ),
    (
        "ContentExtensionScene.CONS_ENV_MET_CAT.Inputs.CONS_ENV_MET_BALL_FALL",
        "Number of tennis balls knocked over by operator",
    ),
    (
        "ContentExtensionScene.CONS_ENV_MET_CAT.Inputs.CONS_ENV_MET_BARR_KNOCK",
        "Number of barrels knocked over",
    ),
    (
        "ContentExtensionScene.CONS_ENV_MET_CAT.Inputs.CONS_ENV_MET_BARR_TOUCH",
        "Number of barrels touches",
    ),
    (
        "ContentExtensionScene.CONS_ENV_MET_CAT.Inputs.CONS_ENV_MET_COLLISIONS",
        "Number of equipment collisions",
    ),
    (
        "ContentExtensionScene.CONS_ENV_MET_CAT.Inputs.CONS_ENV_MET_POLE_FALL",
        "Number of poles that fell over",
    ),
    (
        "ContentExtensionScene.CONS_ENV_MET_CAT.Inputs.CONS_ENV_MET_POLE_TOUCH",
        "Number of poles touched",
    ),
    (
        "ContentExtensionScene.CONS_PERF_MET_CAT.Inputs.CONS_PERF_ARC_RESTART",
        "Number of times user had to restart an arc",
    ),
    (
        "ContentExtensionScene.CONS_PERF_MET_CAT.Inputs.CONS_PERF_MET_PATH_OUTTIME_AVERAGE",
        "Average time out of path range",
    ),
    (
        "ContentExtensionScene.CONS_PERF_MET_CAT.Inputs.CONS_PERF_MET_PATH_OUTTIME_CURRENT",
        "Current path time out of range",
    ),
    (
        "ContentExtensionScene.CONS_PERF_MET_CAT.Inputs.CONS_PERF_MET_PATH_SCORE_AVERAGE",
        "Average score per path",
    ),
    (
        "ContentExtensionScene.CONS_PERF_MET_CAT.Inputs.CONS_PERF_MET_PATH_SCORE_CURRENT",
        "Current path score",
    ),
    (
        "ContentExtensionScene.CONS_PERF_MET_CAT.Inputs.CONS_PERF_MET_PATH_TIME_AVERAGE",
        "Average time per path",
    ),
    (
        "ContentExtensionScene.CONS_PERF_MET_CAT.Inputs.CONS_PERF_MET_PATH_TIME_CURRENT",
        "Current path time",
    ),
    (
        "ContentExtensionScene.CONS_PERF_MET_CAT.Inputs.CONS_PERF_MET_PATH_TOTAL_OUTTIME",
        "Total time out of path",
    ),
    (
        "ContentExtensionScene.CONS_PERF_MET_CAT.Inputs.CONS_PERF_MET_PATH_TOTAL_TIME",
        "Total path time",
    ),
    (
        "Environment.CONS_ENV_MET_CAT.Inputs.CONS_ENV_MET_WEA_WIND_SPEED",
        "Wind speed",
    ),
    (
        "Excavator.CONS_ENV_MET_CAT.Inputs.CONS_ENV_MET_COLLISIONS",
        "Collisions with environment",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_GOAL_MET_BUCKETA",
        "Bucket Angle",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_GOAL_MET_BUCKETH",
        "Bucket Height",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_BUCKET_SELF",
        "Bucket Self Contact",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_ENGINEAV",
        "Engine Average Power",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_ENG_POWCUR",
        "Current Engine Power",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_ENG_TORQUE",
        "Engine Torque",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_ENG_TORQUEAV",
        "Engine Torque Average",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_FUELCONRATEAV",
        "Fuel Consumption Rate Average",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_FUEL_CONS",
        "Fuel Consumption",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_IDLE_COUNT",
        "Number of times machine was left idling",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_IDLE_TIME",
        "Total time machine was left idling",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_OPERATING_RATIO",
        "Ratio of time that operator runs equipment vs idle time",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_REVOLUTION",
        "Engine RPM (%)",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_REVOLUTION_AV",
        "Engine RPM Average",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_TRACKS_GRND_PRESR_FL",
        "Tracks Ground Pressure Front Left",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_TRACKS_GRND_PRESR_FR",
        "Tracks Ground Pressure Front Right",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_TRACKS_GRND_PRESR_RL",
        "Tracks Ground Pressure Rear Left",
    ),
    (
        "Excavator.CONS_MACH_MET_CAT.Inputs.CONS_MACH_MET_TRACKS_GRND_PRESR_RR",
        "Tracks Ground Pressure Rear Right",
    ),
    (
        "Excavator.CONS_SAFEVIO_ENV_CAT.Inputs.CONS_SAFEVIO_BUCKETOVERCAB",
        "Safety violation bucket over truck cab",
    ),
    (
        "Excavator.CONS_SAFEVIO_ENV_CAT.Inputs.CONS_SAFEVIO_DUMPTRUCK",
        "Safety violation dump truck contact",
    ),
    (
        "Excavator.CONS_SAFEVIO_ENV_CAT.Inputs.CONS_SAFEVIO_ELECTRIC",
        "Safety violation electrical lines",
    ),
    (
        "Excavator.CONS_SAFEVIO_ENV_CAT.Inputs.CONS_SAFEVIO_HUMAN",
        "Safety violation human contact",
    ),
    (
        "Excavator.CONS_SAFEVIO_ENV_CAT.Inputs.CONS_SAFEVIO_LOADOVERHUMAN",
        "Safety violation load over human",
    ),
    (
        "Excavator.CONS_SAFEVIO_ENV_CAT.Inputs.CONS_SAFEVIO_SAFEPARKING",
        "Safety violation unsafe parking position",
    ),
    (
        "Excavator.CONS_SAFEVIO_ENV_CAT.Inputs.CONS_SAFEVIO_VEHICLEFLIP",
        "Safety violation Flipped Vehicle",
    ),
    (
        "Scenario Setup.CONS_GOAL_MET_CAT.Inputs.CONS_GOAL_MET_GOALS",
        "Exercise Number of goals met",
    ),
    (
        "Scenario Setup.CONS_GOAL_MET_CAT.Inputs.CONS_GOAL_MET_TIME",
        "Exercise Time",
    ),
];

/// The human-readable name of a Vortex metric key, or of a name that
/// already is one.
pub fn human_name(key_or_name: &str) -> Option<&'static str> {
    VORTEX_METRICS
        .iter()
        .find(|(k, n)| *k == key_or_name || *n == key_or_name)
        .map(|(_, n)| *n)
}

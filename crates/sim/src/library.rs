//! The scenario files of `scenarios/`, built into the program: the one
//! place the program reads them from (the CLI's default run, the studies,
//! the tests and benches). Each file is a constant named after it (upper
//! case, `-` as `_`); [`FILES`] lists them all by file stem, and a test
//! checks that list against the directory. A recording a built-in
//! scenario names (`targets.file`) is read from the source tree the
//! program was built from (`data/`), not built in.
//!
//! ```
//! use swarmtrack_sim::{Scenario, library};
//! let s = library::scenario("table-9-1-slow-quadrotor-gossip").expect("built in");
//! assert_eq!(s.agents.count(), 10);
//! assert!(library::text("no-such-scenario").is_none());
//! ```

use crate::scenario::Scenario;
use swarmtrack_core::error::ConfigError;

macro_rules! files {
    ($($name:ident = $stem:literal;)*) => {
        $(
            #[doc = concat!("`scenarios/", $stem, ".toml`.")]
            pub const $name: &str = include_str!(concat!("../../../scenarios/", $stem, ".toml"));
        )*
        /// Every built-in scenario file: `(file stem, text)`, by stem.
        pub const FILES: &[(&str, &str)] = &[$(($stem, $name),)*];
    };
}

files! {
    EMERGENCY_COLLISION_FIXEDWING_GOSSIP = "emergency-collision-fixedwing-gossip";
    EMERGENCY_ENDURANCE_QUADROTOR_GOSSIP = "emergency-endurance-quadrotor-gossip";
    EMERGENCY_REFUELLING_QUADROTOR_GOSSIP = "emergency-refuelling-quadrotor-gossip";
    FLEET_10_QUADROTOR_GOSSIP = "fleet-10-quadrotor-gossip";
    FLEET_2_QUADROTOR_COLLISION = "fleet-2-quadrotor-collision";
    FLEET_5_QUADROTOR_GOSSIP = "fleet-5-quadrotor-gossip";
    MIXED_TEAM_SLOW_GOSSIP = "mixed-team-slow-gossip";
    RECORDED_SKILLCORNER_QUADROTOR_GOSSIP = "recorded-skillcorner-quadrotor-gossip";
    TABLE_4_1_STATIC_QUADROTOR_CENTRALISED = "table-4-1-static-quadrotor-centralised";
    TABLE_4_2_FAST_FIXEDWING_LLOYD = "table-4-2-fast-fixedwing-lloyd";
    TABLE_4_2_FAST_QUADROTOR_LLOYD = "table-4-2-fast-quadrotor-lloyd";
    TABLE_9_1_FAST_FIXEDWING_CENTRALISED = "table-9-1-fast-fixedwing-centralised";
    TABLE_9_1_FAST_FIXEDWING_GOSSIP = "table-9-1-fast-fixedwing-gossip";
    TABLE_9_1_FAST_FIXEDWING_SYNC = "table-9-1-fast-fixedwing-sync";
    TABLE_9_1_FAST_QUADROTOR_CENTRALISED = "table-9-1-fast-quadrotor-centralised";
    TABLE_9_1_FAST_QUADROTOR_GOSSIP = "table-9-1-fast-quadrotor-gossip";
    TABLE_9_1_FAST_QUADROTOR_LLOYD = "table-9-1-fast-quadrotor-lloyd";
    TABLE_9_1_FAST_QUADROTOR_SYNC = "table-9-1-fast-quadrotor-sync";
    TABLE_9_1_SLOW_FIXEDWING_CENTRALISED = "table-9-1-slow-fixedwing-centralised";
    TABLE_9_1_SLOW_FIXEDWING_GOSSIP = "table-9-1-slow-fixedwing-gossip";
    TABLE_9_1_SLOW_FIXEDWING_SYNC = "table-9-1-slow-fixedwing-sync";
    TABLE_9_1_SLOW_QUADROTOR_CENTRALISED = "table-9-1-slow-quadrotor-centralised";
    TABLE_9_1_SLOW_QUADROTOR_GOSSIP = "table-9-1-slow-quadrotor-gossip";
    TABLE_9_1_SLOW_QUADROTOR_LLOYD = "table-9-1-slow-quadrotor-lloyd";
    TABLE_9_1_SLOW_QUADROTOR_SYNC = "table-9-1-slow-quadrotor-sync";
    TABLE_9_1_STATIC_FIXEDWING_CENTRALISED = "table-9-1-static-fixedwing-centralised";
    TABLE_9_1_STATIC_FIXEDWING_GOSSIP = "table-9-1-static-fixedwing-gossip";
    TABLE_9_1_STATIC_FIXEDWING_SYNC = "table-9-1-static-fixedwing-sync";
    TABLE_9_1_STATIC_QUADROTOR_CENTRALISED = "table-9-1-static-quadrotor-centralised";
    TABLE_9_1_STATIC_QUADROTOR_GOSSIP = "table-9-1-static-quadrotor-gossip";
    TABLE_9_1_STATIC_QUADROTOR_LLOYD = "table-9-1-static-quadrotor-lloyd";
    TABLE_9_1_STATIC_QUADROTOR_SYNC = "table-9-1-static-quadrotor-sync";
}

/// The text of the built-in scenario file `stem` (`scenarios/<stem>.toml`).
pub fn text(stem: &str) -> Option<&'static str> {
    FILES.iter().find(|(s, _)| *s == stem).map(|(_, t)| *t)
}

/// The built-in scenario `stem`, parsed; its name defaults to the stem as
/// [`Scenario::from_file`] would set it.
///
/// # Errors
/// A [`ConfigError`] on `scenario` when there is no such file (the message
/// lists the stems), or the file's own error.
pub fn scenario(stem: &str) -> Result<Scenario, ConfigError> {
    let text = text(stem).ok_or_else(|| {
        let stems: Vec<&str> = FILES.iter().map(|(s, _)| *s).collect();
        ConfigError::new("scenario", format!("no built-in scenario `{stem}` (there are: {})", stems.join(", ")))
    })?;
    let mut s = Scenario::from_toml(text)?.named_after(stem);
    // a recording named relative to the file is found beside it in the
    // source tree this program was built from
    if let Some(file) = &mut s.targets.file
        && std::path::Path::new(file.as_str()).is_relative()
    {
        *file = SCENARIO_DIR.join(file.as_str()).to_string_lossy().into_owned();
    }
    Ok(s)
}

/// Where the built-in scenario files were when the program was built.
static SCENARIO_DIR: std::sync::LazyLock<std::path::PathBuf> =
    std::sync::LazyLock::new(|| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios"));

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_file_in_scenarios_is_built_in_and_parses() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let mut stems: Vec<String> = std::fs::read_dir(&dir)
            .expect("scenarios/")
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
            .collect();
        stems.sort();
        let listed: Vec<String> = FILES.iter().map(|(s, _)| s.to_string()).collect();
        assert_eq!(stems, listed, "scenarios/ and library::FILES differ");
        for (stem, text) in FILES {
            let on_disk = std::fs::read_to_string(dir.join(format!("{stem}.toml"))).expect("readable");
            assert_eq!(&on_disk, text, "{stem}");
            scenario(stem).unwrap_or_else(|e| panic!("{stem}: {e}"));
        }
        assert_eq!(scenario("nope").unwrap_err().field, "scenario");
    }
}

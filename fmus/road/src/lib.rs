//! road: the excitation source of the vehicle and seat scenarios.
//! The profiles' mathematics is in `profile/` (`mod.rs` the profiles, `chirp.rs`
//! the sweep and its Fresnel functions, `spline.rs` the table, `tests.rs`);
//! this file declares the FMU.

pub mod profile;

use fmu_builder::{
    BondDomain, Declarations, Enum, Enumeration, Int, Method, Model, ModelError, ModelInfo, Real, Replay, Str, Values,
    Var,
};
use profile::{Profile, ProfileError, ProfileKind, RoadParams};
use std::path::{Path, PathBuf};

/// The `profile` enumeration: [`ProfileKind`] in its order, with the item
/// descriptions (the names are [`ProfileKind::name`]).
impl Enumeration for ProfileKind {
    const ITEMS: &'static [(Self, &'static str, &'static str)] = &[
        (ProfileKind::Flat, ProfileKind::Flat.name(), "Flat road: no excitation"),
        (ProfileKind::Bump, ProfileKind::Bump.name(), "Haversine speed bump"),
        (ProfileKind::Iso8608, ProfileKind::Iso8608.name(), "Random road of an ISO 8608 class"),
        (ProfileKind::Harmonic, ProfileKind::Harmonic.name(), "Sinusoidal base acceleration (shaker)"),
        (ProfileKind::Chirp, ProfileKind::Chirp.name(), "Linear frequency sweep of the base acceleration (shaker)"),
        (ProfileKind::BandRandom, ProfileKind::BandRandom.name(), "Band-limited random base acceleration (seat floor)"),
        (ProfileKind::Table, ProfileKind::Table.name(), "Displacement from a CSV table (time, y)"),
    ];
}

#[derive(Clone)]
pub struct Road {
    profile_kind: Enum,
    speed: Real,
    bump_height: Real,
    bump_length: Real,
    bump_distance: Real,
    iso_class: Int,
    n_min: Real,
    n_max: Real,
    contact_length: Real,
    seed: Int,
    amplitude: Real,
    frequency: Real,
    f_start: Real,
    f_stop: Real,
    sweep_time: Real,
    band_f_low: Real,
    band_f_high: Real,
    band_rms: Real,
    table_file: Str,
    delay: Real,
    y: Real,
    y_dot: Real,
    y_ddot: Real,
    distance: Real,
    profile: Option<Profile>,
}

impl Road {
    fn params(&self, v: &Values) -> Result<RoadParams, TableError> {
        let kind: ProfileKind = v.item(self.profile_kind);
        let table = if kind == ProfileKind::Table {
            read_table(&v[self.table_file], &v.file(self.table_file), v.resources())?
        } else {
            Vec::new()
        };
        Ok(RoadParams {
            kind,
            speed: v[self.speed],
            bump_height: v[self.bump_height],
            bump_length: v[self.bump_length],
            bump_distance: v[self.bump_distance],
            iso_class: v[self.iso_class],
            n_min: v[self.n_min],
            n_max: v[self.n_max],
            contact_length: v[self.contact_length],
            seed: v[self.seed],
            amplitude: v[self.amplitude],
            frequency: v[self.frequency],
            f_start: v[self.f_start],
            f_stop: v[self.f_stop],
            sweep_time: v[self.sweep_time],
            band_f_low: v[self.band_f_low],
            band_f_high: v[self.band_f_high],
            band_rms: v[self.band_rms],
            table,
        })
    }
}

impl Road {
    /// The profile `delay` later. Before the delay has passed the wheel rests
    /// where the profile starts (y(0), no motion): a rear wheel starts on the
    /// same road as the front one did, not on the profile before its start,
    /// which would preload its tire outside the energy ledger.
    fn delayed(&self, t: f64, v: &Values) -> profile::Sample {
        let p = self.profile.as_ref().expect("initialized before outputs");
        let delay = v[self.delay];
        if delay > 0.0 && t < delay {
            let s = p.sample(0.0);
            return profile::Sample { y: s.y, y_dot: 0.0, y_ddot: 0.0, distance: 0.0 };
        }
        p.sample(t - delay)
    }
}

/// Why the CSV table of `profile = table` cannot be read: the file, the
/// line, the column; the CSV reader's and the number parser's errors kept
/// as the sources.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error("profile = table needs table_file (a CSV of time [s], y [m])")]
    NoFile,
    #[error("table_file '{path}': {source}")]
    Open { path: String, source: csv::Error },
    /// A relative name, looked for in the FMU's resources folder `dir`.
    #[error("table_file '{path}', looked for in this FMU's resources folder {}: {source}", .dir.display())]
    NotInResources { path: String, dir: PathBuf, source: csv::Error },
    #[error("table_file '{path}', line {line}: {source}")]
    Record { path: String, line: usize, source: csv::Error },
    #[error("table_file '{path}', line {line}: no {column} column")]
    MissingColumn { path: String, line: usize, column: &'static str },
    #[error("table_file '{path}', line {line}: {column} '{text}' is not a number")]
    NotANumber { path: String, line: usize, column: &'static str, text: String, source: std::num::ParseFloatError },
}

impl From<TableError> for ModelError {
    fn from(e: TableError) -> Self {
        ModelError::other(e)
    }
}

impl From<ProfileError> for ModelError {
    fn from(e: ProfileError) -> Self {
        ModelError::other(e)
    }
}

/// Reads the CSV table of `time, y` (a header row, then numbers) that
/// `table_file` names (`given`) at `file`, where [`Values::file`] resolves it:
/// a relative name in the FMU's resources folder `resources`, where
/// `harness export-ssp` packs the table (docs/ssp.md); outside an FMU against
/// the working directory.
fn read_table(given: &str, file: &Path, resources: Option<&Path>) -> Result<Vec<(f64, f64)>, TableError> {
    if given.is_empty() {
        return Err(TableError::NoFile);
    }
    let path = given;
    let mut reader = csv::Reader::from_path(file).map_err(|source| match resources {
        Some(dir) if Path::new(given).is_relative() => {
            TableError::NotInResources { path: path.to_string(), dir: dir.to_path_buf(), source }
        }
        _ => TableError::Open { path: path.to_string(), source },
    })?;
    let mut rows = Vec::new();
    for (i, rec) in reader.records().enumerate() {
        let line = i + 2;
        let rec = rec.map_err(|source| TableError::Record { path: path.to_string(), line, source })?;
        let field = |k: usize, column: &'static str| -> Result<f64, TableError> {
            let s = rec.get(k).ok_or_else(|| TableError::MissingColumn { path: path.to_string(), line, column })?;
            s.trim().parse::<f64>().map_err(|source| TableError::NotANumber {
                path: path.to_string(),
                line,
                column,
                text: s.to_string(),
                source,
            })
        };
        rows.push((field(0, "time")?, field(1, "y")?));
    }
    Ok(rows)
}

impl Model for Road {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "road",
            description: "Road and shaker excitation: bump, ISO 8608, harmonic, chirp, band-limited random, table",
            version: env!("CARGO_PKG_VERSION"),
            documentation: include_str!("../README.md"),
            method: Method::DormandPrince,
            rel_tol: 1e-6,
            abs_tol: 1e-9,
            stop_time: 2.0,
            step_size: 1e-3,
            max_output_derivative_order: 1,
        }
    }

    fn declare(d: &mut Declarations) -> Self {
        let p = RoadParams::default();
        d.enumeration_of::<ProfileKind>("Profile", "Road or shaker profile");
        let start = p.kind.name();
        let profile_kind = d.add(Var::enum_parameter("profile", "Profile", start, "Which profile drives the outputs"));
        let speed = d.add(
            Var::parameter("speed", "m/s", p.speed, "Vehicle speed (distance = speed * time)").display("km/h").min(0.0),
        );
        let bump_height =
            d.add(Var::parameter("bump_height", "m", p.bump_height, "bump: height of the haversine hump").positive());
        let bump_length = d.add(
            Var::parameter("bump_length", "m", p.bump_length, "bump: length of the hump along the road").positive(),
        );
        let bump_distance = d.add(
            Var::parameter(
                "bump_distance",
                "m",
                p.bump_distance,
                "bump: distance from the start to the foot of the hump",
            )
            .min(0.0),
        );
        let iso_class =
            d.add(Var::int_parameter("iso_class", p.iso_class, "iso8608: road class, 1-8 for A-H").range(1, 8));
        let n_min = d.add(Var::parameter("n_min", "cycle/m", p.n_min, "iso8608: lowest spatial frequency").positive());
        let n_max = d.add(Var::parameter("n_max", "cycle/m", p.n_max, "iso8608: highest spatial frequency").positive());
        let contact_length = d.add(
                Var::parameter(
                    "contact_length",
                    "m",
                    p.contact_length,
                    "iso8608: length of the tire's contact patch; the profile is averaged over it (each wavelength keeps sinc(k L/2) of its amplitude); 0 = a point contact",
                )
                .min(0.0),
            );
        let seed = d.add(Var::int_parameter("seed", p.seed, "iso8608, band_random: seed of the random phases"));
        let amplitude = d.add(
            Var::parameter("amplitude", "m/s2", p.amplitude, "harmonic, chirp: base acceleration amplitude")
                .display("g")
                .min(0.0),
        );
        let frequency = d.add(Var::parameter("frequency", "Hz", p.frequency, "harmonic: frequency").positive());
        let f_start = d.add(Var::parameter("f_start", "Hz", p.f_start, "chirp: start frequency").min(0.0));
        let f_stop = d.add(Var::parameter("f_stop", "Hz", p.f_stop, "chirp: stop frequency").positive());
        let sweep_time =
            d.add(Var::parameter("sweep_time", "s", p.sweep_time, "chirp: duration of the sweep").positive());
        let band_f_low =
            d.add(Var::parameter("band_f_low", "Hz", p.band_f_low, "band_random: lower band edge").positive());
        let band_f_high =
            d.add(Var::parameter("band_f_high", "Hz", p.band_f_high, "band_random: upper band edge").positive());
        let band_rms = d.add(
            Var::parameter("band_rms", "m/s2", p.band_rms, "band_random: RMS base acceleration").display("g").min(0.0),
        );
        let table_file =
            d.add(Var::string_parameter(
            "table_file",
            "",
            "table: path of a CSV file with columns time [s], y [m]; a relative path is taken in the FMU's resources folder",
        ));
        let delay = d.add(
            Var::parameter("delay", "s", 0.0, "The profile is seen this much later (rear wheels: wheelbase / speed)")
                .min(0.0),
        );
        let y =
            d.add(Var::output("y", "m", "Road displacement under the wheel (shaker: base displacement)").display("mm"));
        let y_dot = d.add(Var::output("y_dot", "m/s", "Time derivative of y"));
        let y_ddot =
            d.add(Var::output("y_ddot", "m/s2", "Second time derivative of y (base acceleration)").display("g"));
        // The motion it imposes (docs/interfaces.md, "Bonds and connections": a motion source).
        d.bond(
            "road",
            BondDomain::Translational,
            "Road under the wheel (or shaker base): displacement, velocity, acceleration",
            &[("displacement", y.into()), ("velocity", y_dot.into()), ("acceleration", y_ddot.into())],
        );
        let distance = d.add(Var::output("distance", "m", "Distance travelled, speed * time"));
        let road = Road {
            profile_kind,
            speed,
            bump_height,
            bump_length,
            bump_distance,
            iso_class,
            n_min,
            n_max,
            contact_length,
            seed,
            amplitude,
            frequency,
            f_start,
            f_stop,
            sweep_time,
            band_f_low,
            band_f_high,
            band_rms,
            table_file,
            delay,
            y,
            y_dot,
            y_ddot,
            distance,
            profile: None,
        };
        // A record replays the road as a `table` profile of y, seen at once.
        d.replay(Replay {
            signal: road.y,
            rate: Some(road.y_dot),
            acceleration: Some(road.y_ddot),
            file: road.table_file,
            set: vec![("profile".into(), "table".into()), ("delay".into(), "0".into())],
        });
        road
    }

    fn initialize(&mut self, v: &mut Values) -> Result<(), ModelError> {
        let profile = Profile::new(&self.params(v)?)?;
        profile.reach(v[self.delay]);
        self.profile = Some(profile);
        Ok(())
    }

    fn outputs(&self, t: f64, _x: &[f64], v: &mut Values) {
        let s = self.delayed(t, v);
        v[self.y] = s.y;
        v[self.y_dot] = s.y_dot;
        v[self.y_ddot] = s.y_ddot;
        v[self.distance] = s.distance;
    }

    fn output_derivative(&self, t: f64, _x: &[f64], v: &Values, output: Real) -> Option<f64> {
        self.profile.as_ref()?;
        let s = self.delayed(t, v);
        if output == self.y {
            Some(s.y_dot)
        } else if output == self.y_dot {
            Some(s.y_ddot)
        } else if output == self.distance {
            Some(v[self.speed])
        } else {
            None
        }
    }
}

/// The unit's model under the name every unit crate gives it: what the
/// harness's in-process reference composes (harness/reference/build.rs).
pub type UnitModel = Road;

#[cfg(feature = "fmi-export")]
fmu_builder::export_fmu!(Road);

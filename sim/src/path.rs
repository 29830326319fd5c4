//! Scripted injection-pipette paths (`t_s,x_um,y_um,z_um` CSV, tip end in the camera frame with
//! the cell centre at the origin at t = 0) and their replay through a [`World`].

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use crate::{Command, ContactClass, DamageCause, SceneInit, SimConfig, SimError, Vec3, World};

/// The CSV header a path file must start with.
pub const PATH_COLUMNS: [&str; 4] = ["t_s", "x_um", "y_um", "z_um"];

/// One waypoint of a scripted tip path.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Waypoint {
    /// Time, s (strictly increasing, ≥ 0).
    pub t_s: f64,
    /// Tip end position, µm.
    pub tip_um: Vec3,
}

/// Why [`TipPath::new`] refuses a list of waypoints; each variant names the waypoint's index.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum TipPathError {
    /// No waypoints at all.
    #[error("the path has no waypoints")]
    Empty,
    /// A time that is not finite or negative.
    #[error("waypoint {index}: t_s must be finite and >= 0, got {t_s}")]
    BadTime {
        /// 0-based waypoint index.
        index: usize,
        /// Its time.
        t_s: f64,
    },
    /// A position with a NaN or infinite coordinate.
    #[error("waypoint {index}: position must be finite")]
    NonFinitePosition {
        /// 0-based waypoint index.
        index: usize,
    },
    /// A time not after the previous waypoint's.
    #[error("waypoint {index}: t_s must increase strictly")]
    NotIncreasing {
        /// 0-based waypoint index.
        index: usize,
    },
}

/// A scripted tip path: waypoints interpolated linearly in time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TipPath {
    /// The waypoints, at least one, times strictly increasing.
    pub waypoints: Vec<Waypoint>,
}

impl TipPath {
    /// Builds a path, checking that times are finite, ≥ 0 and strictly increasing and positions
    /// finite. The error names the waypoint index.
    pub fn new(waypoints: Vec<Waypoint>) -> Result<Self, TipPathError> {
        if waypoints.is_empty() {
            return Err(TipPathError::Empty);
        }
        for (i, w) in waypoints.iter().enumerate() {
            if !w.t_s.is_finite() || w.t_s < 0.0 {
                return Err(TipPathError::BadTime {
                    index: i,
                    t_s: w.t_s,
                });
            }
            if !w.tip_um.iter().all(|v| v.is_finite()) {
                return Err(TipPathError::NonFinitePosition { index: i });
            }
            if i > 0 && w.t_s <= waypoints[i - 1].t_s {
                return Err(TipPathError::NotIncreasing { index: i });
            }
        }
        Ok(TipPath { waypoints })
    }

    /// Duration of the path, s (the last waypoint's time).
    pub fn duration_s(&self) -> f64 {
        self.waypoints.last().map_or(0.0, |w| w.t_s)
    }

    /// Tip position at time `t`, µm: held at the first/last waypoint outside the path's span.
    pub fn at(&self, t: f64) -> Vec3 {
        let w = &self.waypoints;
        let i = w.partition_point(|p| p.t_s <= t);
        if i == 0 {
            return w[0].tip_um;
        }
        if i == w.len() {
            return w[w.len() - 1].tip_um;
        }
        let (a, b) = (&w[i - 1], &w[i]);
        let s = (t - a.t_s) / (b.t_s - a.t_s);
        a.tip_um + (b.tip_um - a.tip_um) * s
    }

    /// Reads a path CSV. A malformed file is refused with `file:line` and the column at fault.
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let file = std::fs::File::open(path).map_err(|source| SimError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_reader(file, path)
    }

    /// Parses a path CSV from `reader`; `path` names it in errors.
    pub fn from_reader<R: std::io::Read>(reader: R, path: &Path) -> Result<Self, SimError> {
        let err = |line: u64, message: String| SimError::PathFormat {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .from_reader(reader);
        let headers = rdr
            .headers()
            .map_err(|e| err(1, format!("cannot read the header: {e}")))?
            .clone();
        let names: Vec<&str> = headers.iter().collect();
        if names != PATH_COLUMNS {
            return Err(err(
                1,
                format!(
                    "header must be `{}`, got `{}`",
                    PATH_COLUMNS.join(","),
                    names.join(",")
                ),
            ));
        }
        let mut waypoints: Vec<Waypoint> = Vec::new();
        for record in rdr.records() {
            let record = record.map_err(|e| {
                let line = e.position().map_or(0, |p| p.line());
                err(line, format!("malformed record: {e}"))
            })?;
            let line = record.position().map_or(0, |p| p.line());
            let mut vals = [0.0_f64; 4];
            for (k, column) in PATH_COLUMNS.iter().enumerate() {
                let field = record
                    .get(k)
                    .ok_or_else(|| err(line, format!("missing column `{column}`")))?;
                let v: f64 = field.parse().map_err(|_| {
                    err(
                        line,
                        format!("column `{column}`: `{field}` is not a number"),
                    )
                })?;
                if !v.is_finite() {
                    return Err(err(line, format!("column `{column}`: {v} is not finite")));
                }
                vals[k] = v;
            }
            if vals[0] < 0.0 {
                return Err(err(line, format!("column `t_s`: {} is negative", vals[0])));
            }
            if let Some(prev) = waypoints.last()
                && vals[0] <= prev.t_s
            {
                return Err(err(
                    line,
                    format!(
                        "column `t_s`: {} does not increase (previous {})",
                        vals[0], prev.t_s
                    ),
                ));
            }
            waypoints.push(Waypoint {
                t_s: vals[0],
                tip_um: Vec3::new(vals[1], vals[2], vals[3]),
            });
        }
        if waypoints.is_empty() {
            return Err(err(2, "no waypoints after the header".to_string()));
        }
        Ok(TipPath { waypoints })
    }
}

/// What a replay of a scripted path did (the `microassist sim --json` object).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReplaySummary {
    /// The oocyte model replayed.
    pub model: &'static str,
    /// Cell diameter, µm.
    pub cell_diameter_um: f64,
    /// Signed rotation about +x at the end, degrees.
    pub roll_x_deg: f64,
    /// Off-axis rotation magnitude at the end, degrees.
    pub off_axis_deg: f64,
    /// Largest off-axis rotation over the replay, degrees.
    pub max_off_axis_deg: f64,
    /// Belly contact episodes (runs of consecutive ticks with belly contact).
    pub belly_contacts: u32,
    /// Tip contact episodes (runs of consecutive ticks with tip contact).
    pub tip_contacts: u32,
    /// Ticks with belly contact.
    pub belly_contact_ticks: u32,
    /// Ticks with tip contact.
    pub tip_contact_ticks: u32,
    /// Peak indentation depth, µm.
    pub max_indentation_um: f64,
    /// Peak normal force, N.
    pub peak_force_n: f64,
    /// Damage events (punctures + dents).
    pub damage_events: u32,
    /// Damage events caused by the contact pressure exceeding the puncture stress.
    pub punctures: u32,
    /// Damage events caused by the overlap exceeding the dent limit.
    pub dents: u32,
    /// Peak contact pressure, Pa.
    pub peak_pressure_pa: f64,
    /// Polar body angle θ at the end, degrees in [0, 360).
    pub polar_body_angle_deg: f64,
    /// Cell centre at the end, µm.
    pub cell_centre_um: [f64; 3],
    /// Control ticks stepped.
    pub ticks: u64,
    /// Simulated time, s.
    pub simulated_s: f64,
    /// Wall-clock time of the replay, s.
    pub wall_s: f64,
}

/// Replays `path` (the tip; the holding pipette stays put) from a scene with the polar body at
/// `polar_body_angle_deg`, for the path's duration rounded up to whole control ticks.
pub fn replay(
    config: SimConfig,
    path: &TipPath,
    polar_body_angle_deg: f64,
) -> Result<ReplaySummary, SimError> {
    let start = Instant::now();
    let model = config.model.name();
    let diameter = config.cell_diameter_um;
    let dt = 1.0 / config.control_hz;
    let mut world = World::new(
        config,
        &SceneInit {
            polar_body_angle_deg,
            tip_um: path.at(0.0),
        },
    )?;
    let holding_um = world.report().holding_um;
    let ticks = (path.duration_s() / dt - 1e-9).ceil().max(0.0) as u64;
    let (mut belly, mut tip, mut belly_ticks, mut tip_ticks, mut damage) =
        (0u32, 0u32, 0u32, 0u32, 0u32);
    let (mut in_belly, mut in_tip) = (false, false);
    let (mut max_depth, mut peak_force, mut max_off) = (0.0_f64, 0.0_f64, 0.0_f64);
    let (mut punctures, mut dents, mut peak_pressure) = (0u32, 0u32, 0.0_f64);
    for k in 1..=ticks {
        let r = world.step(&Command {
            tip_um: path.at(k as f64 * dt),
            holding_um,
        })?;
        let b = r.contact(ContactClass::Belly).is_some();
        let t = r.contact(ContactClass::Tip).is_some();
        belly += u32::from(b && !in_belly);
        tip += u32::from(t && !in_tip);
        belly_ticks += u32::from(b);
        tip_ticks += u32::from(t);
        (in_belly, in_tip) = (b, t);
        damage += r.damage_events;
        for d in &r.damage {
            match d.cause {
                DamageCause::Puncture => punctures += 1,
                DamageCause::Dent => dents += 1,
            }
        }
        peak_pressure = peak_pressure.max(r.peak_pressure_pa);
        max_depth = max_depth.max(r.max_indentation_um);
        max_off = max_off.max(r.off_axis_rad);
        for c in &r.contacts {
            peak_force = peak_force.max(c.normal_force_n);
        }
    }
    let r = world.report();
    Ok(ReplaySummary {
        model,
        cell_diameter_um: diameter,
        roll_x_deg: r.roll_x_rad.to_degrees(),
        off_axis_deg: r.off_axis_rad.to_degrees(),
        max_off_axis_deg: max_off.to_degrees(),
        belly_contacts: belly,
        tip_contacts: tip,
        belly_contact_ticks: belly_ticks,
        tip_contact_ticks: tip_ticks,
        max_indentation_um: max_depth,
        peak_force_n: peak_force,
        damage_events: damage,
        punctures,
        dents,
        peak_pressure_pa: peak_pressure,
        polar_body_angle_deg: r.polar_body_angle_rad.to_degrees(),
        cell_centre_um: [r.cell_centre_um.x, r.cell_centre_um.y, r.cell_centre_um.z],
        ticks,
        simulated_s: r.t_s,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<TipPath, SimError> {
        TipPath::from_reader(text.as_bytes(), Path::new("p.csv"))
    }

    fn line_of(e: SimError) -> (u64, String) {
        match e {
            SimError::PathFormat { line, message, .. } => (line, message),
            other => panic!("expected PathFormat, got {other:?}"),
        }
    }

    #[test]
    fn a_good_path_parses_and_interpolates() {
        let p = parse("t_s,x_um,y_um,z_um\n0,0,0,0\n1.0,10,-20,30\n").unwrap();
        assert_eq!(p.waypoints.len(), 2);
        assert_eq!(p.at(0.5), Vec3::new(5.0, -10.0, 15.0));
        assert_eq!(p.at(-1.0), Vec3::zeros());
        assert_eq!(p.at(9.0), Vec3::new(10.0, -20.0, 30.0));
    }

    #[test]
    fn malformed_files_are_refused_with_their_line() {
        let (line, msg) = line_of(parse("t,x,y,z\n0,0,0,0\n").unwrap_err());
        assert_eq!(line, 1, "{msg}");
        let (line, msg) = line_of(parse("t_s,x_um,y_um,z_um\n0,0,0,0\n0.1,1,abc,0\n").unwrap_err());
        assert_eq!(line, 3);
        assert!(msg.contains("y_um"), "{msg}");
        let (line, msg) = line_of(parse("t_s,x_um,y_um,z_um\n0,0,0,0\n0.2,0,0\n").unwrap_err());
        assert_eq!(line, 3, "{msg}");
        let (line, msg) =
            line_of(parse("t_s,x_um,y_um,z_um\n0,0,0,0\n0.5,0,0,0\n0.5,1,0,0\n").unwrap_err());
        assert_eq!(line, 4);
        assert!(msg.contains("t_s"), "{msg}");
        let (line, _) = line_of(parse("t_s,x_um,y_um,z_um\n0,0,0,NaN\n").unwrap_err());
        assert_eq!(line, 2);
        let (line, _) = line_of(parse("t_s,x_um,y_um,z_um\n").unwrap_err());
        assert_eq!(line, 2);
        let e = parse("t_s,x_um,y_um,z_um\n0,0,0,0\n0.1,1,abc,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("p.csv:3: "), "{e}");
    }

    #[test]
    fn replay_of_a_belly_stroke_rolls_and_a_miss_does_not() {
        let config = SimConfig::default();
        let r = config.radius_um();
        // Needle radius 30 µm behind the tip ≈ 5.83 µm; touch 5 µm deep.
        let z = r - 5.0 + 5.83;
        let stroke = |dz: f64| {
            TipPath::new(vec![
                Waypoint {
                    t_s: 0.0,
                    tip_um: Vec3::new(-30.0, -25.0, z + 25.0 + dz),
                },
                Waypoint {
                    t_s: 0.4,
                    tip_um: Vec3::new(-30.0, -25.0, z + dz),
                },
                Waypoint {
                    t_s: 1.4,
                    tip_um: Vec3::new(-30.0, 25.0, z + dz),
                },
                Waypoint {
                    t_s: 1.8,
                    tip_um: Vec3::new(-30.0, 25.0, z + 25.0 + dz),
                },
            ])
            .unwrap()
        };
        let s = replay(config.clone(), &stroke(0.0), 90.0).unwrap();
        assert_eq!(
            (s.belly_contacts, s.tip_contacts, s.damage_events),
            (1, 0, 0)
        );
        assert!(s.roll_x_deg < -25.0, "{s:?}");
        assert_eq!(s.ticks, 45);
        assert!((s.simulated_s - 1.8).abs() < 1e-9);
        let miss = replay(config, &stroke(300.0), 90.0).unwrap();
        assert_eq!(
            (miss.belly_contacts, miss.tip_contacts, miss.roll_x_deg),
            (0, 0, 0.0)
        );
    }
}
